#pragma once
/// Who may talk to a DCM (docs/deployment.md): named tokens with a role, read from the file of
/// `musel serve --auth FILE`. A connection proves a token in its first request
/// (`{"type":"hello","token":...}`, docs/protocol.md "Authentication"); its role then decides
/// what it may ask.
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace musel {

/// robot: hello, reset, event, decide, its own session's stats, bye. operator: also load,
/// the server's stats and adaptation (`operator_`: operator is a C++ keyword).
enum class dcm_role { robot, operator_ };
/// "robot" or "operator".
std::string_view to_string(dcm_role r);

/// The holder of a token, as a session knows it after its hello.
struct dcm_principal {
  std::string name;
  dcm_role role = dcm_role::robot;
};

/// The tokens of an auth file. Only SHA-256 digests of the tokens are kept, and a token is
/// checked against every entry in constant time (CRYPTO_memcmp over the digests), so neither
/// its length nor its prefix shows in the time an answer takes.
class dcm_auth {
 public:
  /// Parses an auth file (YAML: `musel-auth: 1` and a list `tokens` of {name, role, token};
  /// tokens of at least 16 characters; names and tokens unique). Throws parse_error with
  /// file:line:column.
  static dcm_auth parse(const std::string& text, const std::string& source);
  /// Reads FILE; `warnings` gets one line if others may read it (group or world bits).
  static dcm_auth read(const std::filesystem::path& file, std::vector<std::string>* warnings);

  /// The holder of `token`, or none.
  std::optional<dcm_principal> check(std::string_view token) const;
  std::size_t size() const noexcept { return entries_.size(); }

 private:
  struct entry {
    dcm_principal who;
    std::string digest;  // SHA-256 of the token, 32 bytes
  };
  std::vector<entry> entries_;
};

}  // namespace musel
