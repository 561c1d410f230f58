#include "util/files.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "musel/error.hpp"

namespace musel::detail {

std::string read_file(const std::filesystem::path& file, const std::string& what) {
  auto fail = [&](const std::string& message) {
    throw parse_error(diagnostic{file.string(), 0, 0, message});
  };
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) fail("is a folder, not " + what);
  errno = 0;
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("cannot open " + what + (errno ? std::string(": ") + std::strerror(errno) : ""));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) fail("cannot read " + what);
  return text.str();
}

}  // namespace musel::detail
