#pragma once
// `--engine petsc` of measure and synthesize (docs/scale.md): the PETSc engines of
// musel::distributed when built with -DMUSEL_WITH_PETSC=ON, otherwise a usage error (exit 2)
// naming the option. Under mpirun every rank runs the command; rank 0 gets the gathered result
// and prints it as the single-machine engine would, the other ranks print nothing.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "CLI/CLI.hpp"
#include "common.hpp"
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

/// Where the ranks get their rows: a binary plant (.mbp) without --costs is read by blocks of
/// rows, each rank its own (read_rows); any other model is read whole by `load` on every rank
/// and sliced. Rank 0 reads the whole plant after the solve when it gathers the results (for
/// names and the single-machine output formats).
struct plant_source {
  std::filesystem::path model;
  bool costs_override = false;
  std::function<automaton()> load;
};

/// What rank 0 gets back: the plant (empty under --per-rank for a binary plant), the result
/// (μ of every state, or with --per-rank of rank 0's rows only) and the plant's state count.
template <class Result>
struct petsc_run {
  automaton plant;
  Result result;
  std::size_t states = 0;
};

/// μ on the ranks of mpirun: rank 0 returns the run, the other ranks return nothing and their
/// output is silenced. With per_rank and a csv path every rank writes its rows to
/// <csv>.<rank> (state_index,mu,chi,error_bound).
std::optional<petsc_run<measure_result>> measure_on_petsc(
    const plant_source& src, const measure_options& o, const engine_options& e,
    const std::optional<std::filesystem::path>& csv);

/// Policy iteration on the ranks; rank 0 returns the whole result (policy and μ gathered).
std::optional<petsc_run<synthesis_result>> synthesize_on_petsc(const plant_source& src,
                                                               const synthesis_options& o,
                                                               const engine_options& e);

/// What `compose --engine mpi` tells rank 0.
struct mpi_compose_summary {
  std::size_t states = 0;
  std::size_t transitions = 0;
  std::size_t rounds = 0;
  int ranks = 1;
  double seconds = 0.0;
  /// The largest number of product states one rank owned.
  std::size_t largest_rank_states = 0;
};

/// The product of `parts` (every rank has read them) explored on the ranks of mpirun and
/// written to `output`: a .mbp file by every rank with MPI-IO (the product never on one
/// machine), another format gathered and written by rank 0. Rank 0 returns the summary; the
/// other ranks return nothing and their output is silenced. A usage error (exit 2) in a build
/// without MUSEL_WITH_PETSC.
std::optional<mpi_compose_summary> compose_on_mpi(
    const std::vector<automaton>& parts, const std::optional<std::filesystem::path>& output,
    std::size_t max_states, const common_options& common);

}  // namespace musel::cli
