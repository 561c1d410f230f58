#pragma once
// The node events the model reader pulls (src/io/model_yaml.cpp), from JSON (model_json.cpp,
// musel's own streaming lexer) or YAML (model_libyaml.cpp, libyaml's event parser): no tree is
// built, every event carries its file position.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

namespace musel::detail {

/// A 1-based position in the text (0, 0 when unknown).
struct text_pos {
  int line = 0;
  int column = 0;
};

enum class node_kind : unsigned char { map, seq, scalar, map_end, seq_end, end };

/// How a scalar was written: plain (a number, a boolean, a null or a name), quoted (a string:
/// JSON strings, YAML quoted and block scalars) or with an explicit YAML tag.
enum class scalar_style : unsigned char { plain, quoted, tagged };

struct node_event {
  node_kind kind = node_kind::end;
  text_pos pos;
  scalar_style style = scalar_style::plain;
  bool null = false;      ///< a plain null: JSON null, YAML ~, null or nothing
  std::string_view text;  ///< the scalar's value: valid until the next call of next()
  std::string_view tag;   ///< the full tag of a tagged scalar
};

/// Malformed input: the position and the message (without the file name).
struct syntax_error {
  text_pos pos;
  std::string message;
};

/// Where the bytes come from: a whole text in memory, or a file read in chunks.
class byte_input {
 public:
  explicit byte_input(std::string_view text) : text_(text) {}
  /// Opens `file` with read_file's checks (folders, devices and the input limit refused with
  /// a parse_error naming `what`).
  byte_input(const std::filesystem::path& file, const std::string& what);
  ~byte_input();
  byte_input(const byte_input&) = delete;
  byte_input& operator=(const byte_input&) = delete;

  /// The whole text, when it is in memory.
  bool in_memory() const noexcept { return fd_ < 0; }
  std::string_view text() const noexcept { return text_; }
  /// Reads up to `size` bytes into `into` (0 at the end). Throws parse_error on read errors
  /// and past the input limit.
  std::size_t read(char* into, std::size_t size);

 private:
  std::string_view text_;
  int fd_ = -1;
  std::string file_, what_;
  std::uint64_t read_ = 0;
  std::uint64_t limit_ = 0;
};

/// A pull parser of one document.
class event_source {
 public:
  virtual ~event_source() = default;
  /// The next event; malformed input throws syntax_error. After the root node's end event,
  /// next() checks that nothing follows and returns `end`.
  virtual void next(node_event& e) = 0;
};

/// Nesting deeper than this is refused (the reader's own recursion is bounded by the format).
constexpr std::size_t max_nesting = 10000;

std::unique_ptr<event_source> json_events(byte_input& in);
std::unique_ptr<event_source> yaml_events(byte_input& in);

}  // namespace musel::detail
