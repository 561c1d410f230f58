// Writing automata: musel YAML and JSON model files, atomic file replacement, format by
// extension.
#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "musel/io/binary_plant.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/file_policy.hpp"
#include "musel/io/format_loss.hpp"
#include "musel/io/gen.hpp"
#include "musel/io/model_file.hpp"
#include "util/files.hpp"

namespace musel {

namespace {

bool plain_safe(std::string_view s) {
  if (s.empty()) return false;
  const auto c0 = static_cast<unsigned char>(s.front());
  if (!(std::isalpha(c0) || c0 == '_')) return false;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (!(std::isalnum(u) || c == '_' || c == '-' || c == '.')) return false;
  }
  if (s.size() > 5) return true;
  // Words that YAML readers (1.1 or 1.2) take for null or booleans.
  static constexpr std::string_view reserved[] = {"null", "true", "false", "yes", "no",
                                                  "on",   "off",  "y",     "n"};
  char lower[5];
  for (std::size_t i = 0; i < s.size(); ++i)
    lower[i] = static_cast<char>(std::tolower(static_cast<unsigned char>(s[i])));
  for (auto r : reserved)
    if (std::string_view(lower, s.size()) == r) return false;
  return true;
}

// Text built in a buffer and handed to the stream in pieces of at least 1 MiB.
class text_out {
 public:
  explicit text_out(std::ostream& os) : os_(os) {}
  ~text_out() = default;
  fmt::memory_buffer& buf() { return buf_; }
  void put(std::string_view s) { buf_.append(s.data(), s.data() + s.size()); }
  void put(char c) { buf_.push_back(c); }
  template <class... A>
  void format(fmt::format_string<A...> f, A&&... args) {
    fmt::format_to(std::back_inserter(buf_), f, std::forward<A>(args)...);
  }
  void maybe_flush() {
    if (buf_.size() >= (std::size_t{1} << 20)) flush();
  }
  void flush() {
    os_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    buf_.clear();
    if (!os_) throw std::runtime_error("writing the model failed");
  }

 private:
  std::ostream& os_;
  fmt::memory_buffer buf_;
};

// A name as a YAML scalar: plain when that is unambiguous, else double-quoted. Composed names
// (`idle|empty`) are always quoted.
void yaml_name(text_out& out, std::string_view s) {
  if (plain_safe(s)) return out.put(s);
  out.put('"');
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out.put('\\');
      out.put(c);
    } else if (c == '\n') {
      out.put("\\n");
    } else if (c == '\t') {
      out.put("\\t");
    } else if (u < 0x20 || u == 0x7f) {
      out.format("\\x{:02x}", u);
    } else {
      out.put(c);
    }
  }
  out.put('"');
}

// A state's name without a string for unnamed automata (their names are the indices).
template <class F>
void with_state_name(const automaton& g, state_id s, F&& f) {
  if (g.has_state_names()) return f(std::string_view(g.state_names_view()[s]));
  char digits[16];
  const auto r = std::to_chars(digits, digits + sizeof digits, s);
  f(std::string_view(digits, static_cast<std::size_t>(r.ptr - digits)));
}

void check_writable(const automaton& g) {
  if (g.num_states() > 0 && g.initial() == no_state) {
    throw model_error(fmt::format(
        "automaton '{}' has states but no initial state, which a model file cannot express",
        g.name()));
  }
}

// Events of the alphabet that label no transition: they block in composition, so they are
// written as the automaton's extra `alphabet:`.
std::vector<event_id> blocking_events(const automaton& g) {
  std::vector<unsigned char> used(g.events().size(), 0);
  for (const transition& t : g.transitions()) used[t.event] = 1;
  std::vector<event_id> out;
  for (event_id e : g.alphabet())
    if (!used[e]) out.push_back(e);
  return out;
}

bool default_marked(const automaton& g, state_id s) {
  return g.marked(s) == (g.chi(s) != 0.0);
}

// JSON as nlohmann::ordered_json::dump(2, ' ', false, replace) writes it, byte for byte, without
// building the document: the same string escapes (nlohmann's own for any name that needs one)
// and the same shortest round-trip numbers (nlohmann's to_chars).
void json_string(text_out& out, std::string_view s) {
  bool plain = true;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7f || c == '"' || c == '\\') {
      plain = false;
      break;
    }
  }
  if (plain) {
    out.put('"');
    out.put(s);
    out.put('"');
    return;
  }
  out.put(nlohmann::json(std::string(s))
              .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

void json_number(text_out& out, double v) {
  char digits[64];
  char* end = nlohmann::detail::to_chars(digits, digits + sizeof digits, v);
  out.put(std::string_view(digits, static_cast<std::size_t>(end - digits)));
}

}  // namespace

void write_yaml(std::ostream& os, const automaton& g) {
  check_writable(g);
  text_out out(os);
  const event_table& ev = g.events();
  out.put("musel: 1\n");
  if (!g.name().empty()) {
    out.put("name: ");
    yaml_name(out, g.name());
    out.put('\n');
  }
  out.put(ev.size() == 0 ? "events: []\n" : "events:\n");
  for (event_id e = 0; e < ev.size(); ++e) {
    out.put("  - {name: ");
    yaml_name(out, ev.name(e));
    out.put(ev.controllable(e) ? ", controllable: true}\n" : "}\n");
  }
  out.put("automata:\n");
  if (g.name().empty()) {
    out.put("  - states:");
  } else {
    out.put("  - name: ");
    yaml_name(out, g.name());
    out.put("\n    states:");
  }
  if (g.num_states() == 0) out.put(" []");
  out.put('\n');
  for (state_id s = 0; s < g.num_states(); ++s) {
    out.put("      - {name: ");
    with_state_name(g, s, [&](std::string_view n) { yaml_name(out, n); });
    if (g.chi(s) != 0.0) out.format(", chi: {}", g.chi(s));
    if (!default_marked(g, s)) out.put(g.marked(s) ? ", marked: true" : ", marked: false");
    out.put("}\n");
    out.maybe_flush();
  }
  if (g.initial() != no_state) {
    out.put("    initial: ");
    with_state_name(g, g.initial(), [&](std::string_view n) { yaml_name(out, n); });
    out.put('\n');
  }
  if (auto extra = blocking_events(g); !extra.empty()) {
    out.put("    alphabet: [");
    for (std::size_t i = 0; i < extra.size(); ++i) {
      if (i) out.put(", ");
      yaml_name(out, ev.name(extra[i]));
    }
    out.put("]\n");
  }
  if (g.num_transitions() > 0) {
    out.put("    transitions:\n");
    const auto costs = g.costs();
    for (state_id s = 0; s < g.num_states(); ++s) {
      const std::uint64_t first = g.offsets()[s];
      const auto row = g.out(s);
      for (std::size_t k = 0; k < row.size(); ++k) {
        const transition& t = row[k];
        out.put("      - [");
        with_state_name(g, s, [&](std::string_view n) { yaml_name(out, n); });
        out.put(", ");
        yaml_name(out, ev.name(t.event));
        out.put(", ");
        with_state_name(g, t.target, [&](std::string_view n) { yaml_name(out, n); });
        if (g.has_costs()) out.format(", {}", costs[first + k]);
        out.put("]\n");
      }
      out.maybe_flush();
    }
  }
  out.flush();
}

void write_json_model(std::ostream& os, const automaton& g) {
  check_writable(g);
  text_out out(os);
  const event_table& ev = g.events();
  auto name = [&](std::string_view n) { json_string(out, n); };
  out.put("{\n  \"musel\": 1,");
  if (!g.name().empty()) {
    out.put("\n  \"name\": ");
    name(g.name());
    out.put(',');
  }
  out.put("\n  \"events\": [");
  for (event_id e = 0; e < ev.size(); ++e) {
    out.put(e ? ",\n    {\n      \"name\": " : "\n    {\n      \"name\": ");
    name(ev.name(e));
    if (ev.controllable(e)) out.put(",\n      \"controllable\": true");
    out.put("\n    }");
  }
  out.put(ev.size() ? "\n  ],\n  \"automata\": [\n    {" : "],\n  \"automata\": [\n    {");
  bool first_key = true;
  auto key = [&](std::string_view k) {
    out.put(first_key ? "\n      \"" : ",\n      \"");
    first_key = false;
    out.put(k);
    out.put("\": ");
  };
  if (!g.name().empty()) {
    key("name");
    name(g.name());
  }
  if (g.initial() != no_state) {
    key("initial");
    with_state_name(g, g.initial(), name);
  }
  key("states");
  if (g.num_states() == 0)
    out.put("[]");
  else
    out.put('[');
  for (state_id s = 0; s < g.num_states(); ++s) {
    out.put(s ? ",\n        {\n          \"name\": " : "\n        {\n          \"name\": ");
    with_state_name(g, s, name);
    if (g.chi(s) != 0.0) {
      out.put(",\n          \"chi\": ");
      json_number(out, g.chi(s));
    }
    if (!default_marked(g, s))
      out.put(g.marked(s) ? ",\n          \"marked\": true" : ",\n          \"marked\": false");
    out.put("\n        }");
    out.maybe_flush();
  }
  if (g.num_states() > 0) out.put("\n      ]");
  if (auto extra = blocking_events(g); !extra.empty()) {
    key("alphabet");
    out.put('[');
    for (std::size_t i = 0; i < extra.size(); ++i) {
      out.put(i ? ",\n        " : "\n        ");
      name(ev.name(extra[i]));
    }
    out.put("\n      ]");
  }
  key("transitions");
  if (g.num_transitions() == 0)
    out.put("[]");
  else
    out.put('[');
  const auto costs = g.costs();
  bool first = true;
  for (state_id s = 0; s < g.num_states(); ++s) {
    const std::uint64_t base = g.offsets()[s];
    const auto row = g.out(s);
    for (std::size_t k = 0; k < row.size(); ++k) {
      out.put(first ? "\n        [\n          " : ",\n        [\n          ");
      first = false;
      with_state_name(g, s, name);
      out.put(",\n          ");
      name(ev.name(row[k].event));
      out.put(",\n          ");
      with_state_name(g, row[k].target, name);
      if (g.has_costs()) {
        out.put(",\n          ");
        json_number(out, costs[base + k]);
      }
      out.put("\n        ]");
    }
    out.maybe_flush();
  }
  if (g.num_transitions() > 0) out.put("\n      ]");
  out.put("\n    }\n  ]\n}\n");
  out.flush();
}

std::string to_yaml(const automaton& g) {
  std::ostringstream os;
  write_yaml(os, g);
  return std::move(os).str();
}

std::string to_json_model(const automaton& g) {
  std::ostringstream os;
  write_json_model(os, g);
  return std::move(os).str();
}

namespace {
std::atomic<bool> replace_read_only{false};

// The temporaries being written, for the signal handler: fixed slots of fixed size, each
// claimed and released by an atomic flag, so that the handler only reads and unlinks.
constexpr std::size_t temp_slots = 16;
constexpr std::size_t temp_path_max = 4096;
struct temp_slot {
  std::atomic<int> state{0};  // 0 free, 1 being filled, 2 holds a path
  char path[temp_path_max];
};
temp_slot temps[temp_slots];

int register_temp(const std::filesystem::path& p) {
  const std::string& s = p.native();
  if (s.size() >= temp_path_max) return -1;
  for (std::size_t i = 0; i < temp_slots; ++i) {
    int expected = 0;
    if (temps[i].state.compare_exchange_strong(expected, 1)) {
      std::memcpy(temps[i].path, s.c_str(), s.size() + 1);
      temps[i].state.store(2);
      return static_cast<int>(i);
    }
  }
  return -1;  // more than 16 at once: not removed on a signal, swept by the next write
}

void release_temp(int slot) {
  if (slot >= 0) temps[slot].state.store(0);
}

extern "C" void remove_temporaries_and_die(int sig) {
  for (auto& t : temps)
    if (t.state.load() == 2) ::unlink(t.path);
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

// Temporaries of `base` in `dir` left by a process that no longer runs (kill -9, a crash).
void sweep_stale(const std::filesystem::path& dir, const std::string& base) {
  const std::string prefix = "." + base + ".tmp.";
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!name.starts_with(prefix)) continue;
    const std::string rest = name.substr(prefix.size());  // PID.N
    const std::size_t dot = rest.find('.');
    if (dot == std::string::npos || dot == 0) continue;
    long pid = 0;
    const auto [p, perr] = std::from_chars(rest.data(), rest.data() + dot, pid);
    if (perr != std::errc() || p != rest.data() + dot || pid <= 0) continue;
    if (pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) ::unlink(it->path().c_str());
  }
}

// Where writing `name` lands: a symbolic link is written through to what it points at (links
// followed, relative ones from the link's folder), so the link stays a link.
std::filesystem::path link_target(const std::filesystem::path& name) {
  std::filesystem::path p = name;
  for (int depth = 0; depth < 40; ++depth) {
    std::error_code ec;
    if (!std::filesystem::is_symlink(std::filesystem::symlink_status(p, ec))) return p;
    std::filesystem::path to = std::filesystem::read_symlink(p, ec);
    if (ec) return p;
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  throw std::runtime_error(
      fmt::format("cannot write '{}': too many levels of symbolic links", name.string()));
}
}  // namespace

void set_replace_read_only(bool replace) {
  replace_read_only = replace;
}

void remove_temporaries_on_signals() {
  struct sigaction sa {};
  sa.sa_handler = remove_temporaries_and_die;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

namespace {
// An output stream onto a file descriptor, in 1 MiB pieces; a failed write is kept (errno)
// and makes the stream bad.
class fd_buffer : public std::streambuf {
 public:
  explicit fd_buffer(int fd) : fd_(fd), buffer_(std::size_t{1} << 20) {
    setp(buffer_.data(), buffer_.data() + buffer_.size());
  }
  int error() const { return error_; }
  bool drain() {
    const char* p = pbase();
    std::size_t left = static_cast<std::size_t>(pptr() - pbase());
    while (left > 0 && error_ == 0) {
      const ssize_t n = ::write(fd_, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        break;
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    setp(buffer_.data(), buffer_.data() + buffer_.size());
    return error_ == 0;
  }

 protected:
  int_type overflow(int_type c) override {
    if (!drain()) return traits_type::eof();
    if (!traits_type::eq_int_type(c, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(c);
      pbump(1);
    }
    return traits_type::not_eof(c);
  }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    std::streamsize done = 0;
    while (done < n) {
      if (pptr() == epptr() && !drain()) return done;
      const std::streamsize room = epptr() - pptr();
      const std::streamsize k = std::min(room, n - done);
      std::memcpy(pptr(), s + done, static_cast<std::size_t>(k));
      pbump(static_cast<int>(k));
      done += k;
    }
    return done;
  }
  int sync() override { return drain() ? 0 : -1; }

 private:
  int fd_;
  std::vector<char> buffer_;
  int error_ = 0;
};
}  // namespace

void write_file_atomically(const std::filesystem::path& name, const std::string& contents) {
  write_file_atomically(name, [&](std::ostream& out) {
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
  });
}

void write_file_atomically(const std::filesystem::path& name,
                           const std::function<void(std::ostream&)>& write) {
  const std::filesystem::path file = link_target(name);
  auto failure = [&](std::string_view what, int err) {
    return std::runtime_error(
        fmt::format("cannot write '{}': {}: {}", name.string(), what, std::strerror(err)));
  };
  // A file being replaced keeps its mode; a read-only one is not replaced unless asked (by
  // mode bits, so that root is refused too).
  struct stat old {};
  const bool replacing = ::stat(file.c_str(), &old) == 0 && S_ISREG(old.st_mode);
  if (replacing && (old.st_mode & 0222) == 0 && !replace_read_only)
    throw std::runtime_error(fmt::format(
        "cannot write '{}': the file is read-only (mode {:o}); pass --force to replace it",
        name.string(), old.st_mode & 07777));
  const std::string base = file.filename().string();
  if (base.empty() || base == "." || base == "..")
    throw std::runtime_error(fmt::format("cannot write '{}': not a file name", file.string()));
  std::filesystem::path dir = file.parent_path();
  if (dir.empty()) dir = ".";

  sweep_stale(dir, base);
  static std::atomic<unsigned> counter{0};
  std::filesystem::path temp;
  int fd = -1;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    temp = dir / fmt::format(".{}.tmp.{}.{}", base, ::getpid(), counter++);
    fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && errno != EEXIST) break;
  }
  if (fd < 0) throw failure("cannot create a temporary file", errno);
  const int slot = register_temp(temp);
  struct release {
    int slot;
    ~release() { release_temp(slot); }
  } released{slot};
  if (replacing) (void)::fchmod(fd, old.st_mode & 07777);

  auto abandon = [&](std::string_view what, int err) {
    if (fd >= 0) ::close(fd);
    fd = -1;
    ::unlink(temp.c_str());
    return failure(what, err);
  };
  {
    fd_buffer buffer(fd);
    std::ostream out(&buffer);
    try {
      write(out);
    } catch (...) {
      ::close(fd);
      ::unlink(temp.c_str());
      throw;
    }
    if (!buffer.drain() || buffer.error() != 0 || !out)
      throw abandon("write failed", buffer.error() ? buffer.error() : EIO);
  }
  if (::fsync(fd) != 0) throw abandon("fsync failed", errno);
  const int closed = ::close(fd);
  fd = -1;
  if (closed != 0) throw abandon("close failed", errno);
  if (::rename(temp.c_str(), file.c_str()) != 0) throw abandon("rename failed", errno);
  // Make the rename itself durable; a failure here leaves a complete file, so it is ignored.
  if (int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void set_max_input_size(std::uint64_t bytes) {
  detail::set_max_input_size(bytes);
}

std::uint64_t max_input_size() {
  return detail::max_input_size();
}

std::vector<std::string> dropped_by_format(const automaton& g, const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::vector<std::string> out;
  if (ext != ".gen")
    return out;  // YAML, JSON and .mbp keep everything; DOT draws χ and is no model
  std::size_t chi = 0;
  for (state_id q = 0; q < g.num_states(); ++q) chi += g.chi(q) != 0.0;
  if (chi > 0)
    out.push_back(fmt::format("chi of {} {} (.gen has no chi; the marking is kept)", chi,
                              chi == 1 ? "state" : "states"));
  if (g.has_costs() && g.num_transitions() > 0)
    out.push_back(fmt::format("the event costs of {} {} (.gen has no costs)", g.num_transitions(),
                              g.num_transitions() == 1 ? "transition" : "transitions"));
  return out;
}

void write_automaton(const automaton& g, const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".mbp") return write_binary_plant(g, file);
  std::string text;
  if (ext == ".yaml" || ext == ".yml")
    return write_file_atomically(file, [&](std::ostream& out) { write_yaml(out, g); });
  if (ext == ".json")
    return write_file_atomically(file, [&](std::ostream& out) { write_json_model(out, g); });
  if (ext == ".gen")
    text = to_gen(g);
  else if (ext == ".dot")
    text = to_dot(g);
  else {
    throw model_error(
        fmt::format("cannot write '{}': unknown output format '{}' (known: .yaml, "
                    ".yml, .json, .gen, .dot, .mbp)",
                    file.string(), ext));
  }
  write_file_atomically(file, text);
}

}  // namespace musel
