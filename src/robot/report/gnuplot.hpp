#pragma once
// Running gnuplot as a subprocess on a generated script (docs/paper.md, "Figures").
#include <filesystem>
#include <optional>
#include <string>

namespace musel::detail {

/// `program` itself when it names a path, else the first executable of that name on PATH.
std::optional<std::filesystem::path> find_program(const std::string& program);

struct gnuplot_outcome {
  bool ok = false;
  std::string message;  ///< gnuplot's stderr, or why it could not run
};

/// Runs `program -e "cd '<dir>'; outfile='<outfile>'" <script>` (script relative to dir) with
/// stdout discarded and stderr captured. ok when it exits with status 0.
gnuplot_outcome run_gnuplot(const std::filesystem::path& program, const std::filesystem::path& dir,
                            const std::string& script, const std::string& outfile);

}  // namespace musel::detail
