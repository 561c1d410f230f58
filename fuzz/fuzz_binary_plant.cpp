// libFuzzer target for the binary plant reader (.mbp). Any input must either read or throw a
// parse_error naming the input with a message; anything else (another exception, a crash, a
// sanitizer report, a hang) is a finding. Each input is parsed twice: as it is, and "resealed"
// (its section CRCs and header CRC recomputed from its own section table), so that the fuzzer
// reaches the checks behind the checksums. What reads must be written and read back unchanged.
#include <unistd.h>
#include <zlib.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/io/binary_plant.hpp"

namespace {

[[noreturn]] void finding(const char* what) {
  std::fprintf(stderr, "fuzz_binary_plant: %s\n", what);
  std::abort();
}

std::uint64_t get64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
void put32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

// The section CRCs (where the section lies inside the input) and the header CRC made right.
void reseal(std::vector<std::uint8_t>& b) {
  constexpr std::size_t table = 80, entry = 24;
  for (std::size_t k = 0; k < musel::binary_plant_sections; ++k) {
    std::uint8_t* e = b.data() + table + k * entry;
    const std::uint64_t offset = get64(e), size = get64(e + 8);
    if (offset <= b.size() && size <= b.size() - offset)
      put32(e + 16,
            size ? static_cast<std::uint32_t>(crc32(0, b.data() + offset, static_cast<uInt>(size)))
                 : 0);
  }
  put32(b.data() + 508, static_cast<std::uint32_t>(crc32(0, b.data(), 508)));
}

const std::filesystem::path& scratch_file() {
  static const std::filesystem::path p = [] {
    std::error_code ec;
    const std::filesystem::path dir =
        std::filesystem::is_directory("/dev/shm", ec) ? "/dev/shm" : "/tmp";
    return dir / ("fuzz_binary_plant." + std::to_string(::getpid()) + ".mbp");
  }();
  return p;
}

void one(std::span<const std::uint8_t> bytes) {
  musel::automaton g;
  try {
    g = musel::parse_binary_plant(bytes, "fuzz.mbp");
  } catch (const musel::parse_error& e) {
    if (e.diagnostics().empty()) finding("parse_error without a diagnostic");
    const auto& d = e.diagnostics().front();
    if (d.file != "fuzz.mbp" || d.message.rfind("binary plant: ", 0) != 0)
      finding("parse_error that does not name the file and the format");
    return;
  }
  // Deliberately outside the try: writing what was read must work and read back the same.
  musel::write_binary_plant(g, scratch_file());
  const musel::automaton back = musel::read_binary_plant(scratch_file());
  std::filesystem::remove(scratch_file());
  if (back.num_states() != g.num_states() || back.num_transitions() != g.num_transitions() ||
      back.initial() != g.initial() || back.state_names() != g.state_names() ||
      back.alphabet() != g.alphabet() || back.events().names() != g.events().names() ||
      !std::equal(back.transitions().begin(), back.transitions().end(), g.transitions().begin()) ||
      std::memcmp(back.chi().data(), g.chi().data(), g.chi().size_bytes()) != 0 ||
      std::memcmp(back.costs().data(), g.costs().data(), g.costs().size_bytes()) != 0)
    finding("write_binary_plant then read_binary_plant changed the plant");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  one({data, size});
  if (size >= musel::binary_plant_header_size) {
    std::vector<std::uint8_t> b(data, data + size);
    reseal(b);
    one(b);
  }
  return 0;
}
