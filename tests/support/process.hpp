// Child processes for the tests that run `musel serve` as a robot lab would: spawned with
// its first line read (bounded), awaited with a deadline.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace musel::fixtures {

// `musel serve ARGS...` as a child process, with the first line it prints (read with a
// bounded wait).
struct served {
  pid_t pid = -1;
  std::string first_line;
};

// `stderr_file`: where its stderr goes (default: the test's own).
inline served spawn_serve(const std::filesystem::path& musel, std::vector<std::string> args,
                          const std::filesystem::path& stderr_file = {}) {
  args.insert(args.begin(), {"musel", "serve"});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int out[2];
  if (::pipe(out) != 0) return {};
  served s;
  s.pid = ::fork();
  if (s.pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    if (!stderr_file.empty()) {
      const int err = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (err >= 0) ::dup2(err, STDERR_FILENO);
    }
    ::close(out[0]);
    ::close(out[1]);
    ::execv(musel.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (s.first_line.find('\n') == std::string::npos &&
         std::chrono::steady_clock::now() < deadline) {
    pollfd p{out[0], POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char c[256];
    const ssize_t k = ::read(out[0], c, sizeof c);
    if (k <= 0) break;
    s.first_line.append(c, static_cast<std::size_t>(k));
  }
  ::close(out[0]);
  return s;
}

// The child's exit status, or nullopt (and the child killed) when it has not exited within
// `seconds`.
inline std::optional<int> await_exit(pid_t pid, int seconds) {
  int status = 0;
  pid_t done = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while ((done = ::waitpid(pid, &status, WNOHANG)) == 0 &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (done == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    return std::nullopt;
  }
  return status;
}

}  // namespace musel::fixtures
