#pragma once
/// A picture of an arena mission (the test bed's Figure: paths and events in the arena).
#include <filesystem>
#include <string>

#include "musel/robot/enki/runner.hpp"

namespace musel {

/// Draws the arena (walls, obstacles, base, units, the enemy's post) with the mission's
/// trajectories (record_trajectory) and where its events happened, as a PNG with gnuplot
/// (axes in metres). Written to a temporary file beside `png` and renamed. Throws
/// std::runtime_error when gnuplot (`gnuplot` on PATH) cannot be found or fails.
void write_snapshot_png(const arena_scenario& s, const arena_mission& m,
                        const std::filesystem::path& png, const std::string& gnuplot = "gnuplot");

}  // namespace musel
