// Helpers shared by the tests: paths into the source and build trees, reading files, scratch
// folders, the musel binary, error messages, parameter names and the shared/ folder. They use
// only the standard library and GoogleTest; musel's own types are in support/models.hpp.
// tests/CMakeLists.txt defines MUSEL_SOURCE_DIR, MUSEL_BINARY_DIR and MUSEL_SHARED_DIR.
#pragma once

#include <gtest/gtest.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace musel::fixtures {

// The source tree (the checkout the tests were configured from).
inline std::filesystem::path source_dir() {
  return MUSEL_SOURCE_DIR;
}

// A shipped example: examples/<relative> in the source tree, e.g. "three-state-machine.yaml".
inline std::string example_file(const std::string& relative) {
  return (source_dir() / "examples" / relative).string();
}

// The robot scenario's folder, examples/robot.
inline std::filesystem::path robot_dir() {
  return source_dir() / "examples" / "robot";
}

// A file of the robot scenario: examples/robot/<name>, e.g. "plant.yaml".
inline std::string robot_file(const std::string& name) {
  return (robot_dir() / name).string();
}

// A folder of test inputs: tests/data/<name>, e.g. "gen" or "yaml".
inline std::filesystem::path test_data_dir(const std::string& name) {
  return source_dir() / "tests" / "data" / name;
}

// The musel command-line tool in the build tree (absent when the tools are not built).
inline std::filesystem::path musel_binary() {
  return std::filesystem::path(MUSEL_BINARY_DIR) / "tools" / "musel";
}

// The bytes of a file as they are; throws std::runtime_error naming the file if it cannot be
// opened.
inline std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + file.string());
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// A fresh, empty folder for the running test's files, in the build tree:
// test-scratch/<Suite>.<Test>/<name> (without /<name> when name is empty). It is named after the
// test, so tests that ctest runs at the same time never share one. Every call empties it again:
// call it once per name in a test and keep the path.
inline std::filesystem::path scratch_dir(const std::string& name = {}) {
  std::string test = "outside-a-test";
  if (const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info())
    test = std::string(info->test_suite_name()) + "." + info->name();
  for (char& c : test)
    if (c == '/') c = '-';  // parameterised tests: Prefix/Suite.Test/Param
  std::filesystem::path dir = std::filesystem::path(MUSEL_BINARY_DIR) / "test-scratch" / test;
  if (!name.empty()) dir /= name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// The message of the Error that f() throws, or "(no error)" when it throws none. Other
// exceptions pass through (and fail the test).
template <class Error, class F>
std::string message_of(F&& f) {
  try {
    std::forward<F>(f)();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

// A name for a parameterised test made from free text (a file name, a label): its runs of
// letters and digits, each with a capital first letter, joined ("huge_index.gen" gives
// "HugeIndexGen"), because GoogleTest names have no underscores.
inline std::string param_name(std::string_view text) {
  std::string name;
  bool start = true;
  for (const char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (!std::isalnum(u)) {
      start = true;
      continue;
    }
    name += start ? static_cast<char>(std::toupper(u)) : c;
    start = false;
  }
  return name;
}

// The shared/ folder beside the checkout (MUSEL_SHARED_DIR), whether or not it is there.
inline std::filesystem::path shared_dir() {
  return MUSEL_SHARED_DIR;
}

// The environment variables that make a missing shared/ folder a failure rather than a skip:
// those of CI and MUSEL_REQUIRE_SHARED that are set to a non-empty value ("" when neither is).
inline std::string shared_required_by() {
  std::string by;
  for (const char* var : {"CI", "MUSEL_REQUIRE_SHARED"}) {
    const char* value = std::getenv(var);
    if (value == nullptr || *value == '\0') continue;
    by += (by.empty() ? "" : " and ") + std::string(var) + "=" + value;
  }
  return by;
}

// shared/<relative> (shared/ itself when relative is empty) when it is a folder. When it is
// not, the running test is skipped, or fails where CI or MUSEL_REQUIRE_SHARED is set, and the
// path returned is empty. GoogleTest's skip and failure only end the function that raises
// them: call this from a fixture's SetUp() (GoogleTest then does not run the test body), or
// in a test body as `if (shared_dir_or_skip("corpus").empty()) return;`.
inline std::filesystem::path shared_dir_or_skip(const std::string& relative = {}) {
  const std::filesystem::path dir = relative.empty() ? shared_dir() : shared_dir() / relative;
  std::error_code ec;
  if (std::filesystem::is_directory(dir, ec)) return dir;
  // GTEST_FAIL and GTEST_SKIP return from the function they are in: here, this lambda.
  [&] {
    const std::string by = shared_required_by();
    if (!by.empty()) {
      GTEST_FAIL() << "no shared/ corpus at " << dir.string() << ", and " << by
                   << " requires it (configure with -DMUSEL_SHARED_DIR=<the shared/ folder>)";
    }
    GTEST_SKIP() << "no shared/ corpus at " << dir.string()
                 << " (configure with -DMUSEL_SHARED_DIR=<the shared/ folder>); set CI or "
                    "MUSEL_REQUIRE_SHARED to make this a failure";
  }();
  return {};
}

}  // namespace musel::fixtures
