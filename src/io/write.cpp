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
#include <nlohmann/json.hpp>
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
  // Words that YAML readers (1.1 or 1.2) take for null or booleans.
  static constexpr std::string_view reserved[] = {"null", "true", "false", "yes", "no",
                                                  "on",   "off",  "y",     "n"};
  std::string lower;
  for (char c : s) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (auto r : reserved)
    if (lower == r) return false;
  return true;
}

// A name as a YAML scalar: plain when that is unambiguous, else double-quoted. Composed names
// (`idle|empty`) are always quoted.
std::string yaml_name(std::string_view s) {
  if (plain_safe(s)) return std::string(s);
  std::string out = "\"";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string number(double v) {
  return fmt::format("{}", v);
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

}  // namespace

std::string to_yaml(const automaton& g) {
  check_writable(g);
  const event_table& ev = g.events();
  std::string out = "musel: 1\n";
  if (!g.name().empty()) out += fmt::format("name: {}\n", yaml_name(g.name()));
  out += ev.size() == 0 ? "events: []\n" : "events:\n";
  for (event_id e = 0; e < ev.size(); ++e) {
    out += fmt::format("  - {{name: {}{}}}\n", yaml_name(ev.name(e)),
                       ev.controllable(e) ? ", controllable: true" : "");
  }
  out += "automata:\n";
  out += g.name().empty() ? "  - states:"
                          : fmt::format("  - name: {}\n    states:", yaml_name(g.name()));
  if (g.num_states() == 0) out += " []";
  out += '\n';
  for (state_id s = 0; s < g.num_states(); ++s) {
    out += fmt::format("      - {{name: {}", yaml_name(g.state_name(s)));
    if (g.chi(s) != 0.0) out += fmt::format(", chi: {}", number(g.chi(s)));
    if (!default_marked(g, s)) out += fmt::format(", marked: {}", g.marked(s) ? "true" : "false");
    out += "}\n";
  }
  if (g.initial() != no_state)
    out += fmt::format("    initial: {}\n", yaml_name(g.state_name(g.initial())));
  if (auto extra = blocking_events(g); !extra.empty()) {
    out += "    alphabet: [";
    for (std::size_t i = 0; i < extra.size(); ++i)
      out += (i ? ", " : "") + yaml_name(ev.name(extra[i]));
    out += "]\n";
  }
  if (g.num_transitions() > 0) {
    out += "    transitions:\n";
    for (state_id s = 0; s < g.num_states(); ++s) {
      const std::string from = yaml_name(g.state_name(s));
      for (const transition& t : g.out(s)) {
        out += fmt::format("      - [{}, {}, {}", from, yaml_name(ev.name(t.event)),
                           yaml_name(g.state_name(t.target)));
        if (g.has_costs())
          out += ", " + number(g.costs()[static_cast<std::size_t>(&t - g.transitions().data())]);
        out += "]\n";
      }
    }
  }
  return out;
}

std::string to_json_model(const automaton& g) {
  check_writable(g);
  using json = nlohmann::ordered_json;
  const event_table& ev = g.events();
  json doc;
  doc["musel"] = 1;
  if (!g.name().empty()) doc["name"] = g.name();
  doc["events"] = json::array();
  for (event_id e = 0; e < ev.size(); ++e) {
    json item = {{"name", ev.name(e)}};
    if (ev.controllable(e)) item["controllable"] = true;
    doc["events"].push_back(std::move(item));
  }
  json a = json::object();
  if (!g.name().empty()) a["name"] = g.name();
  if (g.initial() != no_state) a["initial"] = g.state_name(g.initial());
  a["states"] = json::array();
  for (state_id s = 0; s < g.num_states(); ++s) {
    json st = {{"name", g.state_name(s)}};
    if (g.chi(s) != 0.0) st["chi"] = g.chi(s);
    if (!default_marked(g, s)) st["marked"] = g.marked(s);
    a["states"].push_back(std::move(st));
  }
  if (auto extra = blocking_events(g); !extra.empty()) {
    a["alphabet"] = json::array();
    for (event_id e : extra) a["alphabet"].push_back(ev.name(e));
  }
  a["transitions"] = json::array();
  for (state_id s = 0; s < g.num_states(); ++s) {
    for (const transition& t : g.out(s)) {
      json tr = {g.state_name(s), ev.name(t.event), g.state_name(t.target)};
      if (g.has_costs())
        tr.push_back(g.costs()[static_cast<std::size_t>(&t - g.transitions().data())]);
      a["transitions"].push_back(std::move(tr));
    }
  }
  doc["automata"] = json::array({std::move(a)});
  // Names that are not valid UTF-8 cannot be JSON strings; their bad bytes become U+FFFD.
  return doc.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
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

void write_file_atomically(const std::filesystem::path& name, const std::string& contents) {
  write_file_atomically(name,
                        [&](const byte_sink& sink) { sink(contents.data(), contents.size()); });
}

void write_file_atomically(const std::filesystem::path& name,
                           const std::function<void(const byte_sink&)>& produce) {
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
  const byte_sink sink = [&](const void* data, std::size_t size) {
    const char* p = static_cast<const char*>(data);
    std::size_t left = size;
    while (left > 0) {
      ssize_t n = ::write(fd, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        throw abandon("write failed", errno);
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
  };
  try {
    produce(sink);
  } catch (...) {
    if (fd >= 0) {
      ::close(fd);
      fd = -1;
      ::unlink(temp.c_str());
    }
    throw;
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
    text = to_yaml(g);
  else if (ext == ".json")
    text = to_json_model(g);
  else if (ext == ".gen")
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
