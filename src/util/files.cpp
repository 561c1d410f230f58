#include "util/files.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>

#include "musel/error.hpp"

namespace musel::detail {

namespace {
std::atomic<std::uint64_t> input_limit{std::uint64_t{1} << 30};

std::string bytes_text(std::uint64_t n) {
  if (n >= (std::uint64_t{1} << 30) && n % (std::uint64_t{1} << 30) == 0)
    return fmt::format("{} GiB", n >> 30);
  if (n >= (std::uint64_t{1} << 20) && n % (std::uint64_t{1} << 20) == 0)
    return fmt::format("{} MiB", n >> 20);
  return fmt::format("{} bytes", n);
}
}  // namespace

void set_max_input_size(std::uint64_t bytes) {
  input_limit = bytes;
}

std::uint64_t max_input_size() {
  return input_limit;
}

int open_input(const std::filesystem::path& file, const std::string& what) {
  auto fail = [&](const std::string& message) {
    throw parse_error(diagnostic{file.string(), 0, 0, message});
  };
  const std::uint64_t limit = input_limit;
  // What the name leads to (links followed): a folder, a device or a socket is refused before
  // it is opened (a link to /dev/zero would otherwise fill memory, a FIFO nobody writes would
  // hang the open), a regular file over the limit before it is read.
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0)
    fail("cannot open " + what + (errno ? std::string(": ") + std::strerror(errno) : ""));
  if (S_ISDIR(st.st_mode)) fail("is a folder, not " + what);
  if (!S_ISREG(st.st_mode) && !S_ISFIFO(st.st_mode)) {
    const char* kind = S_ISCHR(st.st_mode)    ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                       : S_ISSOCK(st.st_mode) ? "a socket"
                                              : "not a regular file";
    fail(fmt::format("is {}, not {} (musel reads regular files and pipes)", kind, what));
  }
  if (S_ISREG(st.st_mode) && static_cast<std::uint64_t>(st.st_size) > limit)
    throw_too_big(file, what, limit);
  errno = 0;
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("cannot open " + what + (errno ? std::string(": ") + std::strerror(errno) : ""));
  return fd;
}

void throw_too_big(const std::filesystem::path& file, const std::string& what,
                   std::uint64_t limit) {
  throw parse_error(
      diagnostic{file.string(), 0, 0,
                 fmt::format("{} is larger than the input limit of {} (--max-input-size)", what,
                             bytes_text(limit))});
}

std::string read_file(const std::filesystem::path& file, const std::string& what) {
  auto fail = [&](const std::string& message) {
    throw parse_error(diagnostic{file.string(), 0, 0, message});
  };
  const std::uint64_t limit = input_limit;
  auto too_big = [&] { throw_too_big(file, what, limit); };
  const int fd = open_input(file, what);
  struct stat st {};
  const bool regular = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
  std::string text;
  if (regular) text.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      fail("cannot read " + what + ": " + std::strerror(err));
    }
    if (n == 0) break;
    if (text.size() + static_cast<std::size_t>(n) > limit) {  // a pipe, or a file that grew
      ::close(fd);
      too_big();
    }
    text.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return text;
}

}  // namespace musel::detail
