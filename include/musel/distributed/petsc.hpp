#pragma once
/// The PETSc engines (docs/scale.md): the language measure and μ-optimal synthesis with the
/// plant's rows spread over the MPI ranks of PETSC_COMM_WORLD. Each rank holds one block of
/// consecutive rows (a `row_block`); no rank ever holds the whole plant. Built only with
/// -DMUSEL_WITH_PETSC=ON, as the separate library musel::distributed; this header includes
/// neither PETSc nor MPI, so a caller needs neither on its include path.
///
///     musel::distributed::petsc_session session;             // PetscInitialize ... Finalize
///     auto [first, last] = rank_rows(g.num_states(), session.rank(), session.size());
///     row_block rows = slice_rows(g, first, last);
///     petsc_measure_result r = petsc_measure(rows);           // r.mu: this rank's rows
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel::distributed {

/// PETSc (and MPI, when nobody has started it) for the lifetime of the object: the first
/// session of the process initialises, its destructor finalises. Options come from the
/// environment variable PETSC_OPTIONS (for example "-ksp_type gmres -ksp_monitor"), since the
/// command line belongs to musel. The session that initialises PETSc gives it an allocator
/// that asks for transparent huge pages on large blocks (PetscMallocSet), unless
/// PETSC_OPTIONS names a -malloc option (PETSc's debugging allocator then). Throws
/// std::runtime_error when PETSc fails to start.
class petsc_session {
 public:
  petsc_session();
  ~petsc_session();
  petsc_session(const petsc_session&) = delete;
  petsc_session& operator=(const petsc_session&) = delete;

  int rank() const noexcept { return rank_; }
  int size() const noexcept { return size_; }

 private:
  bool owner_ = false;
  int rank_ = 0;
  int size_ = 1;
};

/// Rows [first, last) of a plant of `num_states` states: CSR with offsets rebased to 0 and
/// targets global, the costs, χ and marking of those rows, and what every rank needs to know
/// about the whole plant (the state count, the initial state, the event table).
struct row_block {
  std::size_t num_states = 0;
  std::size_t first = 0;
  std::size_t last = 0;
  state_id initial = no_state;
  event_table_ptr events;
  std::vector<std::uint64_t> offsets;  // num_rows() + 1, offsets[0] == 0
  std::vector<transition> transitions;
  std::vector<double> costs;  // parallel to transitions
  std::vector<double> chi;    // num_rows()
  std::vector<unsigned char> marked;

  std::size_t num_rows() const noexcept { return last - first; }
  std::span<const transition> out(std::size_t local_row) const {
    return {transitions.data() + offsets[local_row], transitions.data() + offsets[local_row + 1]};
  }
};

/// The block of rows rank `rank` of `size` owns among n: consecutive, sizes differ by one at
/// most, rank 0 first.
std::pair<std::size_t, std::size_t> rank_rows(std::size_t n, int rank, int size);

/// Rows [first, last) of g (copied; costs empty when g has none). Throws model_error for a
/// range outside g.
row_block slice_rows(const automaton& g, std::size_t first, std::size_t last);

/// Extra knobs of the PETSc solve.
struct petsc_options {
  /// The KSP: "bcgs" (BiCGSTAB) or "gmres"; PETSC_OPTIONS' -ksp_type overrides it.
  std::string ksp = "bcgs";
  /// Restarts of the KSP from its last iterate when its answer misses the certificate.
  int max_restarts = 6;
};

/// What the distributed solve did, the same on every rank except `mu`.
struct petsc_measure_result {
  std::vector<double> mu;  ///< this rank's rows, μ[first .. last)
  /// As the single-machine solver reports it: residual ‖χ − (I − Π)μ̂‖∞ and the certified bound
  /// (‖r‖∞ + δ)/(1 − τ), each rank's rows evaluated in compensated arithmetic on the plant's own
  /// costs and the maxima reduced over ranks; method is bicgstab (also under gmres, which
  /// musel's solver_method has no name for: see `ksp`).
  solve_report report;
  std::string ksp;  ///< the KSP type PETSc used
  int ranks = 1;    ///< MPI ranks of the solve
  /// The matrix and scatter set-up (the ghost list, the two CSR blocks, PETSc's assembly),
  /// part of report.setup_seconds; the values of the solve are in report.setup_seconds too.
  double build_seconds = 0.0;
  double ghost_seconds = 0.0;    ///< part of build_seconds: the ghost list, the targets' indices
  double pattern_seconds = 0.0;  ///< part of build_seconds: the two CSR blocks, before PETSc
};

/// μ = (I − Π)⁻¹χ on the ranks: every rank passes its own block (together they cover
/// [0, num_states) in rank order) and gets μ of its rows. The matrix I − Π is a MATMPIAIJ made
/// from the rank's two CSR blocks, built in one pass over the rows and handed to PETSc without
/// a copy (MatCreateMPIAIJWithSplitArrays); options.tolerance is the certified error target
/// (method, direct_limit and on_iteration are not used). Collective; throws model_error for
/// missing or invalid costs (on every rank, naming the state) and std::runtime_error when
/// PETSc fails.
petsc_measure_result petsc_measure(const row_block& rows, const measure_options& options = {},
                                   const petsc_options& petsc = {});

/// The result of petsc_synthesize, per rank.
struct petsc_synthesis_result {
  std::vector<double> mu;              ///< this rank's rows
  std::vector<unsigned char> enabled;  ///< this rank's transitions: 1 enabled
  std::vector<synthesis_iteration> iterations;
  bool converged = false;
  /// As synthesis_result::certificate: the largest one-step improvement left (over ranks).
  double certificate = 0.0;
  state_id certificate_state = no_state;  ///< global id
  solve_report last_solve;
  std::vector<std::string> warnings;
  int ranks = 1;
};

/// Policy iteration (options.rule, conv, single, allow_deadlock, tolerance and max_iterations
/// as synthesize() takes them; initial_policy and on_iteration are not used): every evaluation
/// is a petsc_measure of the closed loop; the improvement step is row-local, on the values of
/// μ at the rows' targets fetched by a VecScatter (the ghost values). The same policy as
/// synthesize() on the whole plant, up to ties within the tolerance. Collective.
petsc_synthesis_result petsc_synthesize(const row_block& rows,
                                        const synthesis_options& options = {},
                                        const petsc_options& petsc = {});

/// Gathers every rank's `local` (in rank order) on rank 0; other ranks get an empty vector.
/// Collective.
std::vector<double> gather_on_root(std::span<const double> local);
std::vector<unsigned char> gather_on_root(std::span<const unsigned char> local);

/// The largest value of x over ranks (MPI_Allreduce), for callers without MPI headers.
double max_over_ranks(double x);

}  // namespace musel::distributed
