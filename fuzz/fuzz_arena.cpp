// libFuzzer target for arena scenario files (docs/arena-format.md): any input either parses
// into a scenario that validates, or is refused with a located parse_error; nothing else may
// escape, crash or hang.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "musel/error.hpp"
#include "musel/robot/enki/arena.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const musel::arena_scenario s = musel::parse_arena_scenario_yaml(text, "fuzz.yaml");
    musel::validate(s);  // what parsed must be valid
  } catch (const musel::parse_error& e) {
    if (e.diagnostics().empty()) std::abort();
  }
  return 0;
}
