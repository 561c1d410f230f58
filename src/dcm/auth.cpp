// The auth file and the constant-time token check (docs/deployment.md).
#include "musel/dcm/auth.hpp"

#include <fmt/format.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <sys/stat.h>

#include <set>
#include <stdexcept>

#include "musel/error.hpp"
#include "util/files.hpp"
#include "util/yaml_fields.hpp"

namespace musel {

namespace {

std::string sha256(std::string_view text) {
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(text.data(), text.size(), out, &n, EVP_sha256(), nullptr) != 1 || n != 32)
    throw std::runtime_error("SHA-256 failed (OpenSSL)");
  return std::string(reinterpret_cast<const char*>(out), n);
}

constexpr std::size_t min_token = 16;

}  // namespace

std::string_view to_string(dcm_role r) {
  return r == dcm_role::operator_ ? "operator" : "robot";
}

dcm_auth dcm_auth::parse(const std::string& text, const std::string& source) {
  detail::yaml_fields f(source, "the auth file");
  const YAML::Node doc = f.load_versioned(
      text, "musel-auth", "an auth file is a map (musel-auth: 1, tokens: [...])", {});
  dcm_auth auth;
  std::set<std::string> names, digests;
  f.map(doc, "",
        {{"musel-auth", f.version_one("musel-auth", "auth")},
         {"tokens", [&](const YAML::Node& list) {
            if (!list.IsSequence()) f.fail(list, "'tokens' must be a list of {name, role, token}");
            for (const YAML::Node& t : list) {
              if (!t.IsMap()) f.fail(t, "a token is a map {name, role, token}");
              entry e;
              std::optional<std::string> token;
              bool has_role = false;
              f.map(t, "tokens[]",
                    {{"name", [&](const YAML::Node& v) { e.who.name = f.scalar(v, "name"); }},
                     {"role",
                      [&](const YAML::Node& v) {
                        const std::string role = f.scalar(v, "role");
                        if (role == "robot")
                          e.who.role = dcm_role::robot;
                        else if (role == "operator")
                          e.who.role = dcm_role::operator_;
                        else
                          f.fail(v, fmt::format("unknown role '{}'{} (robot or operator)", role,
                                                did_you_mean(role, {"robot", "operator"})));
                        has_role = true;
                      }},
                     {"token", [&](const YAML::Node& v) {
                        token = f.scalar(v, "token");
                        // Never quote a token in a message: it may be half right.
                        if (token->size() < min_token)
                          f.fail(v, fmt::format("a token needs at least {} characters (this one "
                                                "has {}); make one with: openssl rand -hex 24",
                                                min_token, token->size()));
                      }}});
              if (e.who.name.empty())
                f.fail(t, "a token needs a 'name' (it names the holder in the log)");
              if (!has_role)
                f.fail(t, fmt::format("token '{}' needs a 'role' (robot or operator)", e.who.name));
              if (!token) f.fail(t, fmt::format("token '{}' has no 'token'", e.who.name));
              if (!names.insert(e.who.name).second)
                f.fail(t, fmt::format("the name '{}' is given twice", e.who.name));
              e.digest = sha256(*token);
              if (!digests.insert(e.digest).second)
                f.fail(t,
                       fmt::format("token '{}' has the same token as an earlier one", e.who.name));
              auth.entries_.push_back(std::move(e));
            }
          }}});
  if (auth.entries_.empty())
    throw parse_error(
        diagnostic{source, 0, 0, "the auth file has no tokens: nobody could connect"});
  return auth;
}

dcm_auth dcm_auth::read(const std::filesystem::path& file, std::vector<std::string>* warnings) {
  const std::string text = detail::read_file(file, "auth file");
  struct stat st {};
  if (warnings && ::stat(file.c_str(), &st) == 0 && (st.st_mode & (S_IRWXG | S_IRWXO)) != 0)
    warnings->push_back(fmt::format(
        "{} may be read by others (mode {:o}): its tokens let them drive the robots; chmod 600 it",
        file.string(), st.st_mode & 0777));
  return parse(text, file.string());
}

std::optional<dcm_principal> dcm_auth::check(std::string_view token) const {
  const std::string digest = sha256(token);
  const entry* match = nullptr;
  for (const entry& e : entries_)  // every entry, whatever matched: constant time
    if (CRYPTO_memcmp(e.digest.data(), digest.data(), digest.size()) == 0) match = &e;
  if (!match) return std::nullopt;
  return match->who;
}

}  // namespace musel
