#pragma once
/// What a model format leaves out: `musel convert` and every `-o` warn about it, or refuse
/// with --strict (docs/cli.md).
#include <filesystem>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"

namespace musel {

/// What writing g to `file` (format by extension, as write_automaton) leaves out, one phrase
/// each: "chi of 3 states (.gen has no chi; the marking is kept)", "the event costs of 12
/// transitions (.gen has no costs)". Empty when the format keeps everything g has.
std::vector<std::string> dropped_by_format(const automaton& g, const std::filesystem::path& file);

}  // namespace musel
