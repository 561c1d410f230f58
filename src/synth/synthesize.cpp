#include "musel/synth/synthesize.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <unordered_map>

#include "musel/error.hpp"
#include "util/hash.hpp"
#include "util/memory.hpp"
#include "util/timer.hpp"

namespace musel {

std::string to_string(synthesis_rule r) {
  return r == synthesis_rule::paper ? "paper" : "optimal";
}

synthesis_rule parse_synthesis_rule(const std::string& name) {
  if (name == "paper") return synthesis_rule::paper;
  if (name == "optimal") return synthesis_rule::optimal;
  throw model_error(fmt::format("unknown synthesis rule '{}' (paper or optimal){}", name,
                                did_you_mean(name, {"paper", "optimal"})));
}

measure_result evaluate(const automaton& plant, const state_feedback& f, convention c,
                        const measure_options& options) {
  closed_loop cl = apply(plant, f, c);
  return measure(cl.loop, options);
}

namespace {

constexpr double minus_infinity = -std::numeric_limits<double>::infinity();
using flags = std::vector<unsigned char>;

using detail::seconds_since;

// The plant seen as a decision process: at state q the action is the set of enabled
// controllable events; the uncontrollable ones are always enabled.
struct decision_process {
  std::span<const transition> tr;
  std::span<const std::uint64_t> off;
  std::span<const double> cost;
  std::span<const double> chi;
  std::vector<double> total;  // T(q)
  flags controllable;         // per transition
  flags has_uncontrollable;   // per state: some uncontrollable transition is defined
  flags has_controllable;     // per state
  convention conv = convention::redistribute;
  bool single = false;
  bool allow_deadlock = false;

  decision_process(const automaton& g, const synthesis_options& o)
      : tr(g.transitions()),
        off(g.offsets()),
        cost(g.costs()),
        chi(g.chi()),
        total(total_costs(g)),
        controllable(g.num_transitions(), 0),
        has_uncontrollable(g.num_states(), 0),
        has_controllable(g.num_states(), 0),
        conv(o.conv),
        single(o.single),
        allow_deadlock(o.allow_deadlock) {
    // One pass over the transitions, on all cores (each state writes only its own flags).
    const auto rows = static_cast<std::int64_t>(g.num_states());
#pragma omp parallel for schedule(static) if (rows > 50000)
    for (std::int64_t si = 0; si < rows; ++si)
      for (auto i = off[si]; i < off[si + 1]; ++i) {
        const auto s = static_cast<state_id>(si);
        if (g.events().controllable(tr[i].event)) {
          controllable[i] = 1;
          has_controllable[s] = 1;
        } else {
          has_uncontrollable[s] = 1;
        }
      }
  }

  std::size_t num_states() const {
    return chi.size();
  }

  // The supervisor must leave a controllable event enabled at s.
  bool keeps_one(state_id s) const {
    return single || (!has_uncontrollable[s] && !allow_deadlock);
  }

  // Whether the enabled set of s under `en` is in the action space.
  bool feasible(state_id s, const flags& en) const {
    std::size_t k = 0;
    for (auto i = off[s]; i < off[s + 1]; ++i) k += controllable[i] && en[i];
    if (single) return k == 1;
    return k >= 1 || !keeps_one(s);
  }

  struct candidate {
    double p;       // cost
    double m;       // μ of the target
    std::size_t i;  // transition index
    bool chosen;
  };
  // Per-thread buffers, so that the pass over the states allocates nothing.
  struct scratch {
    std::vector<candidate> c;
    std::vector<double> v;
  };

  // The best one-step value at s over the whole action space, and (in `c`, flag `chosen`)
  // the most permissive action within `tie` of it.
  // With `en`, also `*now`: Q(s, the action of `en`) given μ, one Bellman step of the closed
  // loop's equation at s with exactly the costs apply() gives the closed loop, or −∞ where that
  // action is not in the action space; from the same reads of μ as the best action (one pass
  // over the row instead of two).
  double best_action(state_id s, std::span<const double> mu, scratch& w, double tie,
                     const flags* en = nullptr, double* now = nullptr) const {
    std::vector<candidate>& c = w.c;
    std::vector<double>& v = w.v;
    double u_mass = 0.0;
    double u_sum = 0.0;
    double all = 0.0;
    double enabled_sum = 0.0, enabled_mass = 0.0, disabled_mass = 0.0;
    std::size_t disabled = 0, enabled_controllable = 0;
    c.clear();
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      all += cost[i];
      const double m = mu[tr[i].target];
      if (controllable[i]) {
        c.push_back({cost[i], m, i, false});
      } else {
        u_mass += cost[i];
        u_sum += cost[i] * m;
      }
      if (en) {
        if ((*en)[i]) {
          enabled_sum += cost[i] * m;
          enabled_mass += cost[i];
          enabled_controllable += controllable[i];
        } else {
          disabled_mass += cost[i];
          ++disabled;
        }
      }
    }
    if (en) {
      const bool ok =
          single ? enabled_controllable == 1 : enabled_controllable >= 1 || !keeps_one(s);
      if (!ok)
        *now = minus_infinity;
      else if (disabled == 0)
        *now = chi[s] + enabled_sum;
      else if (conv == convention::redistribute)
        *now = enabled_mass > 0.0 ? chi[s] + enabled_sum * (all / enabled_mass) : chi[s];
      else
        *now = chi[s] + enabled_sum + disabled_mass * mu[s];
    }
    const double x = chi[s];
    if (c.empty()) return x + u_sum;
    const std::size_t n = c.size();
    if (conv == convention::redistribute) {
      auto value = [&](double sum, double mass, bool everything) {
        if (everything) return x + sum;
        return mass > 0.0 ? x + sum * (all / mass) : x;
      };
      if (single) {
        double best = minus_infinity;
        v.assign(n, minus_infinity);
        for (std::size_t j = 0; j < n; ++j) {
          v[j] = value(u_sum + c[j].p * c[j].m, u_mass + c[j].p, n == 1);
          best = std::max(best, v[j]);
        }
        for (std::size_t j = 0; j < n; ++j)
          if (v[j] >= best - tie) {
            c[j].chosen = true;
            break;
          }
        return best;
      }
      // The ratio problem of docs/theory.md §4: the best set is a prefix of the events sorted by
      // target μ (largest first); try every prefix in one pass.
      std::sort(c.begin(), c.end(), [](const candidate& a, const candidate& b) {
        return a.m > b.m || (a.m == b.m && a.i < b.i);
      });
      const std::size_t kmin = keeps_one(s) ? 1 : 0;
      double best = minus_infinity;
      double sum = u_sum;
      double mass = u_mass;
      v.assign(n + 1, minus_infinity);
      for (std::size_t k = 0; k <= n; ++k) {
        if (k > 0) {
          sum += c[k - 1].p * c[k - 1].m;
          mass += c[k - 1].p;
        }
        if (k < kmin) continue;
        v[k] = value(sum, mass, k == n);
        best = std::max(best, v[k]);
      }
      std::size_t pick = n;
      while (v[pick] < best - tie) --pick;
      for (std::size_t j = 0; j < pick; ++j) c[j].chosen = true;
      return best;
    }
    // Self-loop convention: Q(s, E) = χ + U·μ + Σ_E p·μσ + Σ_disabled p·μ(s), so each
    // controllable event contributes its gain p·(μσ − μ(s)) independently.
    double base = x + u_sum;
    for (const auto& e : c) base += e.p * mu[s];
    if (single) {
      double best = minus_infinity;
      for (const auto& e : c) best = std::max(best, base + e.p * (e.m - mu[s]));
      for (auto& e : c)
        if (base + e.p * (e.m - mu[s]) >= best - tie) {
          e.chosen = true;
          break;
        }
      return best;
    }
    double positive = 0.0;
    double largest = minus_infinity;
    std::size_t largest_at = 0;
    bool any = false;
    for (std::size_t j = 0; j < n; ++j) {
      const double g = c[j].p * (c[j].m - mu[s]);
      if (g > largest) {
        largest = g;
        largest_at = j;
      }
      if (g > 0.0) positive += g;
      if (g >= -tie / static_cast<double>(n)) {
        c[j].chosen = true;
        any = true;
      }
    }
    if (!any && keeps_one(s)) c[largest_at].chosen = true;
    if (positive == 0.0 && keeps_one(s)) return base + largest;
    return base + positive;
  }
};

// Policy evaluation. μ is the μ of the closed loop apply() writes, but it is solved in an
// equivalent form that conditions better: with d(q) the closed loop's self-loop mass at q
// (the plant's own self-loops and, under selfloop, the disabled cost), the equation
// μ(q) = χ(q) + d(q)μ(q) + Σ_{q'≠q} Π(q,q')μ(q') is divided by 1 − d(q), which removes the
// diagonal (a Jacobi scaling; row sums stay below 1). χ/(1 − d) can leave [−1, 1], so the
// system is solved for ν = μ/α with α = max(1, max|χ/(1 − d)|). The automaton (the plant's
// structure; disabled transitions get cost 0, which contributes nothing) is built once and
// only its costs and χ change from policy to policy, so the measure workspace rewrites only
// Π's values and keeps its vectors from one evaluation to the next.
class evaluator {
 public:
  evaluator(const automaton& plant, const decision_process& dp)
      : dp_(dp), eval_(sharing_structure(plant)) {}

  measure_result run(const flags& en, std::span<const double> warm, measure_options options) {
    const auto& d = dp_;
    const std::size_t n = d.num_states();
    // One cost buffer, taken out of the automaton, rewritten and put back: a fresh cost vector
    // an evaluation (80 MB at 10^6 states) came from mmap every time, and its page faults and
    // zero-fill were part of the fixed cost of an evaluation (bench/README.md, "synthesis").
    // Nothing reads the old costs. Empty before the first evaluation.
    eval_.swap_costs(costs_);
    detail::reserve_huge_pages(costs_, d.tr.size());
    costs_.resize(d.tr.size());
    double* c = costs_.data();
    detail::reserve_huge_pages(chi_, n);
    chi_.resize(n);
    double alpha = 1.0;
    // States are independent and α is a maximum, so the pass runs on all cores with the same
    // result (10^7 transitions at 10^6 states: a fixed cost of every evaluation).
    const auto rows = static_cast<std::int64_t>(n);
#pragma omp parallel for schedule(static) reduction(max : alpha) if (rows > 50000)
    for (std::int64_t si = 0; si < rows; ++si) {
      const auto s = static_cast<state_id>(si);
      double enabled_mass = 0.0;
      double disabled_mass = 0.0;
      std::size_t disabled = 0;
      for (auto i = d.off[s]; i < d.off[s + 1]; ++i) {
        if (en[i]) {
          enabled_mass += d.cost[i];
        } else {
          disabled_mass += d.cost[i];
          ++disabled;
        }
      }
      const bool scaled = disabled > 0 && d.conv == convention::redistribute && enabled_mass > 0.0;
      const double scale = scaled ? d.total[s] / enabled_mass : 1.0;
      double self = d.conv == convention::selfloop ? disabled_mass : 0.0;
      for (auto i = d.off[s]; i < d.off[s + 1]; ++i) {
        c[i] = 0.0;  // disabled: contributes nothing
        if (en[i]) {
          c[i] = scaled ? d.cost[i] * scale : d.cost[i];
          if (d.tr[i].target == s) {
            self += c[i];
            c[i] = 0.0;
          }
        }
      }
      if (self > 0.0) {
        const double keep = 1.0 - self;
        for (auto i = d.off[s]; i < d.off[s + 1]; ++i) c[i] /= keep;
        chi_[s] = d.chi[s] / keep;
      } else {
        chi_[s] = d.chi[s];
      }
      alpha = std::max(alpha, std::abs(chi_[s]));
    }
    eval_.swap_costs(costs_);
    for (state_id s = 0; s < n; ++s) eval_.set_chi(s, alpha == 1.0 ? chi_[s] : chi_[s] / alpha);
    // The warm start as it is, or scaled by 1/α into a buffer of its own.
    options.warm_start = warm;
    if (!warm.empty() && alpha != 1.0) {
      detail::reserve_huge_pages(guess_, warm.size());
      guess_.assign(warm.begin(), warm.end());
      for (double& x : guess_) x /= alpha;
      options.warm_start = guess_;
    }
    options.tolerance /= alpha;
    measure_result r = workspace_.measure(eval_, options);
    if (alpha != 1.0) {
      for (double& x : r.mu) x *= alpha;
      r.report.residual *= alpha;
      r.report.error_bound *= alpha;
    }
    return r;
  }

 private:
  // The automaton evaluated: the plant's transitions and offsets, borrowed (a copy of the
  // plant cost 6.9 s at 10^7 states, a tenth of the synthesis: bench/README.md), with costs
  // and χ of its own. synthesize() keeps the plant alive and unchanged while the evaluator
  // lives. No state names: the costs it evaluates are derived from validated ones.
  static automaton sharing_structure(const automaton& plant) {
    automaton::borrowed_parts p;
    p.events = plant.events_ptr();
    p.offsets = plant.offsets();
    p.transitions = plant.transitions();
    p.chi = plant.chi();
    p.alphabet.resize(plant.events().size());
    for (event_id e = 0; e < p.alphabet.size(); ++e) p.alphabet[e] = plant.in_alphabet(e);
    p.marked = plant.marking();
    p.initial = plant.initial();
    // A token for the borrowed spans' lifetime, which is the plant's (see above).
    p.owner = std::make_shared<int>(0);
    return automaton::from_borrowed(std::move(p));
  }

  const decision_process& dp_;
  automaton eval_;
  measure_workspace workspace_;
  std::vector<double> costs_;  // empty but while the costs are rewritten
  std::vector<double> chi_;    // χ/(1 − d) of the last evaluation
  std::vector<double> guess_;  // the warm start, scaled by 1/α
};

// Eight flags a step (a byte at a time was 20 ms of a 10^7-flag policy, once an evaluation).
std::uint64_t policy_hash(const flags& en) {
  std::uint64_t h = 1469598103934665603ull ^ en.size();
  std::size_t i = 0;
  for (; i + 8 <= en.size(); i += 8) {
    std::uint64_t word = 0;
    std::memcpy(&word, en.data() + i, 8);
    h = detail::fmix64(h ^ word) + 0x9e3779b97f4a7c15ull;
  }
  for (; i < en.size(); ++i) h = detail::fmix64(h ^ en[i]);
  return h;
}

// Keeps the larger gain, the lower state on ties (the same answer whatever the threads).
void keep_larger(improvement_bound& b, const improvement_bound& other) {
  if (other.value > b.value || (other.value == b.value && other.state < b.state)) b = other;
}

// One improvement step of `optimal`: switch a state's action only on strict improvement.
// States are independent, so the pass runs in parallel (flags are bytes: no shared words).
// `gain` receives the largest improvement of the one-step value over the states with a
// controllable event (largest_improvement's over those states, from the same best values):
// when the step changes nothing it is most of the certificate, which then needs no pass of
// its own over those states.
std::size_t improve_optimal(const decision_process& dp, std::span<const double> mu,
                            const flags& current, flags& next, double tol, std::size_t rows,
                            improvement_bound* gain = nullptr) {
  next = current;
  std::size_t changed = 0;
  improvement_bound largest;
  largest.value = minus_infinity;
  const auto n = static_cast<std::int64_t>(rows);
#pragma omp parallel reduction(+ : changed) if (n > 50000)
  {
    decision_process::scratch w;
    improvement_bound local;
    local.value = minus_infinity;
#pragma omp for schedule(dynamic, 4096) nowait
    for (std::int64_t si = 0; si < n; ++si) {
      const auto s = static_cast<state_id>(si);
      if (!dp.has_controllable[s]) continue;
      double now = minus_infinity;
      const double best = dp.best_action(s, mu, w, tol / 2, &current, &now);
      if (best - mu[s] > local.value) {
        local.value = best - mu[s];
        local.state = s;
      }
      if (!(best > now + tol)) continue;
      bool differs = false;
      for (const auto& e : w.c) {
        differs |= (next[e.i] != 0) != e.chosen;
        next[e.i] = e.chosen ? 1 : 0;
      }
      changed += differs;
    }
#pragma omp critical(musel_improve_optimal)
    keep_larger(largest, local);
  }
  if (gain) *gain = largest;
  return changed;
}

// One step of the paper's rule: keep exactly the controllable event with the best target.
std::size_t improve_paper(const decision_process& dp, std::span<const double> mu,
                          const flags& current, flags& next, double tol, std::size_t rows) {
  next = current;
  std::size_t changed = 0;
  for (state_id s = 0; s < rows; ++s) {
    if (!dp.has_controllable[s]) continue;
    double top = minus_infinity;
    std::size_t kept = automaton::npos;
    std::size_t enabled = 0;
    for (auto i = dp.off[s]; i < dp.off[s + 1]; ++i) {
      if (!dp.controllable[i]) continue;
      top = std::max(top, mu[dp.tr[i].target]);
      if (current[i]) {
        ++enabled;
        kept = i;
      }
    }
    std::size_t choice = automaton::npos;
    if (enabled == 1 && mu[dp.tr[kept].target] >= top - tol) {
      choice = kept;  // ties keep the current choice
    } else {
      for (auto i = dp.off[s]; i < dp.off[s + 1]; ++i)
        if (dp.controllable[i] && mu[dp.tr[i].target] >= top - tol) {
          choice = i;  // then the lowest event id
          break;
        }
    }
    bool differs = false;
    for (auto i = dp.off[s]; i < dp.off[s + 1]; ++i) {
      if (!dp.controllable[i]) continue;
      const unsigned char want = i == choice ? 1 : 0;
      differs |= next[i] != want;
      next[i] = want;
    }
    changed += differs;
  }
  return changed;
}

improvement_bound largest_improvement(const decision_process& dp, std::span<const double> mu,
                                      std::size_t rows, bool skip_controllable = false);

}  // namespace

improvement_bound largest_improvement(const automaton& plant, std::span<const double> mu,
                                      const synthesis_options& options) {
  return largest_improvement(plant, mu, options, plant.num_states());
}

improvement_bound largest_improvement(const automaton& plant, std::span<const double> mu,
                                      const synthesis_options& options, std::size_t rows) {
  if (mu.size() != plant.num_states())
    throw model_error("largest_improvement: the measure vector does not fit the plant");
  validate_costs(plant);
  decision_process dp(plant, options);
  return largest_improvement(dp, mu, rows);
}

namespace {

// The certificate over the states [0, rows) of a decision process already built (synthesize's
// own: building another one and validating the costs again was two more serial passes over the
// transitions at the end of every synthesis); with skip_controllable, over the states without a
// controllable event only (the last improvement step found the others').
improvement_bound largest_improvement(const decision_process& dp, std::span<const double> mu,
                                      std::size_t rows, bool skip_controllable) {
  improvement_bound b;
  b.value = minus_infinity;
  const auto n = static_cast<std::int64_t>(std::min(rows, dp.num_states()));
#pragma omp parallel if (n > 50000)
  {
    decision_process::scratch w;
    improvement_bound local;
    local.value = minus_infinity;
#pragma omp for schedule(dynamic, 4096) nowait
    for (std::int64_t si = 0; si < n; ++si) {
      const auto s = static_cast<state_id>(si);
      if (skip_controllable && dp.has_controllable[s]) continue;
      const double gain = dp.best_action(s, mu, w, 0.0) - mu[s];
      if (gain > local.value) {
        local.value = gain;
        local.state = s;
      }
    }
#pragma omp critical(musel_largest_improvement)
    keep_larger(b, local);
  }
  if (b.state == no_state) b.value = 0.0;
  return b;
}

}  // namespace

std::size_t improve_policy(const automaton& plant, std::span<const double> mu,
                           std::span<const unsigned char> current, std::vector<unsigned char>& next,
                           const synthesis_options& options, std::size_t rows) {
  if (mu.size() != plant.num_states() || current.size() != plant.num_transitions())
    throw model_error("improve_policy: the measure or the policy does not fit the plant");
  decision_process dp(plant, options);
  const flags now(current.begin(), current.end());
  const std::size_t n = std::min(rows, plant.num_states());
  return options.rule == synthesis_rule::paper
             ? improve_paper(dp, mu, now, next, options.tolerance, n)
             : improve_optimal(dp, mu, now, next, options.tolerance, n);
}

synthesis_result synthesize(const automaton& plant, const synthesis_options& options) {
  validate_costs(plant);
  if (!(options.tolerance >= 0.0))
    throw model_error("synthesis tolerance must be a non-negative number");
  synthesis_result r;
  r.rule = options.rule;
  r.conv = options.conv;
  r.single = options.single;
  r.allow_deadlock = options.allow_deadlock;
  const double tol = options.tolerance;
  const bool paper = options.rule == synthesis_rule::paper;
  decision_process dp(plant, options);
  evaluator ev(plant, dp);
  measure_options eval_options = options.measure;
  eval_options.tolerance = std::min(eval_options.tolerance, std::max(tol / 10, 1e-15));
  const double full = eval_options.tolerance;
  const state_id q0 = plant.initial();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = plant.num_states();

  // Inexact policy iteration where evaluations are iterative (a direct solve costs the same at
  // any tolerance). The first evaluation gets a ratio of μ's a-priori scale ‖χ‖∞/(1 − τ).
  const bool iterative =
      eval_options.method == solver_method::bicgstab ||
      eval_options.method == solver_method::gauss_seidel ||
      (eval_options.method == solver_method::automatic && n > eval_options.direct_limit);
  const bool inexact = !paper && iterative && options.inexact_ratio > 0.0;
  double tau = 0.0, chi_max = 0.0;
  for (state_id s = 0; s < n; ++s) {
    tau = std::max(tau, dp.total[s]);
    chi_max = std::max(chi_max, std::abs(dp.chi[s]));
  }
  double eval_tol = full;
  if (inexact && tau < 1.0) {
    const double loose = options.inexact_ratio * chi_max / (1.0 - tau);
    if (std::isfinite(loose)) eval_tol = std::max(full, loose);
  }
  auto at = [&](double t) {
    measure_options o = eval_options;
    o.tolerance = t;
    return o;
  };

  if (options.initial_policy) {
    try {
      validate(plant, *options.initial_policy);
    } catch (const model_error& e) {
      throw model_error(fmt::format("the initial policy does not fit the plant: {}", e.what()));
    }
  }
  r.warm_started = !paper && options.initial_policy.has_value();
  flags policy(plant.num_transitions(), 1);
  if (r.warm_started)
    std::copy(options.initial_policy->enabled.begin(), options.initial_policy->enabled.end(),
              policy.begin());
  // Whether the start lies outside the action space of `optimal` (the plant under single, say,
  // or a warm start with a deadlock): then the first step may lose, and policy iteration is
  // monotone from k = 1 on only.
  int start_outside = 0;
  if (!paper) {
    const auto rows = static_cast<std::int64_t>(n);
#pragma omp parallel for schedule(static) reduction(max : start_outside) if (rows > 50000)
    for (std::int64_t si = 0; si < rows; ++si) {
      const auto s = static_cast<state_id>(si);
      if (dp.has_controllable[s] && !dp.feasible(s, policy)) start_outside = 1;
    }
  }
  auto t0 = std::chrono::steady_clock::now();
  measure_result m = ev.run(policy, {}, at(eval_tol));
  synthesis_iteration row0;
  row0.mu_initial = q0 == no_state ? nan : m.mu[q0];
  row0.solver_iterations = m.report.iterations;
  row0.error_bound = m.report.error_bound;
  row0.solve_seconds = seconds_since(t0);
  r.iterations.push_back(row0);
  if (options.on_iteration) options.on_iteration(row0, m.mu);
  auto check_solve = [&](const measure_result& x, std::size_t k) {
    if (x.report.status != solve_status::converged)
      r.warnings.push_back(
          fmt::format("policy evaluation {}: solver {} {} after {} iterations (error bound {:.3g})",
                      k, to_string(x.report.method), to_string(x.report.status),
                      x.report.iterations, x.report.error_bound));
  };
  check_solve(m, 0);

  // Evaluates `en` (changed states from the policy of m) warm from m.mu and records the row.
  auto step = [&](const flags& en, std::size_t k, std::size_t changed, double improve_seconds) {
    auto t2 = std::chrono::steady_clock::now();
    measure_result m2 = ev.run(en, m.mu, at(eval_tol));
    synthesis_iteration row;
    row.k = k;
    row.mu_initial = q0 == no_state ? nan : m2.mu[q0];
    row.changed = changed;
    for (state_id s = 0; s < n; ++s) {
      row.largest_change = std::max(row.largest_change, std::abs(m2.mu[s] - m.mu[s]));
      row.largest_decrease = std::max(row.largest_decrease, m.mu[s] - m2.mu[s]);
    }
    row.solver_iterations = m2.report.iterations;
    row.error_bound = m2.report.error_bound;
    row.solve_seconds = seconds_since(t2);
    row.improve_seconds = improve_seconds;
    r.iterations.push_back(row);
    if (options.on_iteration) options.on_iteration(row, m2.mu);
    check_solve(m2, k);
    m = std::move(m2);
  };

  std::unordered_map<std::uint64_t, std::size_t> seen{{policy_hash(policy), 0}};
  flags next;
  // The certificate's part over the states with controllable events, when the last improvement
  // step (rule optimal) found it on the final μ.
  std::optional<improvement_bound> controllable_gain;
  for (;;) {
    auto t1 = std::chrono::steady_clock::now();
    improvement_bound gain;
    const std::size_t changed = paper ? improve_paper(dp, m.mu, policy, next, tol, n)
                                      : improve_optimal(dp, m.mu, policy, next, tol, n, &gain);
    const double improve_seconds = seconds_since(t1);
    if (changed == 0 && eval_tol <= full) {
      r.converged = true;
      if (!paper) controllable_gain = gain;
      break;
    }
    const std::size_t k = r.iterations.size();
    if (k >= options.max_iterations) {
      r.warnings.push_back(fmt::format(
          "stopped after {} policy evaluations (--max-iterations) while the policy still changed",
          k));
      break;
    }
    // An inexact μ that suggests stopping, or a revisited policy, is confirmed first: the same
    // policy again to the full tolerance (then exact policy iteration, which cannot cycle).
    bool revisits = false;
    if (changed > 0) {
      auto [it, fresh] = seen.try_emplace(policy_hash(next), k);
      if (!fresh) {
        if (eval_tol <= full) {
          r.warnings.push_back(fmt::format(
              "the {} rule cycles: the policy after iteration {} repeats that of iteration {}; "
              "stopped",
              to_string(options.rule), k - 1, it->second));
          break;
        }
        revisits = true;
      }
    }
    if (changed == 0 || revisits) {
      eval_tol = full;
      step(policy, k, 0, improve_seconds);
      continue;
    }
    if (inexact && r.iterations.back().k > 0)
      eval_tol = std::max(
          full, std::min(eval_tol, options.inexact_ratio * r.iterations.back().largest_change));
    step(next, k, changed, improve_seconds);
    policy.swap(next);
  }
  // Stopped by the cap on an inexact μ: certify the last policy's μ all the same.
  if (eval_tol > full) {
    eval_tol = full;
    step(policy, r.iterations.size(), 0, 0.0);
  }

  double worst_decrease = 0.0, worst_excess = 0.0;
  std::size_t worst_at = 0;
  // When the start (k = 0) lies outside the action space (the plant with --single, or a warm
  // start outside it), the first step may lose; policy iteration is monotone from k = 1 on.
  // Under inexact evaluations μᵏ is monotone only up to the errors: those of the two μ compared,
  // and the loss of a switch decided on an inexact μᵏ⁻¹ (twice its error in the one-step value,
  // amplified by 1/(1 − τ)).
  const std::size_t first_checked = start_outside ? 2 : 1;
  for (std::size_t j = 1; j < r.iterations.size(); ++j) {
    const auto& row = r.iterations[j];
    if (row.k < first_checked) continue;
    double slack = 0.0;
    if (inexact) {
      const double before = r.iterations[j - 1].error_bound;
      slack = row.error_bound + before + (tau < 1.0 ? 2.0 * before / (1.0 - tau) : 0.0);
    }
    if (row.largest_decrease - slack > worst_excess) {
      worst_excess = row.largest_decrease - slack;
      worst_decrease = row.largest_decrease;
      worst_at = row.k;
    }
  }
  if (worst_excess > std::max(tol, 1e-12))
    r.warnings.push_back(fmt::format(
        "mu decreased by up to {:.3g} at iteration {}: the {} rule is not monotone here{}",
        worst_decrease, worst_at, to_string(options.rule),
        paper ? " (the paper's Theorem 4.3 fails, docs/theory.md §4)" : " (numerical trouble?)"));

  improvement_bound cert;
  if (controllable_gain) {
    cert = largest_improvement(dp, m.mu, n, true);
    if (cert.state == no_state) cert.value = minus_infinity;
    keep_larger(cert, *controllable_gain);
    if (cert.state == no_state) cert.value = 0.0;
  } else {
    cert = largest_improvement(dp, m.mu, n);
  }
  r.certificate = cert.value;
  r.certificate_state = cert.state;
  if (cert.value > tol)
    r.warnings.push_back(fmt::format(
        "not optimal: state '{}' can still improve its one-step value by {:.6g}{}",
        plant.state_name(cert.state), cert.value,
        paper ? " (the paper's rule keeps one event; --rule optimal solves exactly)" : ""));

  r.mu = std::move(m.mu);
  r.last_solve = m.report;
  r.policy.enabled.assign(policy.begin(), policy.end());
  return r;
}

}  // namespace musel
