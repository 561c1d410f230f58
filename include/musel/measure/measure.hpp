#pragma once
/// The signed language measure μ = (I − Π)⁻¹ χ (docs/theory.md §2).
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"

namespace musel {

enum class solver_method {
  automatic,  ///< direct for small plants, iterative above direct_limit states
  direct,     ///< sparse LU (Eigen::SparseLU)
  /// Gauss–Seidel sweeps (one block per thread on large plants), stopped by the a-posteriori
  /// bound τ/(1−τ)·‖Δ‖∞ and confirmed by the residual bound
  gauss_seidel,
  /// BiCGSTAB (Eigen::BiCGSTAB's recurrences on musel's parallel CSR), stopped by the exact
  /// residual bound ‖r‖∞/(1−τ); hands over to gauss_seidel if it stagnates
  bicgstab,
};
/// "automatic", "direct", "gauss-seidel", "bicgstab"; parse_solver_method also takes "auto"
/// and throws model_error on unknown names.
std::string to_string(solver_method m);
solver_method parse_solver_method(const std::string& name);

enum class solve_status { converged, not_converged, failed };
std::string to_string(solve_status s);

struct measure_options {
  solver_method method = solver_method::automatic;
  /// Target certified error ‖μ − μ̂‖∞ for the iterative solvers.
  double tolerance = 1e-12;
  std::size_t max_iterations = 100000;
  /// automatic picks direct up to this many states, bicgstab above. Sparse LU fill grows fast
  /// on weakly structured plants (bench/README.md: on random chains 500 states take 22 ms,
  /// 1000 take 0.14 s and 2000 a second, against 0.3–1.3 ms for BiCGSTAB).
  std::size_t direct_limit = 500;
  /// Initial guess for the iterative solvers (empty: χ). Used to warm-start synthesis.
  std::span<const double> warm_start = {};
  /// Called after every sweep or iteration of the iterative solvers with the iterations so
  /// far and an estimate of the error (not the certified bound): for progress on a terminal,
  /// and to stop, by throwing (the exception leaves measure as it is).
  std::function<void(std::size_t iterations, double error_estimate)> on_iteration;
};

/// What a solve did. `error_bound` is a certified bound on ‖μ − μ̂‖∞ for every method:
/// (‖r‖∞ + δ)/(1 − τ), with the residual r evaluated on the event costs (plainly, or in
/// compensated arithmetic when the plain rounding bound is too weak) and δ bounding the
/// rounding of that evaluation, so the bound holds in floating point too. `status` is converged
/// exactly when error_bound ≤ tolerance (direct: when the factorisation succeeded). A tolerance
/// below what double precision can certify for the plant (about u·‖μ‖∞/(1 − τ)) gives the most
/// accurate μ̂ that can be certified, and not_converged.
struct solve_report {
  /// The method that produced μ (automatic resolves to one; bicgstab may fall back to
  /// gauss_seidel when it stagnates).
  solver_method method = solver_method::direct;
  solve_status status = solve_status::converged;
  std::size_t iterations = 0;
  double residual = 0.0;         ///< ‖χ − (I − Π) μ̂‖∞
  double error_bound = 0.0;      ///< certified, from the residual
  double max_row_sum = 0.0;      ///< τ = max_q T(q) = ‖Π‖∞
  bool ill_conditioned = false;  ///< τ within 1e-6 of 1
  double seconds = 0.0;          ///< wall time of the whole call
  double setup_seconds = 0.0;    ///< the part of `seconds` spent checking costs and building Π
};

struct measure_result {
  std::vector<double> mu;
  solve_report report;
};

/// Checks the event costs of g: each cost in [0, 1) and finite, and every state's total
/// T(q) < 1. Throws model_error naming the state (and event, or the sum). Missing costs
/// (g.has_costs() false) are an error too.
void validate_costs(const automaton& g);

/// T(q) for every state: the sum of its event costs.
std::vector<double> total_costs(const automaton& g);

/// μ for every state of g, from g's χ and event costs. Throws model_error for invalid costs.
///
///     measure_result r = measure(g);  // three-state machine: r.mu[0] == 15.0 / 77
measure_result measure(const automaton& g, const measure_options& options = {});

/// A reusable measure() for a sequence of automata of one structure (states, offsets and
/// targets), such as the closed loops of policy iteration, where only the costs and χ change.
/// It keeps Π's layout (the tiles or the CSR) and the solver's vectors between calls and, when
/// the next automaton has the structure of the previous one, rewrites only Π's values; the
/// structure is compared exactly on the way (every entry lands where the previous build put an
/// entry of the same row and column), and a different one is built afresh. Every result is
/// bitwise the result of measure() on the same automaton and options. Not thread-safe; the
/// memory (Π and six Krylov vectors, about 170 MB at 10⁶ states and 10⁷ transitions) is held
/// until release() or destruction.
///
///     measure_workspace ws;
///     for (...) { g.swap_costs(next_costs); measure_result r = ws.measure(g, o); }
class measure_workspace {
 public:
  measure_workspace();
  ~measure_workspace();
  measure_workspace(measure_workspace&&) noexcept;
  measure_workspace& operator=(measure_workspace&&) noexcept;
  measure_workspace(const measure_workspace&) = delete;
  measure_workspace& operator=(const measure_workspace&) = delete;

  measure_result measure(const automaton& g, const measure_options& options = {});
  /// Calls that rewrote Π in place (the others built it).
  std::size_t refreshes() const noexcept;
  /// Gives the memory back; the next call builds Π again.
  void release();

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

/// Monte Carlo estimate of μ(start) by the probabilistic reading of docs/theory.md §2.3: walk the
/// chain with an absorbing sink (θ(q) = 1 − T(q)), summing χ over the visited states. The
/// same seed gives the same result. Walks are cut at clamp(40/(1−τ), 10⁴, 10⁹) steps (they
/// outlive that with probability below e⁻⁴⁰). Throws model_error for invalid costs, a start
/// state that does not exist, or zero runs.
///
///     monte_carlo_result r = monte_carlo_measure(g, 0, 100000, 7);  // r.mean ± r.standard_error
struct monte_carlo_result {
  double mean = 0.0;
  double standard_error = 0.0;
  std::size_t runs = 0;
};
monte_carlo_result monte_carlo_measure(const automaton& g, state_id start, std::size_t runs,
                                       std::uint64_t seed);

}  // namespace musel
