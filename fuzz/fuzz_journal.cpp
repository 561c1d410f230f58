// libFuzzer target for the DCM's journal (musel/dcm/journal.hpp, docs/adaptation.md): the
// input is written as DIR/journal in a temporary folder and opened. It must either open,
// replaying only records of types 1..255 and leaving a file that reopens with the same
// records and no warning, or throw journal_error; nothing may crash or leak the lock.
// Starting inputs: a valid journal is "MUSELJ1\n" then records (u32 LE length, u32 LE
// crc32, type, payload) whose first one is type 0 holding the identity below.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "musel/dcm/journal.hpp"
#include "musel/error.hpp"

namespace {

/// The temporary folder of this process, removed at exit (the path is leaked on purpose, so
/// it outlives the other statics for the atexit handler).
const std::filesystem::path& fuzz_dir() {
  static const std::filesystem::path* dir = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "musel-fuzz-journal-XXXXXX");
    if (!::mkdtemp(pattern.data())) std::abort();
    auto* p = new std::filesystem::path(pattern);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(fuzz_dir(), ec);
    });
    return p;
  }();
  return *dir;
}

const nlohmann::json& identity() {
  static const nlohmann::json id = {{"states", {"a", "b"}}, {"theta", 0.05}};
  return id;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path& dir = fuzz_dir();
  {
    std::ofstream out(dir / "journal", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) std::abort();
  }
  const musel::journal_options options{.sync = false};
  std::uint64_t first_count = 0;
  try {
    std::uint64_t count = 0;
    musel::journal j(
        dir, identity(),
        [&](std::uint8_t type, std::span<const std::byte> payload) {
          if (type == 0 || payload.size() >= musel::journal_max_record) std::abort();
          ++count;
        },
        {}, options);
    if (count != j.records_replayed() || count != j.records()) std::abort();
    if (j.bytes() != std::filesystem::file_size(j.file())) std::abort();
    first_count = count;
    const std::byte extra[] = {std::byte{1}, std::byte{2}};
    j.append(7, extra);
    if (j.sync()) std::abort();
  } catch (const musel::journal_error&) {
    return 0;
  }
  // What it left reopens cleanly with one record more.
  bool warned = false;
  musel::journal again(
      dir, identity(), [](std::uint8_t, std::span<const std::byte>) {},
      [&](std::string_view) { warned = true; }, options);
  if (warned || again.records_replayed() != first_count + 1) std::abort();
  return 0;
}
