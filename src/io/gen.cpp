// libFAUDES `.gen` reader and writer.
//
// The reader follows libFAUDES's own (src/cfl_generator.cpp, cfl_token.cpp,
// cfl_attributes.cpp, version 2.34g) token by token, so that a file means the same thing in
// both libraries; shared/corpus/faudes/README.md lists the rules. Where libFAUDES accepts a
// file silently but reads something other than what the file says (a missing <TransRel>
// gives an empty generator, a late <InitStates> is dropped), musel reports an error
// instead: a silently empty plant is worse than a message.
//
// The parse is a single pass over the text with one token of look-ahead; states and events
// are found through hash maps, and transitions are bucketed per state once at the end.
#include "musel/io/gen.hpp"

#include <fmt/format.h>
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <string_view>
#include <unordered_map>

#include "musel/error.hpp"
#include "util/files.hpp"

namespace musel {

namespace {

// ---------------------------------------------------------------------------------------
// Characters and names

// libFAUDES skips every control character and blank between tokens.
bool is_space(unsigned char c) {
  return c <= 0x20 || c == 0x7F;
}
bool is_control(unsigned char c) {
  return c < 0x20 || c == 0x7F;
}
bool is_digit(char c) {
  return c >= '0' && c <= '9';
}
bool is_alpha(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
}
bool is_xdigit(char c) {
  return is_digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

// libFAUDES's SymbolTable::ValidSymbol under the C locale: printable ASCII without blanks,
// '"' or '#'. musel holds the reader and the writer to it, so what one writes the other reads.
bool valid_symbol(std::string_view s) {
  if (s.empty()) return false;
  for (char ch : s) {
    auto c = static_cast<unsigned char>(ch);
    if (c <= 0x20 || c >= 0x7F || c == '"' || c == '#') return false;
  }
  return true;
}

constexpr const char* symbol_rule =
    "libFAUDES names are printable ASCII without blanks, '\"' or '#'";

// The kinds of libFAUDES's Token::Type(), which decides how an element is read.
enum class kind : std::uint8_t {
  eof,
  begin,    // <Tag ...>; an empty tag <Tag/> comes as begin then end
  end,      // </Tag>
  string,   // quoted, or bare and not a number
  integer,  // bare decimal (libFAUDES's Integer): a state index in state positions
  hex,      // bare 0x...: a flag word (Integer16)
  boolean,  // bare true/false: libFAUDES counts it as an integer, and skips it as attribute
  number,   // bare number with sign or decimal point (Float): a name, or a skipped attribute
  option,   // +...+ (text holds what is between the pluses)
};

// libFAUDES's IsInteger(): the token is read as a state index.
bool is_integer(kind k) {
  return k == kind::integer || k == kind::hex || k == kind::boolean;
}
// A token that names an element (libFAUDES's IsString() minus options, which musel rejects
// where an element is expected: there they are a misplaced attribute, not a name).
bool is_element(kind k) {
  return k == kind::string || k == kind::integer || k == kind::hex || k == kind::boolean ||
         k == kind::number;
}

constexpr std::uint64_t saturated = std::numeric_limits<std::uint64_t>::max();

// Token::InterpretNumber: which bare tokens are numbers, and of what kind.
kind classify(std::string_view s, std::uint64_t& value) {
  value = 0;
  if (s == "inf" || s == "-inf") {
    value = saturated;
    return kind::integer;
  }
  if (s == "true" || s == "True") {
    value = 1;
    return kind::boolean;
  }
  if (s == "false" || s == "False") return kind::boolean;
  int base = 10;
  int comma = -1;
  bool minus = false;
  bool ok = false;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == 'x' && v == 0 && i == 1 && comma < 0 && !minus) {
      base = 16;
      continue;
    }
    if (c == '-' && i == 0) {
      minus = true;
      continue;
    }
    if (c == '.' && comma < 0 && base == 10) {
      comma = 0;
      continue;
    }
    if (base == 10 ? !is_digit(c) : !is_xdigit(c)) return kind::string;
    unsigned d = is_digit(c) ? unsigned(c - '0') : unsigned((c | 0x20) - 'a' + 10);
    if (comma >= 0) {
      ++comma;  // digits after the point only matter for Float, which musel never uses
    } else {
      v = v > (saturated - d) / unsigned(base) ? saturated : v * unsigned(base) + d;
    }
    ok = true;
  }
  if (!ok) return kind::string;
  if (comma > 0 || minus) return kind::number;
  value = v;
  return base == 16 ? kind::hex : kind::integer;
}

// ---------------------------------------------------------------------------------------
// Tokens

struct attribute {
  std::string name;
  std::string value;
};

struct token {
  kind k = kind::eof;
  bool quoted = false;
  std::string text;  // name, tag name or option letters, entities decoded
  std::uint64_t value = 0;
  int line = 1;
  int column = 1;
  std::vector<attribute> attrs;  // begin tags only

  const std::string* attr(std::string_view name) const {
    for (const auto& a : attrs)
      if (a.name == name) return &a.value;
    return nullptr;
  }
};

// How a token reads in a message.
std::string describe(const token& t) {
  switch (t.k) {
    case kind::eof:
      return "end of file";
    case kind::begin:
      return fmt::format("<{}>", t.text);
    case kind::end:
      return fmt::format("</{}>", t.text);
    case kind::option:
      return fmt::format("option '+{}+'", t.text);
    default:
      return t.quoted ? fmt::format("\"{}\"", t.text) : fmt::format("'{}'", t.text);
  }
}

// An attribute value as libFAUDES's AttributeIntegerValue sees it.
std::optional<std::uint64_t> integer_value(const std::string* s) {
  if (!s) return std::nullopt;
  std::uint64_t v = 0;
  if (is_integer(classify(*s, v))) return v;
  return std::nullopt;
}

class lexer {
 public:
  lexer(std::string_view text, const std::string& source)
      : p_(text.data()), end_(text.data() + text.size()), line_start_(p_), source_(source) {
    advance();
  }

  const token& cur() const noexcept { return tok_; }

  [[noreturn]] void fail(int line, int column, std::string message) const {
    throw parse_error(diagnostic{source_, line, column, std::move(message)});
  }
  [[noreturn]] void fail(const token& t, std::string message) const {
    fail(t.line, t.column, std::move(message));
  }
  diagnostic at(const token& t, std::string message) const {
    return diagnostic{source_, t.line, t.column, std::move(message)};
  }

  void advance() {
    if (pending_end_) {  // the end half of an empty tag <Tag/>
      pending_end_ = false;
      tok_.k = kind::end;
      tok_.attrs.clear();
      return;
    }
    for (;;) {
      skip_space();
      tok_.line = line_;
      tok_.column = column();
      tok_.quoted = false;
      tok_.value = 0;
      tok_.text.clear();
      tok_.attrs.clear();
      if (p_ == end_) {
        tok_.k = kind::eof;
        return;
      }
      const char c = *p_;
      if (c == '<') {
        if (read_markup()) return;
        continue;  // comment, processing instruction or DOCTYPE: no token
      }
      if (c == '"' || c == '\'') {
        get();
        read_delimited(c, tok_.text, tok_.line, tok_.column, "quoted string");
        tok_.k = kind::string;
        tok_.quoted = true;
        return;
      }
      if (c == '+') {
        get();
        read_delimited('+', tok_.text, tok_.line, tok_.column, "option");
        tok_.k = kind::option;
        return;
      }
      if (c == '=') fail(line_, column(), "binary tokens (=...=) are not supported in .gen files");
      if (c == '>') fail(line_, column(), "unexpected '>'");
      read_bare(tok_.text);
      tok_.k = classify(tok_.text, tok_.value);
      return;
    }
  }

 private:
  char get() {
    const char c = *p_++;
    if (c == '\n') {
      ++line_;
      line_start_ = p_;
    }
    return c;
  }
  int column() const { return static_cast<int>(p_ - line_start_) + 1; }
  bool starts_with(std::string_view s) const {
    return static_cast<std::size_t>(end_ - p_) >= s.size() &&
           std::memcmp(p_, s.data(), s.size()) == 0;
  }

  // Blanks, control characters and `%` comments (to the end of the line), as Token::ReadSpace.
  void skip_space() {
    for (;;) {
      while (p_ != end_ && is_space(static_cast<unsigned char>(*p_))) get();
      if (p_ != end_ && *p_ == '%') {
        while (p_ != end_ && *p_ != '\n' && *p_ != '\r') get();
        continue;
      }
      return;
    }
  }

  // Appends one character of a name, decoding &amp; &quot; &apos; &lt; &gt; as
  // Token::ReadEscapedString does; `entity` is where an open reference starts in `out`.
  void put(std::string& out, std::size_t& entity, char c, int line, int column) {
    if (entity != std::string::npos) {
      out += c;
      if (c == ' ') fail(line, column, "blank inside a character reference ('&...;')");
      if (c != ';') return;
      std::string_view ref(out.data() + entity, out.size() - entity);
      char decoded = 0;
      if (ref == "&amp;") decoded = '&';
      if (ref == "&quot;") decoded = '"';
      if (ref == "&apos;") decoded = '\'';
      if (ref == "&lt;") decoded = '<';
      if (ref == "&gt;") decoded = '>';
      if (decoded) {
        out.resize(entity);
        out += decoded;
      }  // an unknown reference stays as written
      entity = std::string::npos;
      return;
    }
    if (c == '&') entity = out.size();
    out += c;
  }

  // A quoted string or option up to `stop`. libFAUDES ends the text at '<' or '>' and then
  // swallows that character as if it closed the string; musel says so instead.
  void read_delimited(char stop, std::string& out, int line, int column, const char* what) {
    std::size_t entity = std::string::npos;
    bool in_control_run = false;
    for (;;) {
      if (p_ == end_) fail(line, column, fmt::format("unterminated {}", what));
      const char c = *p_;
      if (c == '<' || c == '>') {
        fail(line_, this->column(),
             fmt::format("'{}' inside a {} (write {})", c, what, c == '<' ? "&lt;" : "&gt;"));
      }
      if (c == stop) {
        get();
        return;
      }
      const int l = line_, col = this->column();
      char d = get();
      // A run of control characters (a line break inside quotes) reads as one blank.
      if (is_control(static_cast<unsigned char>(d))) {
        if (in_control_run) continue;
        in_control_run = true;
        d = ' ';
      } else {
        in_control_run = false;
      }
      put(out, entity, d, l, col);
    }
  }

  // A bare token: up to a blank, a control character, '<' or '>'.
  void read_bare(std::string& out) {
    std::size_t entity = std::string::npos;
    while (p_ != end_) {
      const char c = *p_;
      if (c == '<' || c == '>' || is_space(static_cast<unsigned char>(c))) break;
      const int l = line_, col = column();
      put(out, entity, get(), l, col);
    }
  }

  void skip_until(std::string_view close, int line, int column, const char* what) {
    while (p_ != end_ && !starts_with(close)) get();
    if (p_ == end_) fail(line, column, fmt::format("unterminated {}", what));
    for (std::size_t i = 0; i < close.size(); ++i) get();
  }

  void skip_tag_space() {
    while (p_ != end_ && is_space(static_cast<unsigned char>(*p_))) get();
  }

  void read_tag_name(std::string& out) {
    while (p_ != end_) {
      const char c = *p_;
      if (c == '>' || c == '/' || c == '<' || c == '=' || is_space(static_cast<unsigned char>(c)))
        break;
      out += get();
    }
  }

  // Returns false for markup that carries no token (comments, <?...?>, <!DOCTYPE ...>).
  bool read_markup() {
    const int line = line_, col = column();
    get();  // '<'
    if (p_ == end_) fail(line, col, "unterminated tag");
    if (starts_with("!--")) {
      skip_until("-->", line, col, "comment <!-- ... -->");
      return false;
    }
    if (starts_with("![CDATA[")) {
      for (int i = 0; i < 8; ++i) get();
      while (p_ != end_ && !starts_with("]]>")) tok_.text += get();
      if (p_ == end_) fail(line, col, "unterminated <![CDATA[ ... ]]>");
      for (int i = 0; i < 3; ++i) get();
      tok_.k = kind::string;
      tok_.quoted = true;
      return true;
    }
    if (starts_with("!D") || starts_with("!d") || *p_ == '?') {
      skip_until(*p_ == '?' ? "?>" : ">", line, col, "markup declaration");
      return false;
    }
    if (*p_ == '/') {
      get();
      read_tag_name(tok_.text);
      skip_tag_space();
      if (tok_.text.empty() || p_ == end_ || *p_ != '>') fail(line, col, "malformed end tag");
      get();
      tok_.k = kind::end;
      return true;
    }
    if (!(is_alpha(*p_) || *p_ == '_' || *p_ == ':')) fail(line, col, "malformed tag");
    read_tag_name(tok_.text);
    for (;;) {
      skip_tag_space();
      if (p_ == end_) fail(line, col, fmt::format("unterminated tag <{}", tok_.text));
      if (*p_ == '>' || *p_ == '/') break;
      attribute a;
      const int al = line_, acol = column();
      read_tag_name(a.name);
      skip_tag_space();
      if (a.name.empty() || p_ == end_ || *p_ != '=')
        fail(al, acol, fmt::format("malformed attribute in tag <{}>", tok_.text));
      get();
      skip_tag_space();
      if (p_ == end_) fail(line, col, fmt::format("unterminated tag <{}", tok_.text));
      if (*p_ == '"' || *p_ == '\'') {
        const char q = get();
        read_delimited(q, a.value, line_, column(), "attribute value");
      } else {
        read_bare(a.value);
        if (a.value.empty()) fail(al, acol, fmt::format("attribute '{}' has no value", a.name));
      }
      tok_.attrs.push_back(std::move(a));
    }
    if (*p_ == '/') {
      get();
      pending_end_ = true;
    }
    if (p_ == end_ || *p_ != '>') fail(line, col, fmt::format("malformed tag <{}>", tok_.text));
    get();
    tok_.k = kind::begin;
    return true;
  }

  const char* p_;
  const char* end_;
  const char* line_start_;
  int line_ = 1;
  const std::string& source_;
  token tok_;
  bool pending_end_ = false;
};

// ---------------------------------------------------------------------------------------
// The generator being read

struct string_hash {
  using is_transparent = void;
  std::size_t operator()(std::string_view s) const noexcept {
    return std::hash<std::string_view>{}(s);
  }
};
using name_map = std::unordered_map<std::string, std::uint32_t, string_hash, std::equal_to<>>;

// libFAUDES state index -> provisional state id. Indices up to `dense_limit` live in a
// vector (the usual 1..n), larger ones in a hash map, so a stray index like 4000000000
// costs no memory.
class index_map {
 public:
  explicit index_map(std::size_t dense_limit) : dense_limit_(dense_limit) {}
  std::optional<std::uint32_t> find(std::uint64_t k) const {
    if (k < dense_limit_) {
      if (k < dense_.size() && dense_[k] != none) return dense_[k];
      return std::nullopt;
    }
    auto it = sparse_.find(k);
    if (it == sparse_.end()) return std::nullopt;
    return it->second;
  }
  void insert(std::uint64_t k, std::uint32_t id) {
    if (k < dense_limit_) {
      if (k >= dense_.size()) dense_.resize(std::max<std::size_t>(k + 1, 2 * dense_.size()), none);
      dense_[k] = id;
    } else {
      sparse_.emplace(k, id);
    }
  }

 private:
  static constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
  std::size_t dense_limit_;
  std::vector<std::uint32_t> dense_;
  std::unordered_map<std::uint64_t, std::uint32_t> sparse_;
};

// libFAUDES indices are 32-bit.
constexpr std::uint64_t max_index = std::numeric_limits<std::uint32_t>::max();

// A file may declare at most this many states: 64 per byte of text, and at least 2^20.
// Explicit states and transitions cost bytes, so the limit never binds a real file; it stops
// a 30-byte `<Consecutive> 1 4000000000 </Consecutive>` from allocating gigabytes.
std::size_t state_limit(std::size_t text_size) {
  const std::size_t by_size =
      text_size > (std::size_t(1) << 40) ? std::size_t(1) << 46 : 64 * text_size;
  return std::min<std::size_t>(std::max<std::size_t>(std::size_t(1) << 20, by_size), no_state - 1);
}

struct location {
  int line;
  int column;
};

class gen_reader {
 public:
  gen_reader(const std::string& text, const std::string& source)
      : lex_(text, source),
        source_(source),
        text_size_(text.size()),
        limit_(state_limit(text.size())),
        by_index_(limit_) {}

  automaton read() {
    read_header();
    if (at_begin("Alphabet") || at_begin("A")) read_alphabet();
    bool xml = false;
    if (at_begin("States") || at_begin("S")) {
      read_states();
    } else if (at_begin("StateSet")) {
      if (name_is_token_) {
        lex_.fail(cur(),
                  "<StateSet> belongs to the XML variant, which libFAUDES reads only when the "
                  "generator's name is a name= attribute");
      }
      xml = true;
      read_xml_states();
    }
    if (xml) {
      if (!at_begin("TransitionRelation"))
        lex_.fail(cur(), fmt::format("expected <TransitionRelation>, found {}", describe(cur())));
      read_xml_transitions();
    } else if (at_begin("TransRel") || at_begin("T")) {
      read_transitions();
    } else if (at_begin("TransitionRelation")) {
      lex_.fail(cur(), "<TransitionRelation> (XML variant) needs a <StateSet> before it");
    } else {
      lex_.fail(cur(), fmt::format("expected <TransRel>, found {}", describe(cur())));
    }
    finish_states();
    build_transitions();
    if (!xml) {
      if (at_begin("InitStates") || at_begin("I")) read_state_set(initial_);
      if (at_begin("MarkedStates") || at_begin("M")) read_state_set(marked_);
    }
    skip_tail(!xml);
    check_initial();
    if (!issues_.empty()) throw parse_error(std::move(issues_));
    return assemble();
  }

 private:
  struct state_rec {
    std::uint64_t index;
    std::string name;  // empty: anonymous
  };
  struct event_rec {
    std::string name;
    bool controllable;
  };
  struct pending {
    std::uint32_t from, event, to;
    location where;
  };
  struct state_ref {
    std::uint32_t state;  // provisional id until finish_states(), final after
    location where;
  };

  const token& cur() const { return lex_.cur(); }
  bool at_begin(std::string_view tag) const { return cur().k == kind::begin && cur().text == tag; }

  // Consumes the end tag of the section `label` opened at `open_line`. Another end tag, or the
  // end of the file, is an error.
  bool at_section_end(const std::string& label, int open_line) {
    const token& t = cur();
    if (t.k == kind::end) {
      if (t.text != label) {
        lex_.fail(t, fmt::format("</{}> does not close <{}> (opened at line {})", t.text, label,
                                 open_line));
      }
      lex_.advance();
      return true;
    }
    if (t.k == kind::eof) {
      lex_.fail(t, fmt::format("end of file inside <{}> (opened at line {})", label, open_line));
    }
    return false;
  }

  // Skips a whole section, nested sections included; the current token is its begin tag.
  void skip_section() {
    std::vector<std::pair<std::string, int>> open;
    do {
      const token& t = cur();
      if (t.k == kind::begin) {
        open.emplace_back(t.text, t.line);
      } else if (t.k == kind::end) {
        if (t.text != open.back().first) {
          lex_.fail(t, fmt::format("</{}> does not close <{}> (opened at line {})", t.text,
                                   open.back().first, open.back().second));
        }
        open.pop_back();
      } else if (t.k == kind::eof) {
        lex_.fail(t, fmt::format("end of file inside <{}> (opened at line {})", open.back().first,
                                 open.back().second));
      }
      lex_.advance();
    } while (!open.empty());
  }

  // Skips what is left of the section `label`, nested sections included, and its end tag.
  void skip_rest_of(const std::string& label, int open_line) {
    while (!at_section_end(label, open_line)) {
      if (cur().k == kind::begin)
        skip_section();
      else
        lex_.advance();
    }
  }

  // AttributeVoid::Skip: what follows an element up to the next name or index is an attribute
  // musel does not use (options, flag words, <Colors>, <Invariant>, <Timing>, ...).
  void skip_attributes() {
    for (;;) {
      const token& t = cur();
      switch (t.k) {
        case kind::option:
        case kind::hex:
        case kind::boolean:
        case kind::number:
          lex_.advance();
          continue;
        case kind::begin:
          if (t.text == "Consecutive") return;
          skip_section();
          continue;
        default:
          return;
      }
    }
  }

  void read_header() {
    const token& t = cur();
    if (t.k != kind::begin || t.text != "Generator")
      lex_.fail(t, fmt::format("expected <Generator>, found {}", describe(t)));
    generator_line_ = t.line;
    if (const std::string* n = t.attr("name")) name_ = *n;
    lex_.advance();
    // A token right after the tag is the name (and rules out the XML variant).
    if (is_element(cur().k) || cur().k == kind::option) {
      name_ = cur().text;
      name_is_token_ = true;
      lex_.advance();
    }
  }

  void check_symbol(const token& t, std::string_view name, const char* what) {
    if (!valid_symbol(name)) {
      lex_.fail(t, fmt::format("{} name '{}' is not valid: {}", what, name, symbol_rule));
    }
  }

  // ---- alphabet

  std::uint32_t add_event(const token& t, std::string_view name, bool controllable) {
    check_symbol(t, name, "event");
    if (auto it = event_ids_.find(name); it != event_ids_.end()) {
      events_[it->second].controllable = controllable;  // libFAUDES: the last attribute counts
      return it->second;
    }
    auto id = static_cast<std::uint32_t>(events_.size());
    events_.push_back({std::string(name), controllable});
    event_ids_.emplace(std::string(name), id);
    return id;
  }

  // AttributeCFlags::DoRead: one option (+C+ sets, +c+ clears controllability) or one flag
  // word (bit 0), or the XML tags <Controllable/>, <Flags value=.../> and their kin.
  bool read_event_flags() {
    bool controllable = false;
    const token& t = cur();
    if (t.k == kind::hex) {
      controllable = (t.value & 1) != 0;
      lex_.advance();
      return controllable;
    }
    if (t.k == kind::option) {
      if (t.text.find('C') != std::string::npos) controllable = true;
      if (t.text.find('c') != std::string::npos) controllable = false;
      lex_.advance();
      return controllable;
    }
    for (;;) {
      if (at_begin("Flags")) {
        controllable = (integer_value(cur().attr("value")).value_or(0) & 1) != 0;
      } else if (at_begin("Controllable")) {
        controllable = integer_value(cur().attr("value")).value_or(1) != 0;
      } else if (!(at_begin("Observable") || at_begin("Forcible") || at_begin("HighLevel") ||
                   at_begin("LowLevel"))) {
        return controllable;
      }
      skip_section();
    }
  }

  void read_alphabet() {
    const std::string label = cur().text;
    const int open_line = cur().line;
    lex_.advance();
    while (!at_section_end(label, open_line)) {
      const token& t = cur();
      if (t.k == kind::begin && t.text == "Event") {
        const token tag = t;
        const std::string* n = tag.attr("name");
        lex_.advance();
        bool controllable = read_event_flags();
        skip_rest_of("Event", tag.line);  // the rest of <Event> is not ours
        add_event(tag, n ? std::string_view(*n) : std::string_view(), controllable);
        continue;
      }
      if (is_element(t.k)) {
        const token name = t;
        lex_.advance();
        bool controllable = read_event_flags();
        skip_attributes();
        add_event(name, name.text, controllable);
        continue;
      }
      if (t.k == kind::option)
        lex_.fail(t, fmt::format("{} does not follow an event", describe(t)));
      lex_.fail(t, fmt::format("unexpected {} in <{}>", describe(t), label));
    }
  }

  // ---- states

  // `written` is the index as the file writes it, for messages (a huge number saturates).
  std::uint32_t add_state(const token& t, std::uint64_t index, std::string name,
                          const char* section, std::string_view written = {}) {
    if (index == 0) lex_.fail(t, "state index 0 is invalid: libFAUDES indices start at 1");
    if (index > max_index) {
      lex_.fail(t, fmt::format("state index {} is out of range (libFAUDES indices are at most {})",
                               written.empty() ? std::to_string(index) : std::string(written),
                               max_index));
    }
    if (states_.size() >= limit_) {
      lex_.fail(
          t, fmt::format("too many states: at most {} for a file of {} bytes", limit_, text_size_));
    }
    if (by_index_.find(index)) {
      lex_.fail(t, fmt::format("state index {} appears twice in <{}>", index, section));
    }
    auto id = static_cast<std::uint32_t>(states_.size());
    if (!name.empty()) {
      if (!state_ids_.emplace(name, id).second)
        lex_.fail(t, fmt::format("state '{}' appears twice in <{}>", name, section));
    }
    by_index_.insert(index, id);
    max_index_ = std::max(max_index_, index);
    states_.push_back({index, std::move(name)});
    return id;
  }

  // <Consecutive> a b </Consecutive>: the anonymous states a..b (a_text, b_text as written).
  void add_range(const token& t, std::uint64_t from, std::uint64_t to, std::string_view from_text,
                 std::string_view to_text, const char* section) {
    if (from == 0 || to < from)
      lex_.fail(t, fmt::format("invalid <Consecutive> range {} to {}", from_text, to_text));
    if (to > max_index) add_state(t, to, {}, section, to_text);  // fails: out of range
    if (to - from >= limit_ - states_.size())
      lex_.fail(
          t, fmt::format("too many states: at most {} for a file of {} bytes", limit_, text_size_));
    for (std::uint64_t k = from; k <= to; ++k) add_state(t, k, {}, section);
  }

  void read_states() {
    const std::string label = cur().text;
    const int open_line = cur().line;
    lex_.advance();
    // A named state gets the index of its position (symnext in libFAUDES) unless `name#k`
    // gives one; a section must use the suffix on all its names or on none.
    std::uint64_t position = 1;
    std::optional<bool> suffixed;
    while (!at_section_end(label, open_line)) {
      const token& t = cur();
      if (is_integer(t.k)) {
        add_state(t, t.value, {}, "States", t.text);
        ++position;
        lex_.advance();
        skip_attributes();
        continue;
      }
      if (is_element(t.k)) {
        std::string_view name = t.text;
        std::uint64_t index = position;
        std::string_view written;
        const std::size_t hash = name.find('#');
        const bool has_suffix = hash != std::string_view::npos;
        if (suffixed && *suffixed != has_suffix)
          lex_.fail(t, "<States> mixes names with and without a #index suffix");
        suffixed = has_suffix;
        if (has_suffix && hash + 1 < name.size()) {
          std::string_view digits = name.substr(hash + 1);
          if (!std::all_of(digits.begin(), digits.end(), is_digit))
            lex_.fail(t, fmt::format("invalid index suffix in '{}'", name));
          classify(digits, index);
          written = digits;
          name = name.substr(0, hash);
        }
        // An empty name (`""` or `#k`) declares an anonymous state, as in libFAUDES.
        if (!name.empty()) check_symbol(t, name, "state");
        add_state(t, index, std::string(name), "States", written);
        ++position;
        lex_.advance();
        skip_attributes();
        continue;
      }
      if (t.k == kind::begin && t.text == "Consecutive") {
        const token tag = t;
        lex_.advance();
        const token first = cur();
        if (!is_integer(first.k)) lex_.fail(first, "<Consecutive> needs two state indices");
        lex_.advance();
        const token last = cur();
        if (!is_integer(last.k)) lex_.fail(last, "<Consecutive> needs two state indices");
        lex_.advance();
        skip_rest_of("Consecutive", tag.line);
        add_range(tag, first.value, last.value, first.text, last.text, "States");
        position += last.value - first.value + 1;
        continue;
      }
      if (t.k == kind::option) lex_.fail(t, fmt::format("{} does not follow a state", describe(t)));
      lex_.fail(t, fmt::format("unexpected {} in <{}>", describe(t), label));
    }
  }

  // XML variant: <StateSet> with <State id=... name=...> carrying <Initial/> and <Marked/>.
  void read_xml_states() {
    const int open_line = cur().line;
    lex_.advance();
    while (!at_section_end("StateSet", open_line)) {
      const token& t = cur();
      if (t.k == kind::begin && t.text == "Consecutive") {
        const std::string* from = t.attr("from");
        const std::string* to = t.attr("to");
        add_range(t, integer_value(from).value_or(0), integer_value(to).value_or(0),
                  from ? std::string_view(*from) : "none", to ? std::string_view(*to) : "none",
                  "StateSet");
        skip_section();
        continue;
      }
      if (t.k == kind::begin && t.text == "State") {
        const token tag = t;
        const std::uint64_t index = integer_value(tag.attr("id")).value_or(0);
        if (index == 0) lex_.fail(tag, "<State> needs an id=\"k\" attribute (k >= 1)");
        std::string name;
        if (const std::string* n = tag.attr("name")) name = *n;
        if (!name.empty()) check_symbol(tag, name, "state");
        const std::uint32_t id =
            add_state(tag, index, std::move(name), "StateSet", *tag.attr("id"));
        lex_.advance();
        while (!at_section_end("State", tag.line)) {
          const token& inner = cur();
          if (inner.k == kind::begin) {
            const bool on = integer_value(inner.attr("value")).value_or(1) != 0;
            if (inner.text == "Initial" && on) initial_.push_back({id, {inner.line, inner.column}});
            if (inner.text == "Marked" && on) marked_.push_back({id, {inner.line, inner.column}});
            skip_section();
          } else {
            lex_.advance();
          }
        }
        continue;
      }
      if (t.k == kind::begin)
        skip_section();
      else
        lex_.advance();  // libFAUDES ignores loose tokens here
    }
  }

  std::vector<std::string> state_names_for_hint() const {
    std::vector<std::string> names;
    names.reserve(states_.size());
    for (const auto& s : states_)
      if (!s.name.empty()) names.push_back(s.name);
    return names;
  }

  // A state named or numbered by the current token. In <TransRel> without a <States>
  // section the first state token decides: integers then introduce states by index, or names
  // by name (libFAUDES's isx/isn), and the other kind may only refer to existing states.
  std::uint32_t state_token(bool implicit_index, bool implicit_name, bool* introduced_index,
                            bool* introduced_name, const char* expected) {
    const token& t = cur();
    if (is_integer(t.k)) {
      std::uint32_t id;
      if (auto found = by_index_.find(t.value)) {
        id = *found;
      } else if (implicit_index) {
        id = add_state(t, t.value, {}, "TransRel", t.text);
        *introduced_index = true;
      } else {
        lex_.fail(t, fmt::format("unknown state index {}", t.text));  // as written
      }
      lex_.advance();
      return id;
    }
    if (is_element(t.k)) {
      std::uint32_t id;
      if (auto it = state_ids_.find(std::string_view(t.text)); it != state_ids_.end()) {
        id = it->second;
      } else if (implicit_name) {
        check_symbol(t, t.text, "state");
        if (max_index_ >= max_index) lex_.fail(t, "state index out of range");
        id = add_state(t, max_index_ + 1, t.text, "TransRel");
        *introduced_name = true;
      } else {
        lex_.fail(t, fmt::format("unknown state '{}'{}", t.text,
                                 did_you_mean(t.text, state_names_for_hint())));
      }
      lex_.advance();
      return id;
    }
    lex_.fail(t, fmt::format("expected {}, found {}", expected, describe(t)));
  }

  // ---- transitions

  void read_transitions() {
    const std::string label = cur().text;
    const int open_line = cur().line;
    lex_.advance();
    // libFAUDES 2.24e: an empty state set or alphabet is introduced by the transitions.
    bool by_index = states_.empty();
    bool by_name = states_.empty();
    const bool new_events = events_.empty();
    while (!at_section_end(label, open_line)) {
      const location where{cur().line, cur().column};
      bool introduced_index = false, introduced_name = false;
      const std::uint32_t from =
          state_token(by_index, by_name, &introduced_index, &introduced_name, "a state");
      if (introduced_index) by_name = false;
      if (introduced_name) by_index = false;

      const token& e = cur();
      if (!is_element(e.k)) lex_.fail(e, fmt::format("expected an event, found {}", describe(e)));
      std::uint32_t event;
      if (auto it = event_ids_.find(std::string_view(e.text)); it != event_ids_.end()) {
        event = it->second;
      } else if (new_events) {
        event = add_event(e, e.text, false);
      } else {
        std::vector<std::string> names;
        for (const auto& ev : events_) names.push_back(ev.name);
        lex_.fail(e, fmt::format("event '{}' is not in the alphabet{}", e.text,
                                 did_you_mean(e.text, names)));
      }
      lex_.advance();

      introduced_index = introduced_name = false;
      const std::uint32_t to =
          state_token(by_index, by_name, &introduced_index, &introduced_name, "a target state");
      if (introduced_index) by_name = false;
      if (introduced_name) by_index = false;
      skip_attributes();
      pending_.push_back({from, event, to, where});
    }
  }

  std::optional<std::uint32_t> xml_state(const std::string* v) {
    if (!v) return std::nullopt;
    if (auto k = integer_value(v)) return by_index_.find(*k);
    if (auto it = state_ids_.find(std::string_view(*v)); it != state_ids_.end()) return it->second;
    return std::nullopt;
  }

  void read_xml_transitions() {
    const int open_line = cur().line;
    lex_.advance();
    while (!at_section_end("TransitionRelation", open_line)) {
      const token& t = cur();
      if (t.k == kind::begin && t.text == "Transition") {
        const std::string* x1 = t.attr("x1");
        const std::string* ev = t.attr("event");
        const std::string* x2 = t.attr("x2");
        if (!x1 || !ev || !x2) lex_.fail(t, "<Transition> needs the attributes x1, event and x2");
        auto from = xml_state(x1);
        if (!from) lex_.fail(t, fmt::format("unknown state '{}'", *x1));
        auto to = xml_state(x2);
        if (!to) lex_.fail(t, fmt::format("unknown state '{}'", *x2));
        auto e = event_ids_.find(std::string_view(*ev));
        if (e == event_ids_.end())
          lex_.fail(t, fmt::format("event '{}' is not in the alphabet", *ev));
        pending_.push_back({*from, e->second, *to, {t.line, t.column}});
        skip_section();
        continue;
      }
      if (t.k == kind::begin)
        skip_section();
      else
        lex_.advance();
    }
  }

  // ---- after the transitions: final state ids, names, CSR

  // musel ids follow libFAUDES's indices in increasing order, libFAUDES's own state order.
  // Naming: a state without a name gets the name "#k", its index as libFAUDES prints it (and
  // as to_gen writes back as that index), so that messages and converted files show the
  // file's 1, 2, ... and not musel's 0-based ids.
  void finish_states() {
    const std::size_t n = states_.size();
    order_.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) order_[i] = i;
    auto by_file_index = [&](std::uint32_t a, std::uint32_t b) {
      return states_[a].index < states_[b].index;
    };
    if (!std::is_sorted(order_.begin(), order_.end(), by_file_index))
      std::sort(order_.begin(), order_.end(), by_file_index);
    final_.resize(n);
    for (std::uint32_t pos = 0; pos < n; ++pos) final_[order_[pos]] = pos;

    bool any_named = false;
    for (const auto& s : states_) any_named = any_named || !s.name.empty();
    named_ = any_named || n > 0;
    for (auto& s : states_)
      if (s.name.empty() && named_) s.name = fmt::format("#{}", s.index);
    for (auto& r : initial_) r.state = final_[r.state];
    for (auto& r : marked_) r.state = final_[r.state];
  }

  // How a state appears in messages: by name, or as #k like libFAUDES's anonymous states.
  std::string display(std::uint32_t final_id) const {
    const state_rec& s = states_[order_[final_id]];
    return s.name.empty() ? fmt::format("#{}", s.index) : s.name;
  }

  // Buckets the transitions per source state (stable, so file order survives), sorts each
  // row by event, drops exact repeats and finds the first nondeterministic choice in file
  // order.
  void build_transitions() {
    const std::size_t n = states_.size();
    offsets_.assign(n + 1, 0);
    for (auto& t : pending_) {
      t.from = final_[t.from];
      t.to = final_[t.to];
      ++offsets_[t.from + 1];
    }
    for (std::size_t s = 0; s < n; ++s) offsets_[s + 1] += offsets_[s];
    std::vector<std::uint32_t> bucket(pending_.size());
    {
      std::vector<std::uint64_t> fill(offsets_.begin(), offsets_.end() - 1);
      for (std::uint32_t i = 0; i < pending_.size(); ++i) bucket[fill[pending_[i].from]++] = i;
    }
    std::size_t conflict = std::numeric_limits<std::size_t>::max();
    std::size_t conflict_first = 0;
    transitions_.reserve(pending_.size());
    std::vector<std::uint64_t> row_start(n + 1, 0);
    for (std::size_t s = 0; s < n; ++s) {
      auto begin = bucket.begin() + static_cast<std::ptrdiff_t>(offsets_[s]);
      auto end = bucket.begin() + static_cast<std::ptrdiff_t>(offsets_[s + 1]);
      std::sort(begin, end, [&](std::uint32_t a, std::uint32_t b) {
        return pending_[a].event != pending_[b].event ? pending_[a].event < pending_[b].event
                                                      : a < b;
      });
      row_start[s] = transitions_.size();
      for (auto it = begin; it != end;) {
        const pending& first = pending_[*it];
        transitions_.push_back({first.event, first.to});
        auto group_end = it + 1;
        for (; group_end != end && pending_[*group_end].event == first.event; ++group_end) {
          if (pending_[*group_end].to != first.to && *group_end < conflict) {
            conflict = *group_end;
            conflict_first = *it;
            break;
          }
        }
        while (group_end != end && pending_[*group_end].event == first.event) ++group_end;
        it = group_end;
      }
    }
    row_start[n] = transitions_.size();
    offsets_ = std::move(row_start);
    if (conflict != std::numeric_limits<std::size_t>::max()) {
      const pending& a = pending_[conflict_first];
      const pending& b = pending_[conflict];
      issues_.push_back(diagnostic{
          source_, b.where.line, b.where.column,
          fmt::format("nondeterministic: state '{}' has two transitions on event '{}' (to '{}' "
                      "and to '{}'); musel needs deterministic automata",
                      display(b.from), events_[b.event].name, display(a.to), display(b.to))});
    }
  }

  // ---- initial and marked states

  void read_state_set(std::vector<state_ref>& out) {
    const std::string label = cur().text;
    const int open_line = cur().line;
    lex_.advance();
    // `written`: the index as the file has it (a huge one saturates k).
    auto by_index = [&](const token& t, std::uint64_t k, std::string_view written) {
      auto found = by_index_.find(k);
      if (!found) lex_.fail(t, fmt::format("unknown state index {}", written));
      out.push_back({final_[*found], {t.line, t.column}});
    };
    while (!at_section_end(label, open_line)) {
      const token& t = cur();
      if (is_integer(t.k)) {
        by_index(t, t.value, t.text);
        lex_.advance();
        skip_attributes();
        continue;
      }
      if (is_element(t.k)) {
        if (t.text.find('#') != std::string::npos)
          lex_.fail(t, fmt::format("'{}': #index suffixes belong in <States> only", t.text));
        auto it = state_ids_.find(std::string_view(t.text));
        if (it == state_ids_.end()) {
          lex_.fail(t, fmt::format("unknown state '{}'{}", t.text,
                                   did_you_mean(t.text, state_names_for_hint())));
        }
        out.push_back({final_[it->second], {t.line, t.column}});
        lex_.advance();
        skip_attributes();
        continue;
      }
      if (t.k == kind::begin && t.text == "State") {
        std::optional<std::uint32_t> s;
        if (auto k = integer_value(t.attr("id")))
          s = by_index_.find(*k);
        else if (const std::string* n = t.attr("name"))
          if (auto it = state_ids_.find(std::string_view(*n)); it != state_ids_.end())
            s = it->second;
        if (!s) lex_.fail(t, "<State> names no state of this generator");
        out.push_back({final_[*s], {t.line, t.column}});
        skip_section();
        continue;
      }
      if (t.k == kind::begin && t.text == "Consecutive") {
        const token tag = t;
        lex_.advance();
        std::uint64_t from = 0, to = 0;
        if (cur().k == kind::end) {  // <Consecutive from=".." to=".."/>
          from = integer_value(tag.attr("from")).value_or(0);
          to = integer_value(tag.attr("to")).value_or(0);
        } else {
          if (!is_integer(cur().k)) lex_.fail(cur(), "<Consecutive> needs two state indices");
          from = cur().value;
          lex_.advance();
          if (!is_integer(cur().k)) lex_.fail(cur(), "<Consecutive> needs two state indices");
          to = cur().value;
          lex_.advance();
        }
        skip_rest_of("Consecutive", tag.line);
        if (from == 0 || to < from)
          lex_.fail(tag, fmt::format("invalid <Consecutive> range {} to {}", from, to));
        // Every index must exist, so this loop ends after at most num_states + 1 steps.
        for (std::uint64_t k = from; k <= to; ++k) by_index(tag, k, std::to_string(k));
        continue;
      }
      if (t.k == kind::begin) {
        skip_section();
        continue;
      }
      if (t.k == kind::option) lex_.fail(t, fmt::format("{} does not follow a state", describe(t)));
      lex_.fail(t, fmt::format("unexpected {} in <{}>", describe(t), label));
    }
  }

  // Everything after the sections, up to </Generator>, is skipped, as libFAUDES does. A native
  // section found here would be dropped by libFAUDES too, which is never what the file means.
  void skip_tail(bool native) {
    for (;;) {
      const token& t = cur();
      if (t.k == kind::end) {
        if (t.text == "Generator") return;  // what follows the generator is not read
        lex_.fail(t, fmt::format("</{}> does not close <Generator> (opened at line {})", t.text,
                                 generator_line_));
      }
      if (t.k == kind::eof) {
        lex_.fail(
            t, fmt::format("end of file inside <Generator> (opened at line {})", generator_line_));
      }
      if (t.k == kind::begin) {
        static constexpr std::string_view native_sections[] = {
            "Alphabet",   "A", "States",       "S", "TransRel", "T",
            "InitStates", "I", "MarkedStates", "M"};
        if (native && std::find(std::begin(native_sections), std::end(native_sections), t.text) !=
                          std::end(native_sections)) {
          lex_.fail(t, fmt::format("{} is out of place: the sections come in the order "
                                   "Alphabet, States, TransRel, InitStates, MarkedStates "
                                   "(libFAUDES would skip this one)",
                                   describe(t)));
        }
        skip_section();
        continue;
      }
      lex_.advance();
    }
  }

  void check_initial() {
    if (initial_.size() < 2) return;
    // Distinct initial states in file order.
    std::vector<unsigned char> seen(states_.size(), 0);
    std::vector<const state_ref*> distinct;
    for (const auto& r : initial_) {
      if (seen[r.state]) continue;
      seen[r.state] = 1;
      distinct.push_back(&r);
    }
    if (distinct.size() < 2) return;
    const std::size_t shown = std::min<std::size_t>(distinct.size(), 4);
    std::string names;
    for (std::size_t i = 0; i < shown; ++i) {
      if (i > 0) names += (i + 1 == shown && distinct.size() == shown) ? " and " : ", ";
      names += fmt::format("'{}'", display(distinct[i]->state));
    }
    if (distinct.size() > shown) names += fmt::format(" and {} more", distinct.size() - shown);
    issues_.push_back(diagnostic{
        source_, distinct[1]->where.line, distinct[1]->where.column,
        fmt::format("{} initial states ({}); musel automata have at most one initial state",
                    distinct.size(), names)});
  }

  automaton assemble() {
    auto table = std::make_shared<event_table>();
    for (const auto& e : events_) table->add(e.name, e.controllable);
    const std::size_t n = states_.size();
    automaton::parts p;
    p.name = std::move(name_);
    p.events = table;
    p.alphabet.assign(events_.size(), 1);  // every event of the file belongs to its alphabet
    p.offsets = std::move(offsets_);
    p.transitions = std::move(transitions_);
    p.chi.assign(n, 0.0);
    p.marked.assign(n, 0);
    for (const auto& r : marked_) p.marked[r.state] = 1;
    if (named_) {
      p.names.reserve(n);
      for (std::uint32_t pos = 0; pos < n; ++pos)
        p.names.push_back(std::move(states_[order_[pos]].name));
    }
    p.initial = initial_.empty() ? no_state : initial_.front().state;
    return automaton::from_parts(std::move(p));
  }

  lexer lex_;
  const std::string& source_;
  std::size_t text_size_;
  std::size_t limit_;
  int generator_line_ = 1;
  std::string name_;
  bool name_is_token_ = false;

  std::vector<event_rec> events_;
  name_map event_ids_;

  std::vector<state_rec> states_;
  name_map state_ids_;
  index_map by_index_;
  std::uint64_t max_index_ = 0;
  std::vector<std::uint32_t> order_;  // final id -> provisional id
  std::vector<std::uint32_t> final_;  // provisional id -> final id
  bool named_ = false;

  std::vector<pending> pending_;
  std::vector<std::uint64_t> offsets_;
  std::vector<transition> transitions_;
  std::vector<state_ref> initial_;
  std::vector<state_ref> marked_;
  std::vector<diagnostic> issues_;
};

// ---------------------------------------------------------------------------------------
// Writing

// Quoted, with the characters the reader would take as markup or references escaped. Always
// quoting keeps names that look like numbers ("1", "true", "0x2") names.
void put_quoted(std::string& out, std::string_view s) {
  out += '"';
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += is_control(static_cast<unsigned char>(c)) ? ' ' : c;
    }
  }
  out += '"';
}

// Appends tokens separated by blanks, breaking lines near 100 columns.
class token_line {
 public:
  explicit token_line(std::string& out) : out_(out), start_(out.size()) {}
  void next() {
    if (out_.size() - start_ > 90) {
      out_ += '\n';
      start_ = out_.size();
    } else if (out_.size() > start_) {
      out_ += ' ';
    }
  }
  void finish() {
    if (out_.size() > start_) out_ += '\n';
  }

 private:
  std::string& out_;
  std::size_t start_;
};

// "#k" with k a libFAUDES index in range: the name the reader gives an anonymous state.
std::optional<std::uint64_t> anonymous_index(std::string_view name) {
  if (name.size() < 2 || name.size() > 11 || name[0] != '#') return std::nullopt;
  std::string_view digits = name.substr(1);
  if (!std::all_of(digits.begin(), digits.end(), is_digit) || digits[0] == '0') return std::nullopt;
  std::uint64_t k = 0;
  classify(digits, k);
  if (k > max_index) return std::nullopt;
  return k;
}

}  // namespace

automaton parse_gen(const std::string& text, const std::string& source) {
  gen_reader reader(text, source);
  return reader.read();
}

automaton read_gen(const std::string& path) {
  return parse_gen(detail::read_file(path, "the .gen file"), path);
}

// The states are written in id order. State s gets libFAUDES index s+1, except that a state
// named "#k" (an anonymous state as parse_gen names it) keeps k where the order allows, so
// that parse_gen(to_gen(g)) gives g back. A state whose name libFAUDES cannot hold is written
// by index; an event whose name libFAUDES cannot hold is a model_error.
std::string to_gen(const automaton& g) {
  const std::size_t n = g.num_states();
  const event_table& table = g.events();
  const std::vector<event_id> alphabet = g.alphabet();
  for (event_id e : alphabet) {
    if (!valid_symbol(table.name(e))) {
      throw model_error(fmt::format("event '{}' cannot be written to a .gen file: {}",
                                    table.name(e), symbol_rule));
    }
  }

  std::vector<std::uint64_t> index(n);
  std::vector<unsigned char> anonymous(n, 1);
  bool dense = true;
  std::uint64_t prev = 0;
  for (state_id s = 0; s < n; ++s) {
    std::uint64_t k = prev + 1;
    if (g.has_state_names()) {
      const std::string name = g.state_name(s);
      if (auto a = anonymous_index(name); a && *a > prev && n - s <= max_index - *a + 1) {
        k = *a;
      } else if (valid_symbol(name)) {
        anonymous[s] = 0;
      }
    }
    index[s] = k;
    dense = dense && k == s + 1;
    prev = k;
  }

  std::string out;
  out.reserve(64 + 16 * n + 24 * g.num_transitions());
  auto put_state = [&](state_id s) {
    if (anonymous[s])
      out += std::to_string(index[s]);
    else
      put_quoted(out, g.state_name(s));
  };

  out += "<Generator>\n";
  if (!g.name().empty()) {
    put_quoted(out, g.name());
    out += '\n';
  }

  out += "\n<Alphabet>\n";
  {
    token_line line(out);
    for (event_id e : alphabet) {
      line.next();
      put_quoted(out, table.name(e));
      if (table.controllable(e)) out += " +C+";
    }
    line.finish();
  }
  out += "</Alphabet>\n\n<States>\n";
  {
    token_line line(out);
    for (state_id s = 0; s < n;) {
      // Runs of anonymous states with consecutive indices, as libFAUDES writes them.
      state_id run = s;
      while (run < n && anonymous[run] && index[run] == index[s] + (run - s)) ++run;
      if (run - s >= 3) {
        line.next();
        out += fmt::format("<Consecutive> {} {} </Consecutive>", index[s], index[run - 1]);
        s = run;
        continue;
      }
      line.next();
      if (anonymous[s]) {
        out += std::to_string(index[s]);
      } else if (dense) {
        put_quoted(out, g.state_name(s));
      } else {  // explicit indices: every name in <States> carries its #index
        put_quoted(out, fmt::format("{}#{}", g.state_name(s), index[s]));
      }
      ++s;
    }
    line.finish();
  }
  out += "</States>\n\n<TransRel>\n";
  for (state_id s = 0; s < n; ++s) {
    for (const auto& t : g.out(s)) {
      put_state(s);
      out += ' ';
      put_quoted(out, table.name(t.event));
      out += ' ';
      put_state(t.target);
      out += '\n';
    }
  }
  out += "</TransRel>\n\n<InitStates>\n";
  if (g.initial() != no_state) {
    put_state(g.initial());
    out += '\n';
  }
  out += "</InitStates>\n\n<MarkedStates>\n";
  {
    token_line line(out);
    for (state_id s = 0; s < n; ++s) {
      if (!g.marked(s)) continue;
      line.next();
      put_state(s);
    }
    line.finish();
  }
  out += "</MarkedStates>\n\n</Generator>\n";
  return out;
}

}  // namespace musel
