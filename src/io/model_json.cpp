// JSON as node events (model_events.hpp): a streaming pull lexer over a whole text or a file
// read in 1 MiB chunks, with exact line:column positions (columns in bytes), strict RFC 8259
// syntax (no comments, no trailing commas, no NaN; a leading byte order mark is skipped),
// UTF-16 escapes decoded to UTF-8; bytes that are not UTF-8 are taken as they are. A scalar's text
// points into the input buffer unless it had escapes; nothing is allocated per value.
#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <vector>

#include "io/model_events.hpp"
#include "musel/error.hpp"
#include "util/files.hpp"

namespace musel::detail {

byte_input::byte_input(const std::filesystem::path& file, const std::string& what)
    : fd_(open_input(file, what)), file_(file.string()), what_(what), limit_(max_input_size()) {}

byte_input::~byte_input() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t byte_input::read(char* into, std::size_t size) {
  if (fd_ < 0) {
    const std::size_t n = std::min(size, text_.size());
    std::memcpy(into, text_.data(), n);
    text_.remove_prefix(n);
    return n;
  }
  for (;;) {
    const ssize_t n = ::read(fd_, into, size);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      throw parse_error(
          diagnostic{file_, 0, 0, "cannot read " + what_ + ": " + std::strerror(errno)});
    read_ += static_cast<std::uint64_t>(n);
    if (read_ > limit_) throw_too_big(file_, what_, limit_);
    return static_cast<std::size_t>(n);
  }
}

namespace {

constexpr std::size_t chunk = std::size_t{1} << 20;

class json_source final : public event_source {
 public:
  explicit json_source(byte_input& in) : in_(in) {
    if (in.in_memory()) {
      data_ = in.text().data();
      size_ = in.text().size();
      eof_ = true;
    } else {
      buffer_.resize(chunk);
      data_ = buffer_.data();
    }
  }

  void next(node_event& e) override {
    if (!started_) {
      started_ = true;  // a UTF-8 byte order mark is skipped (RFC 8259 allows it)
      if (have(3) && std::memcmp(data_ + i_, "\xEF\xBB\xBF", 3) == 0) {
        i_ += 3;
        line_start_ = 3;
      }
    }
    e.style = scalar_style::plain;
    e.null = false;
    e.tag = {};
    for (;;) {
      if (!skip_space()) return at_end(e);
      const char c = data_[i_];
      e.pos = here();
      switch (state_) {
        case want::value:
        case want::first_value:
          if (c == ']' && state_ == want::first_value && !stack_.empty() && stack_.back() == '[')
            return close(e, ']');
          return value(e, c);
        case want::key:
        case want::first_key:
          if (c == '}' && state_ == want::first_key) return close(e, '}');
          if (c != '"')
            fail(state_ == want::first_key ? "expected a key (a string in double quotes) or '}'"
                                           : "expected a key (a string in double quotes)");
          string(e);
          state_ = want::colon;
          return;
        case want::colon:
          if (c != ':') fail("expected ':' after the key");
          ++i_;
          state_ = want::value;
          continue;
        case want::comma:
          if (stack_.empty()) fail("unexpected text after the end of the JSON document");
          if (c == ',') {
            ++i_;
            state_ = stack_.back() == '{' ? want::key : want::value;
            continue;
          }
          if (c == '}' || c == ']') {
            if (c != (stack_.back() == '{' ? '}' : ']'))
              fail(fmt::format("expected ',' or '{}', got '{}'", stack_.back() == '{' ? '}' : ']',
                               c));
            return close(e, c);
          }
          fail(stack_.back() == '{' ? "expected ',' or '}' after an object member"
                                    : "expected ',' or ']' after an array element");
        case want::done:
          fail("unexpected text after the end of the JSON document");
      }
    }
  }

 private:
  enum class want : unsigned char { first_value, value, first_key, key, colon, comma, done };

  [[noreturn]] void fail(std::string message) const {
    throw syntax_error{here(), "malformed JSON: " + std::move(message)};
  }
  [[noreturn]] void fail_at(text_pos pos, std::string message) const {
    throw syntax_error{pos, "malformed JSON: " + std::move(message)};
  }

  text_pos here() const { return {line_, static_cast<int>(base_ + i_ - line_start_) + 1}; }

  // Keeps data_[keep, size_) and appends more input; false at the end of the input. Indices
  // past `keep` stay valid after subtracting the returned shift (in `shift`).
  bool refill(std::size_t& keep) {
    if (eof_) return false;
    const std::size_t kept = size_ - keep;
    if (keep > 0) std::memmove(buffer_.data(), buffer_.data() + keep, kept);
    base_ += keep;
    i_ -= keep;
    if (kept + chunk / 2 > buffer_.size()) buffer_.resize(buffer_.size() * 2);
    const std::size_t n = in_.read(buffer_.data() + kept, buffer_.size() - kept);
    data_ = buffer_.data();
    size_ = kept + n;
    keep = 0;
    if (n == 0) eof_ = true;
    return n > 0;
  }

  // Skips whitespace, counting lines; false at the end of the input.
  bool skip_space() {
    for (;;) {
      while (i_ < size_) {
        const char c = data_[i_];
        if (c == '\n') {
          ++line_;
          line_start_ = base_ + i_ + 1;
        } else if (c != ' ' && c != '\t' && c != '\r') {
          return true;
        }
        ++i_;
      }
      std::size_t keep = i_;
      if (!refill(keep)) return false;
    }
  }

  void at_end(node_event& e) {
    e.pos = here();
    if (state_ == want::done) {
      e.kind = node_kind::end;
      return;
    }
    if (state_ == want::first_value && stack_.empty()) {
      e.kind = node_kind::end;  // an empty text: the reader says what it expected
      state_ = want::done;
      return;
    }
    if (state_ == want::comma && stack_.empty()) {
      e.kind = node_kind::end;
      state_ = want::done;
      return;
    }
    if (stack_.empty()) fail("unexpected end of the input: expected a value");
    const open_at& o = opened_.back();
    fail(
        fmt::format("unexpected end of the input: the {} opened at line {}, column {} is not "
                    "closed",
                    stack_.back() == '{' ? "object" : "array", o.line, o.column));
  }

  struct open_at {
    int line, column;
  };

  void open(node_event& e, char c) {
    if (stack_.size() >= max_nesting)
      fail(fmt::format("nesting deeper than {} levels", max_nesting));
    stack_.push_back(c);
    opened_.push_back({e.pos.line, e.pos.column});
    ++i_;
    e.kind = c == '{' ? node_kind::map : node_kind::seq;
    state_ = c == '{' ? want::first_key : want::first_value;
  }

  void close(node_event& e, char c) {
    stack_.pop_back();
    opened_.pop_back();
    ++i_;
    e.kind = c == '}' ? node_kind::map_end : node_kind::seq_end;
    state_ = want::comma;
  }

  void value(node_event& e, char c) {
    state_ = want::comma;
    switch (c) {
      case '{':
      case '[':
        return open(e, c);
      case '"':
        e.kind = node_kind::scalar;
        string(e);
        e.style = scalar_style::quoted;
        return;
      case 't':
        return literal(e, "true");
      case 'f':
        return literal(e, "false");
      case 'n':
        literal(e, "null");
        e.null = true;
        return;
      default:
        if (c == '-' || (c >= '0' && c <= '9')) return number(e);
        if (c == ']' || c == '}') fail(fmt::format("expected a value, got '{}'", c));
        fail(fmt::format("expected a value, got {}", quote_for_message(std::string_view(&c, 1))));
    }
  }

  // Makes sure data_[i_, i_ + n) is in the buffer (false at the end of the input).
  bool have(std::size_t n) {
    while (size_ - i_ < n) {
      std::size_t keep = i_;
      if (!refill(keep)) return false;
    }
    return true;
  }

  void literal(node_event& e, std::string_view word) {
    const text_pos pos = here();
    if (!have(word.size()) || std::string_view(data_ + i_, word.size()) != word ||
        (have(word.size() + 1) && is_word(data_[i_ + word.size()]))) {
      std::size_t n = 0;
      while (n < 40 && have(n + 1) && is_word(data_[i_ + n])) ++n;
      fail_at(pos, fmt::format("expected a value, got {}",
                               quote_for_message(std::string_view(data_ + i_, n ? n : 1))));
    }
    e.kind = node_kind::scalar;
    e.text = std::string_view(data_ + i_, word.size());
    i_ += word.size();
  }

  static bool is_word(char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '+' || c == '-';
  }

  void number(node_event& e) {
    const text_pos pos = here();
    std::size_t start = i_;
    std::size_t j = i_;
    auto at = [&](std::size_t k) -> int {
      while (k >= size_) {
        const std::size_t shift_from = start;
        std::size_t keep = start;
        if (!refill(keep)) return -1;
        j -= shift_from;
        k -= shift_from;
        start = 0;
      }
      return static_cast<unsigned char>(data_[k]);
    };
    auto digit = [](int c) { return c >= '0' && c <= '9'; };
    bool ok = true;
    if (at(j) == '-') ++j;
    if (at(j) == '0') {
      ++j;
    } else if (digit(at(j))) {
      while (digit(at(j))) ++j;
    } else {
      ok = false;
    }
    if (ok && at(j) == '.') {
      ++j;
      if (!digit(at(j))) ok = false;
      while (digit(at(j))) ++j;
    }
    if (ok && (at(j) == 'e' || at(j) == 'E')) {
      ++j;
      if (at(j) == '+' || at(j) == '-') ++j;
      if (!digit(at(j))) ok = false;
      while (digit(at(j))) ++j;
    }
    if (ok && at(j) >= 0 && is_word(static_cast<char>(at(j)))) ok = false;
    if (!ok) {
      std::size_t k = start;
      while (k - start < 40 && at(k) >= 0 && is_word(static_cast<char>(at(k)))) ++k;
      fail_at(pos, fmt::format("malformed number {}",
                               quote_for_message(std::string_view(data_ + start, k - start))));
    }
    e.kind = node_kind::scalar;
    e.text = std::string_view(data_ + start, j - start);
    i_ = j;
  }

  // A string at data_[i_] == '"'.
  void string(node_event& e) {
    const text_pos pos = here();
    e.kind = node_kind::scalar;
    std::size_t start = i_ + 1;
    std::size_t j = start;
    // The fast path: no escapes, the text stays in the buffer.
    for (;;) {
      while (j < size_) {
        const unsigned char c = static_cast<unsigned char>(data_[j]);
        if (c == '"') {
          e.text = std::string_view(data_ + start, j - start);
          i_ = j + 1;
          return;
        }
        if (c == '\\' || c < 0x20) break;
        ++j;
      }
      if (j < size_) break;
      const std::size_t offset = j - start;
      std::size_t keep = start - 1;  // the opening quote, where i_ is
      if (!refill(keep)) fail_at(pos, "unexpected end of the input in a string");
      start = keep + 1;
      j = start + offset;
    }
    scratch_.assign(data_ + start, j - start);
    i_ = j;
    for (;;) {
      if (!have(1)) fail_at(pos, "unexpected end of the input in a string");
      const unsigned char c = static_cast<unsigned char>(data_[i_]);
      if (c == '"') {
        ++i_;
        e.text = scratch_;
        return;
      }
      if (c < 0x20) {
        fail(c == '\n' ? "a string ends at the end of the line (a newline in a string is "
                         "written \\n)"
                       : fmt::format("control character \\x{:02x} in a string (write it as an "
                                     "escape, \\u{:04x})",
                                     c, c));
      }
      if (c != '\\') {
        scratch_ += static_cast<char>(c);
        ++i_;
        continue;
      }
      if (!have(2)) fail_at(pos, "unexpected end of the input in a string");
      const char x = data_[i_ + 1];
      i_ += 2;
      switch (x) {
        case '"':
        case '\\':
        case '/':
          scratch_ += x;
          break;
        case 'b':
          scratch_ += '\b';
          break;
        case 'f':
          scratch_ += '\f';
          break;
        case 'n':
          scratch_ += '\n';
          break;
        case 'r':
          scratch_ += '\r';
          break;
        case 't':
          scratch_ += '\t';
          break;
        case 'u': {
          std::uint32_t cp = hex4();
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (!have(2) || data_[i_] != '\\' || data_[i_ + 1] != 'u')
              fail("a UTF-16 high surrogate \\u escape without its low surrogate");
            i_ += 2;
            const std::uint32_t lo = hex4();
            if (lo < 0xDC00 || lo > 0xDFFF)
              fail("a UTF-16 high surrogate \\u escape without its low surrogate");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
            fail("a UTF-16 low surrogate \\u escape without its high surrogate");
          }
          utf8(cp);
          break;
        }
        default:
          i_ -= 2;  // at the backslash
          fail(fmt::format("invalid escape \\{} in a string",
                           quote_for_message(std::string_view(&x, 1))));
      }
    }
  }

  std::uint32_t hex4() {
    if (!have(4)) fail("unexpected end of the input in a \\u escape");
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) {
      const char c = data_[i_ + k];
      v <<= 4;
      if (c >= '0' && c <= '9')
        v |= static_cast<std::uint32_t>(c - '0');
      else if (c >= 'a' && c <= 'f')
        v |= static_cast<std::uint32_t>(c - 'a' + 10);
      else if (c >= 'A' && c <= 'F')
        v |= static_cast<std::uint32_t>(c - 'A' + 10);
      else
        fail("a \\u escape needs four hexadecimal digits");
    }
    i_ += 4;
    return v;
  }

  void utf8(std::uint32_t cp) {
    if (cp < 0x80) {
      scratch_ += static_cast<char>(cp);
    } else if (cp < 0x800) {
      scratch_ += static_cast<char>(0xC0 | (cp >> 6));
      scratch_ += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      scratch_ += static_cast<char>(0xE0 | (cp >> 12));
      scratch_ += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      scratch_ += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      scratch_ += static_cast<char>(0xF0 | (cp >> 18));
      scratch_ += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      scratch_ += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      scratch_ += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }

  byte_input& in_;
  std::vector<char> buffer_;
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  std::size_t i_ = 0;
  std::uint64_t base_ = 0;  // offset of data_[0] in the input
  bool eof_ = false;
  bool started_ = false;
  int line_ = 1;
  std::uint64_t line_start_ = 0;
  want state_ = want::first_value;
  std::vector<char> stack_;
  std::vector<open_at> opened_;
  std::string scratch_;
};

}  // namespace

std::unique_ptr<event_source> json_events(byte_input& in) {
  return std::make_unique<json_source>(in);
}

}  // namespace musel::detail
