// gnuplot as a subprocess: posix_spawn with stdout to /dev/null and stderr to a file.
#include "robot/report/gnuplot.hpp"

#include "musel/error.hpp"
#include "util/files.hpp"
#include "util/text.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

extern char** environ;

namespace musel::detail {

namespace {

bool executable(const std::filesystem::path& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
}

}  // namespace

std::optional<std::filesystem::path> find_program(const std::string& program) {
  if (program.empty()) return std::nullopt;
  if (program.find('/') != std::string::npos) {
    if (executable(program)) return std::filesystem::path(program);
    return std::nullopt;
  }
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/local/bin:/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::filesystem::path candidate =
        std::filesystem::path(dir.empty() ? "." : dir) / program;
    if (executable(candidate)) return candidate;
  }
  return std::nullopt;
}

gnuplot_outcome run_gnuplot(const std::filesystem::path& program, const std::filesystem::path& dir,
                            const std::string& script, const std::string& outfile) {
  gnuplot_outcome r;
  const std::filesystem::path err = dir / ("." + script + ".stderr");
  const std::string setup = "cd " +
                            detail::gnuplot_single_quoted(std::filesystem::absolute(dir).string()) +
                            "; outfile=" + detail::gnuplot_single_quoted(outfile);
  std::vector<std::string> args = {program.string(), "-e", setup, script};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    r.message = std::string("cannot run ") + program.string() + ": " + std::strerror(rc);
    std::error_code ec;
    std::filesystem::remove(err, ec);
    return r;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  try {
    r.message = read_file(err, "gnuplot's messages");
  } catch (const parse_error& e) {
    r.message = e.what();
  }
  std::error_code ec;
  std::filesystem::remove(err, ec);
  while (!r.message.empty() && (r.message.back() == '\n' || r.message.back() == ' '))
    r.message.pop_back();
  r.ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!r.ok && r.message.empty())
    r.message = WIFEXITED(status)
                    ? "gnuplot exited with status " + std::to_string(WEXITSTATUS(status))
                    : std::string("gnuplot was killed by a signal");
  return r;
}

}  // namespace musel::detail
