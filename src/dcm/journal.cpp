#include "musel/dcm/journal.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <fmt/format.h>
#include <array>
#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>

#include "musel/automaton/automaton.hpp"
#include "musel/error.hpp"

namespace musel {

namespace {

constexpr std::string_view magic = "MUSELJ1\n";
constexpr std::size_t record_header = 8;  // u32 length, u32 crc32

std::string os_error(int err) {
  return std::strerror(err);
}

[[noreturn]] void fail(const std::string& message) {
  throw journal_error(message);
}

std::uint32_t load_u32(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

void store_u32(unsigned char* p, std::uint32_t v) {
  p[0] = static_cast<unsigned char>(v);
  p[1] = static_cast<unsigned char>(v >> 8);
  p[2] = static_cast<unsigned char>(v >> 16);
  p[3] = static_cast<unsigned char>(v >> 24);
}

/// zlib's crc32 over the type byte and the payload.
std::uint32_t record_crc(std::uint8_t type, const void* payload, std::size_t size) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const Bytef type_byte = type;
  crc = crc32(crc, &type_byte, 1);
  // Not for an empty payload: zlib's crc32 of a null buffer is its initial value, not the
  // crc so far. size < journal_max_record fits zlib's uInt.
  if (size > 0) crc = crc32(crc, static_cast<const Bytef*>(payload), static_cast<uInt>(size));
  return static_cast<std::uint32_t>(crc);
}

/// Appends one record (length, crc, type, payload) to `out`.
void encode_record(std::vector<std::byte>& out, std::uint8_t type, const void* payload,
                   std::size_t size) {
  std::array<unsigned char, record_header + 1> head{};
  store_u32(head.data(), static_cast<std::uint32_t>(size + 1));
  store_u32(head.data() + 4, record_crc(type, payload, size));
  head[record_header] = type;
  const auto* h = reinterpret_cast<const std::byte*>(head.data());
  out.insert(out.end(), h, h + head.size());
  const auto* p = static_cast<const std::byte*>(payload);
  out.insert(out.end(), p, p + size);
}

/// write(2) until everything is written: 0, or the errno of the failing call.
int write_all(int fd, const std::byte* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (n == 0) return EIO;  // cannot happen for a regular file; do not spin
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

int datasync(int fd) {
  while (::fdatasync(fd) != 0) {
    if (errno != EINTR) return errno;
  }
  return 0;
}

int full_sync(int fd) {
  while (::fsync(fd) != 0) {
    if (errno != EINTR) return errno;
  }
  return 0;
}

int truncate_to(int fd, std::uint64_t size) {
  while (::ftruncate(fd, static_cast<off_t>(size)) != 0) {
    if (errno != EINTR) return errno;
  }
  return 0;
}

/// fsync of a folder, so that a file created in it survives a crash. Best effort.
void sync_dir(const std::filesystem::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  (void)full_sync(fd);
  ::close(fd);
}

/// The whole file, read through its own descriptor (so the errors are journal_errors).
std::string read_all(const std::filesystem::path& file) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(fmt::format("cannot open {}: {}", file.string(), os_error(errno)));
  std::string data;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && st.st_size > 0) data.reserve(static_cast<std::size_t>(st.st_size));
  std::array<char, 1 << 16> chunk{};
  for (;;) {
    const ssize_t n = ::read(fd, chunk.data(), chunk.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      fail(fmt::format("cannot read {}: {}", file.string(), os_error(err)));
    }
    if (n == 0) break;
    data.append(chunk.data(), static_cast<std::size_t>(n));
  }
  ::close(fd);
  return data;
}

/// How a value appears in a mismatch message: strings quoted, containers by kind.
std::string describe(const nlohmann::json& v) {
  if (v.is_string()) return quote_for_message(v.get_ref<const std::string&>());
  if (v.is_object()) return "an object";
  if (v.is_array()) return fmt::format("an array of {}", v.size());
  return v.dump();
}

/// The first difference between the journal's identity and this one's, as "path: X in the
/// journal, Y here"; objects by key (in key order), arrays by length and then element.
std::optional<std::string> first_difference(const nlohmann::json& old_value,
                                            const nlohmann::json& new_value,
                                            const std::string& path) {
  const std::string prefix = path.empty() ? std::string() : path + ": ";
  if (old_value.is_object() && new_value.is_object()) {
    std::set<std::string> keys;
    for (const auto& item : old_value.items()) keys.insert(item.key());
    for (const auto& item : new_value.items()) keys.insert(item.key());
    for (const std::string& key : keys) {
      const std::string sub = path.empty() ? key : path + "." + key;
      const auto o = old_value.find(key);
      const auto n = new_value.find(key);
      if (o == old_value.end())
        return fmt::format("{}: missing in the journal, {} here", sub, describe(*n));
      if (n == new_value.end())
        return fmt::format("{}: {} in the journal, missing here", sub, describe(*o));
      if (auto d = first_difference(*o, *n, sub)) return d;
    }
    return std::nullopt;
  }
  if (old_value.is_array() && new_value.is_array()) {
    if (old_value.size() != new_value.size())
      return fmt::format("{}{} in the journal, {} here", prefix, old_value.size(),
                         new_value.size());
    for (std::size_t i = 0; i < old_value.size(); ++i) {
      if (auto d = first_difference(old_value[i], new_value[i], fmt::format("{}[{}]", path, i)))
        return d;
    }
    return std::nullopt;
  }
  if (old_value == new_value) return std::nullopt;
  return fmt::format("{}{} in the journal, {} here", prefix, describe(old_value),
                     describe(new_value));
}

/// Why the record at `offset` of `data` is not valid, or nullopt when it is. `expect_header`:
/// the record must be type 0 (else: must not be).
struct record_check {
  bool torn = false;
  std::string why;  // "needs 40 bytes, 12 left" or "checksum mismatch"
};

std::optional<record_check> check_record(const std::string& data, std::size_t offset,
                                         bool expect_header) {
  const std::size_t left = data.size() - offset;
  if (left < record_header + 1)
    return record_check{true,
                        fmt::format("needs at least {} bytes, {} left", record_header + 1, left)};
  const auto* p = reinterpret_cast<const unsigned char*>(data.data()) + offset;
  const std::uint32_t length = load_u32(p);
  if (length == 0) return record_check{false, "length 0"};
  if (length > journal_max_record)
    return record_check{false, fmt::format("length {} over the 1 GiB limit", length)};
  const std::uint64_t need = record_header + std::uint64_t{length};
  if (need > left) return record_check{true, fmt::format("needs {} bytes, {} left", need, left)};
  const std::uint8_t type = p[record_header];
  if (record_crc(type, p + record_header + 1, length - 1) != load_u32(p + 4))
    return record_check{false, "checksum mismatch"};
  if (expect_header && type != 0) return record_check{false, fmt::format("type {}", type)};
  if (!expect_header && type == 0) return record_check{false, "type 0"};
  return std::nullopt;
}

std::uint32_t record_length(const std::string& data, std::size_t offset) {
  return load_u32(reinterpret_cast<const unsigned char*>(data.data()) + offset);
}

}  // namespace

journal::journal(const std::filesystem::path& dir, const nlohmann::json& identity,
                 const journal_record_fn& on_record, const journal_warn_fn& warn,
                 journal_options options)
    : dir_(dir), file_(dir / "journal"), options_(options) {
  const std::string dir_name = dir.string();
  const std::string file_name = file_.string();
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) fail(fmt::format("cannot create {}: {}", dir_name, ec.message()));

  try {
    // The lock: one journal (one musel serve) per folder.
    const std::filesystem::path lock_file = dir / "lock";
    lock_fd_ = ::open(lock_file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0) fail(fmt::format("cannot open {}: {}", lock_file.string(), os_error(errno)));
    int locked;
    while ((locked = ::flock(lock_fd_, LOCK_EX | LOCK_NB)) != 0 && errno == EINTR) {
    }
    if (locked != 0) {
      const int err = errno;
      if (err != EWOULDBLOCK)
        fail(fmt::format("cannot lock {}: {}", lock_file.string(), os_error(err)));
      std::array<char, 32> text{};
      const ssize_t n = ::pread(lock_fd_, text.data(), text.size() - 1, 0);
      std::string pid = n > 0 ? std::string(text.data(), static_cast<std::size_t>(n)) : "";
      while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
      if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos) pid = "unknown";
      fail(fmt::format(
          "{} is in use by another musel serve (pid {}, {}); stop it or use another --state-dir",
          dir_name, pid, lock_file.string()));
    }
    // The holder's pid, for the message above (informative only: errors are ignored).
    const std::string pid = fmt::format("{}\n", ::getpid());
    if (truncate_to(lock_fd_, 0) == 0) (void)!::pwrite(lock_fd_, pid.data(), pid.size(), 0);

    fd_ = ::open(file_.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) fail(fmt::format("cannot open {}: {}", file_name, os_error(errno)));
    const std::string data = read_all(file_);

    // A new journal: the magic and the header, synced with the folder's entry.
    auto start_new = [&] {
      const std::string text = identity.dump();
      const auto* m = reinterpret_cast<const std::byte*>(magic.data());
      std::vector<std::byte> head(m, m + magic.size());
      if (text.size() >= journal_max_record)
        fail(fmt::format("{}: the identity is too large for a header record", file_name));
      encode_record(head, 0, text.data(), text.size());
      int err = truncate_to(fd_, 0);
      if (err == 0) err = write_all(fd_, head.data(), head.size());
      if (err == 0 && options_.sync) err = datasync(fd_);
      if (err != 0) {
        (void)truncate_to(fd_, 0);
        fail(fmt::format("cannot write {}: {}", file_name, os_error(err)));
      }
      if (options_.sync) sync_dir(dir);
      bytes_ = head.size();
    };

    if (data.empty()) {
      start_new();
      return;
    }
    if (data.size() < magic.size()) {
      if (magic.substr(0, data.size()) != data)
        fail(fmt::format("{} is not a musel journal (bad magic at byte 0)", file_name));
      if (warn)
        warn(fmt::format("{}: the header is torn (the file ends at byte {}): started a new journal",
                         file_name, data.size()));
      start_new();
      return;
    }
    if (std::string_view(data).substr(0, magic.size()) != magic)
      fail(fmt::format("{} is not a musel journal (bad magic at byte 0)", file_name));

    // The header: the identity the journal was written for.
    if (auto bad = check_record(data, magic.size(), /*expect_header=*/true)) {
      if (!bad->torn)
        fail(
            fmt::format("{}: the header record at byte {} is corrupt ({}); move the file away to "
                        "start a new journal",
                        file_name, magic.size(), bad->why));
      if (warn)
        warn(
            fmt::format("{}: the header is torn ({}): started a new journal", file_name, bad->why));
      start_new();
      return;
    }
    const std::size_t header_length = record_length(data, magic.size());
    const nlohmann::json written = nlohmann::json::parse(
        data.begin() + static_cast<std::ptrdiff_t>(magic.size() + record_header + 1),
        data.begin() + static_cast<std::ptrdiff_t>(magic.size() + record_header + header_length),
        nullptr, /*allow_exceptions=*/false);
    if (written.is_discarded())
      fail(
          fmt::format("{}: the header record is not JSON; move the file away to start a new "
                      "journal",
                      file_name));
    if (auto difference = first_difference(written, identity, ""))
      fail(fmt::format("{} was written for another model: {}", file_name, *difference));

    // The records: validate all, cut at the first bad one, then replay the good ones.
    const std::size_t first = magic.size() + record_header + header_length;
    std::size_t end = first;
    std::uint64_t count = 0;
    while (end < data.size()) {
      if (auto bad = check_record(data, end, /*expect_header=*/false)) {
        const std::uint64_t cut = data.size() - end;
        if (int err = truncate_to(fd_, end); err != 0)
          fail(fmt::format("cannot cut {} at byte {}: {}", file_name, end, os_error(err)));
        if (options_.sync) {
          if (int err = full_sync(fd_); err != 0)
            fail(fmt::format("cannot sync {}: {}", file_name, os_error(err)));
        }
        if (warn)
          warn(fmt::format(
              "{}: record {} at byte {} is {} ({}): cut the last {} bytes; {} records "
              "kept",
              file_name, count + 1, end, bad->torn ? "torn" : "corrupt", bad->why, cut, count));
        break;
      }
      end += record_header + record_length(data, end);
      ++count;
    }
    bytes_ = end;
    records_ = count;
    replayed_ = count;
    for (std::size_t at = first; at < end;) {
      const std::uint32_t length = record_length(data, at);
      const auto* p = reinterpret_cast<const std::byte*>(data.data()) + at + record_header;
      on_record(static_cast<std::uint8_t>(p[0]), std::span<const std::byte>(p + 1, length - 1));
      at += record_header + length;
    }
  } catch (...) {
    close_fds();
    throw;
  }
}

journal::~journal() {
  try {
    (void)sync();
  } catch (...) {
  }
  close_fds();
}

void journal::close_fds() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
  lock_fd_ = -1;
}

void journal::append(std::uint8_t type, std::span<const std::byte> payload) {
  if (type == 0)
    throw std::invalid_argument("journal::append: type 0 is the header's; records have 1..255");
  if (payload.size() >= journal_max_record)
    throw std::invalid_argument(fmt::format(
        "journal::append: a payload of {} bytes is over the 1 GiB limit", payload.size()));
  encode_record(buffer_, type, payload.data(), payload.size());
  ++pending_;
}

std::error_code journal::sync() {
  if (buffer_.empty()) return {};
  int err = write_all(fd_, buffer_.data(), buffer_.size());
  if (err == 0 && options_.sync) err = datasync(fd_);
  if (err != 0) {
    // Back to the last synced size, so the file never ends in half a record.
    if (truncate_to(fd_, bytes_) == 0 && options_.sync) (void)datasync(fd_);
    discard();
    return {err, std::system_category()};
  }
  bytes_ += buffer_.size();
  records_ += pending_;
  discard();
  return {};
}

void journal::discard() {
  buffer_.clear();
  pending_ = 0;
}

nlohmann::json model_identity(const automaton& g, const std::string& model_name) {
  nlohmann::json states = nlohmann::json::array(), events = nlohmann::json::array(),
                 transitions = nlohmann::json::array();
  for (state_id q = 0; q < g.num_states(); ++q) states.push_back(g.state_name(q));
  for (event_id e : g.alphabet())
    events.push_back(g.events().name(e) + (g.events().controllable(e) ? "" : " (uncontrollable)"));
  for (state_id q = 0; q < g.num_states(); ++q)
    for (const transition& t : g.out(q))
      transitions.push_back(fmt::format("{} {} {}", g.state_name(q), g.events().name(t.event),
                                        g.state_name(t.target)));
  return nlohmann::json{{"format", "musel-journal"},   {"version", 1},
                        {"model", model_name},         {"states", std::move(states)},
                        {"events", std::move(events)}, {"transitions", std::move(transitions)}};
}

}  // namespace musel
