#pragma once
// `--engine petsc` of measure and synthesize (docs/scale.md): the PETSc engines of
// musel::distributed when built with -DMUSEL_WITH_PETSC=ON, otherwise a usage error (exit 2)
// naming the option. Under mpirun every rank runs the command; rank 0 gets the gathered result
// and prints it as the single-machine engine would, the other ranks print nothing.
#include <filesystem>
#include <optional>
#include <string>

#include "CLI/CLI.hpp"
#include "musel/automaton/automaton.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel::cli {

/// Where a command's results go under the PETSc engine.
struct engine_options {
  std::string engine = "local";  ///< "local" or "petsc"
  /// Each rank writes its own rows to FILE.<rank> (CSV with global state indices) instead of
  /// gathering them on rank 0.
  bool per_rank = false;
  std::string ksp = "bcgs";
};

/// Adds --engine local|petsc and --ksp bcgs|gmres, and --per-rank when `per_rank`.
void add_engine_options(CLI::App& cmd, engine_options& e, bool per_rank);

/// Throws usage_error for --per-rank or --ksp without --engine petsc, and for --engine petsc
/// in a build without it.
void check_engine(const engine_options& e);

/// μ of `plant` (every rank has read it) on the ranks of mpirun: rank 0 returns μ of every
/// state; the other ranks return nothing and their output is silenced. With per_rank and a
/// csv path, every rank writes its rows to <csv>.<rank> and rank 0 returns only its own part
/// in `mu` (the report is global).
std::optional<measure_result> measure_on_petsc(const automaton& plant, const measure_options& o,
                                               const engine_options& e,
                                               const std::optional<std::filesystem::path>& csv);

/// Policy iteration on the ranks; rank 0 returns the whole result (policy and μ gathered).
std::optional<synthesis_result> synthesize_on_petsc(const automaton& plant,
                                                    const synthesis_options& o,
                                                    const engine_options& e);

}  // namespace musel::cli
