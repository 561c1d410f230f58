// The running estimate with a sliding window, and the (ε, δ) drift test (docs/adaptation.md).
#include "musel/identify/online.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "musel/error.hpp"

namespace musel {

online_estimator::online_estimator(const automaton& plant, double theta, std::size_t window)
    : plant_(&plant), theta_(theta), window_(window), all_(plant, theta) {
  if (window_ > 0) {
    visits_.assign(plant.num_states(), 0);
    ring_.resize(plant.num_states());
    in_window_.assign(plant.num_transitions(), 0);
  }
}

state_id online_estimator::source(std::size_t t) const {
  const auto& offsets = plant_->offsets();
  const auto it = std::upper_bound(offsets.begin(), offsets.end(), static_cast<std::uint64_t>(t));
  return static_cast<state_id>(it - offsets.begin() - 1);
}

namespace {

// Pushes outcome `o` into the ring of a state (capacity `window`, the oldest at
// visits % window once full), returning the outcome it replaces, or none.
std::optional<std::uint32_t> push(std::vector<std::uint32_t>& ring, std::size_t window,
                                  std::size_t visits_before, std::uint32_t o) {
  if (ring.size() < window) {
    ring.push_back(o);
    return std::nullopt;
  }
  std::uint32_t& slot = ring[visits_before % window];
  const std::uint32_t old = slot;
  slot = o;
  return old;
}

}  // namespace

void online_estimator::observe_transition(std::size_t t) {
  if (window_ == 0) return all_.observe_transition(t);
  const state_id q = source(t);
  const std::size_t first = plant_->offsets()[q];
  const auto o = static_cast<std::uint32_t>(t - first);
  if (auto old = push(ring_[q], window_, visits_[q], o); old && *old < plant_->out(q).size())
    --in_window_[first + *old];
  ++in_window_[t];
  ++visits_[q];
}

void online_estimator::observe_other(state_id q) {
  if (window_ == 0) return all_.observe_other(q);
  const std::size_t first = plant_->offsets()[q];
  const auto other = static_cast<std::uint32_t>(plant_->out(q).size());
  if (auto old = push(ring_[q], window_, visits_[q], other); old && *old < other)
    --in_window_[first + *old];
  ++visits_[q];
}

void online_estimator::forget(state_id q) {
  if (window_ == 0) return all_.forget(q);
  visits_[q] = 0;
  ring_[q].clear();
  ring_[q].shrink_to_fit();
  for (std::size_t t = plant_->offsets()[q]; t < plant_->offsets()[q + 1]; ++t) in_window_[t] = 0;
}

std::size_t online_estimator::visits(state_id q) const {
  return window_ > 0 ? visits_[q] : all_.visits(q);
}

std::size_t online_estimator::recent_visits(state_id q) const {
  return window_ > 0 ? ring_[q].size() : all_.visits(q);
}

double online_estimator::estimate(std::size_t t) const {
  if (window_ == 0) return all_.estimate(t);
  const std::size_t n = ring_[source(t)].size();
  return n ? (1.0 - theta_) * static_cast<double>(in_window_[t]) / static_cast<double>(n) : 0.0;
}

double online_estimator::estimate(state_id q, std::size_t t) const {
  if (window_ == 0) return all_.estimate(t);
  const std::size_t n = ring_[q].size();
  return n ? (1.0 - theta_) * static_cast<double>(in_window_[t]) / static_cast<double>(n) : 0.0;
}

std::vector<double> online_estimator::costs(unvisited_fallback fallback) const {
  // With a window, all_ has seen nothing: its costs are the fallback everywhere.
  std::vector<double> c = all_.costs(fallback);
  if (window_ == 0) return c;
  for (state_id q = 0; q < plant_->num_states(); ++q) {
    const std::size_t n = ring_[q].size();
    if (n == 0) continue;
    for (std::size_t t = plant_->offsets()[q]; t < plant_->offsets()[q + 1]; ++t)
      c[t] = (1.0 - theta_) * static_cast<double>(in_window_[t]) / static_cast<double>(n);
  }
  return c;
}

namespace {
void check_drift_options(const drift_options& o) {
  if (!(o.epsilon >= 0.0) || !std::isfinite(o.epsilon))
    throw model_error(fmt::format("drift test: epsilon must be >= 0, got {}", o.epsilon));
  if (!(o.delta > 0.0 && o.delta < 1.0))
    throw model_error(fmt::format("drift test: delta must be in (0, 1), got {}", o.delta));
}
}  // namespace

drift_report test_drift(const online_estimator& est, std::span<const double> costs_in_force,
                        const drift_options& o) {
  check_drift_options(o);
  const automaton& g = est.plant();
  if (costs_in_force.size() != g.num_transitions())
    throw model_error(fmt::format("drift test: {} costs for a plant of {} transitions",
                                  costs_in_force.size(), g.num_transitions()));
  drift_report r;
  for (state_id q = 0; q < g.num_states(); ++q) {
    if (g.out(q).empty()) continue;
    state_drift d;
    d.state = q;
    d.visits = est.recent_visits(q);
    d.tested = d.visits >= std::max<std::size_t>(o.min_visits, 1);
    if (d.tested) {
      ++r.tested;
      r.transitions_tested += g.out(q).size();
    }
    r.states.push_back(d);
  }
  // One union bound over every tested transition: the half-width grows only like the log of
  // their number.
  const double m = static_cast<double>(std::max<std::size_t>(r.transitions_tested, 1));
  const double log_term = std::log(2.0 * m / o.delta);
  for (state_drift& d : r.states) {
    if (!d.tested) continue;
    const auto& offsets = g.offsets();
    for (std::size_t t = offsets[d.state]; t < offsets[d.state + 1]; ++t)
      d.statistic = std::max(d.statistic, std::abs(est.estimate(t) - costs_in_force[t]));
    d.threshold = o.epsilon +
                  (1.0 - est.theta()) * std::sqrt(log_term / (2.0 * static_cast<double>(d.visits)));
    d.drifted = d.statistic > d.threshold;
    r.redesign = r.redesign || d.drifted;
  }
  return r;
}

drift_baseline make_baseline(const automaton& g, const state_feedback* policy) {
  if (!g.has_costs()) throw model_error("drift baseline: the plant has no costs in force");
  if (policy) validate(g, *policy);
  const auto costs = g.costs();
  const auto& offsets = g.offsets();
  const auto tr = g.transitions();
  drift_baseline b;
  b.expected.assign(g.num_transitions(), 0.0);
  b.pooled.assign(g.num_transitions(), 0);
  b.disabled.assign(g.num_transitions(), 0);
  b.scale.assign(g.num_states(), 1.0);
  b.outcomes.assign(g.num_states(), 0);
  for (state_id q = 0; q < g.num_states(); ++q) {
    double all = 0.0, enabled = 0.0;
    bool pool = false;
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) {
      const bool on = !policy || policy->enabled[t] != 0;
      b.disabled[t] = on ? 0 : 1;
      b.pooled[t] = g.events().controllable(tr[t].event) ? 1 : 0;
      all += costs[t];
      if (!on) continue;
      enabled += costs[t];
      if (b.pooled[t])
        pool = true;
      else
        ++b.outcomes[q];
    }
    if (pool) ++b.outcomes[q];
    b.scale[q] = enabled > 0.0 ? all / enabled : 1.0;
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
      if (!b.disabled[t]) b.expected[t] = costs[t] * b.scale[q];
    b.total_outcomes += b.outcomes[q];
  }
  return b;
}

namespace {

// The statistic, threshold and α of a tested state: its window against `compared(t)` (the
// baseline's expectation, or a reference sample's frequency), outcome by outcome, the commands
// pooled; the half-width of n_eff visits (n for one sample, 1/(1/n + 1/r) for two).
template <class Compared>
void score(state_test& r, const online_estimator& est, const drift_baseline& b, state_id q,
           const drift_options& o, Compared compared, double n_eff) {
  const auto& offsets = est.plant().offsets();
  double pool_estimate = 0.0, pool_compared = 0.0;
  for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) {
    if (b.disabled[t]) continue;
    if (b.pooled[t]) {
      pool_estimate += est.estimate(q, t);
      pool_compared += compared(t);
      continue;
    }
    r.drift.statistic = std::max(r.drift.statistic, std::abs(est.estimate(q, t) - compared(t)));
  }
  r.drift.statistic = std::max(r.drift.statistic, std::abs(pool_estimate - pool_compared));
  const double m = static_cast<double>(std::max<std::size_t>(b.total_outcomes, 1));
  const double k = static_cast<double>(std::max<std::size_t>(o.tests_per_window, 1));
  r.drift.threshold =
      o.epsilon + (1.0 - est.theta()) * std::sqrt(std::log(2.0 * k * m / o.delta) / (2.0 * n_eff));
  r.drift.drifted = r.drift.statistic > r.drift.threshold;
  r.alpha = o.delta * static_cast<double>(b.outcomes[q]) / (k * m);
}

}  // namespace

state_test test_state_drift(const online_estimator& est, const drift_baseline& b, state_id q,
                            const drift_options& o) {
  check_drift_options(o);
  state_test r;
  r.drift.state = q;
  r.drift.visits = est.recent_visits(q);
  r.drift.tested = b.outcomes[q] > 0 && r.drift.visits >= std::max<std::size_t>(o.min_visits, 1);
  if (!r.drift.tested) return r;
  score(
      r, est, b, q, o, [&](std::size_t t) { return b.expected[t]; },
      static_cast<double>(r.drift.visits));
  return r;
}

reference_sample::reference_sample(const automaton& plant, double theta, std::size_t size)
    : plant_(&plant),
      theta_(theta),
      size_(size),
      visits_(plant.num_states(), 0),
      counts_(plant.num_transitions(), 0),
      source_(plant.num_transitions()) {
  if (!(theta >= 0.0 && theta < 1.0))
    throw model_error(fmt::format("reference sample: theta must be in [0, 1), got {}", theta));
  if (size == 0) throw model_error("reference sample: its size must be at least 1 visit");
  for (state_id q = 0; q < plant.num_states(); ++q)
    for (std::size_t t = plant.offsets()[q]; t < plant.offsets()[q + 1]; ++t) source_[t] = q;
}

void reference_sample::observe_transition(state_id q, std::size_t t) {
  if (complete(q)) return;
  ++counts_[t];
  ++visits_[q];
}

void reference_sample::observe_other(state_id q) {
  if (!complete(q)) ++visits_[q];
}

void reference_sample::restart(state_id q) {
  visits_[q] = 0;
  for (std::size_t t = plant_->offsets()[q]; t < plant_->offsets()[q + 1]; ++t) counts_[t] = 0;
}

double reference_sample::frequency(std::size_t t) const {
  const std::uint32_t n = visits_[source_[t]];
  return n ? (1.0 - theta_) * static_cast<double>(counts_[t]) / static_cast<double>(n) : 0.0;
}

state_test test_state_against_reference(const online_estimator& est, const reference_sample& ref,
                                        const drift_baseline& b, state_id q,
                                        const drift_options& o) {
  check_drift_options(o);
  state_test r;
  r.drift.state = q;
  r.drift.against_reference = true;
  r.drift.visits = est.recent_visits(q);
  r.drift.reference_visits = ref.visits(q);
  const std::size_t least = std::max<std::size_t>(o.min_visits, 1);
  r.drift.tested = b.outcomes[q] > 0 && r.drift.visits >= least && ref.complete(q);
  if (!r.drift.tested) return r;
  const double spread = 1.0 / static_cast<double>(r.drift.visits) +
                        1.0 / static_cast<double>(r.drift.reference_visits);
  score(
      r, est, b, q, o, [&](std::size_t t) { return ref.frequency(t); }, 1.0 / spread);
  return r;
}

std::vector<double> adapted_costs(const online_estimator& est, const drift_baseline& b,
                                  std::span<const double> in_force, std::size_t min_visits) {
  const automaton& g = est.plant();
  if (in_force.size() != g.num_transitions() || b.expected.size() != g.num_transitions())
    throw model_error(fmt::format("adapted costs: {} costs in force for a plant of {} transitions",
                                  in_force.size(), g.num_transitions()));
  std::vector<double> c(in_force.begin(), in_force.end());
  const auto& offsets = g.offsets();
  for (state_id q = 0; q < g.num_states(); ++q) {
    if (est.recent_visits(q) < std::max<std::size_t>(min_visits, 1)) continue;
    double pool_estimate = 0.0, pool_in_force = 0.0;
    std::size_t pool_size = 0;
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) {
      if (b.disabled[t]) continue;
      if (b.pooled[t]) {
        pool_estimate += est.estimate(q, t);
        pool_in_force += in_force[t];
        ++pool_size;
        continue;
      }
      c[t] = est.estimate(q, t) / b.scale[q];
    }
    if (pool_size > 0) {
      const double pool = pool_estimate / b.scale[q];
      for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) {
        if (b.disabled[t] || !b.pooled[t]) continue;
        c[t] = pool_in_force > 0.0 ? pool * in_force[t] / pool_in_force
                                   : pool / static_cast<double>(pool_size);
      }
    }
    // The disabled transitions keep their costs in force; should the row then exceed 1 (it
    // can when θ(q) was below their mass), the enabled part gives way.
    double row = 0.0, fixed = 0.0;
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) {
      row += c[t];
      if (b.disabled[t]) fixed += c[t];
    }
    if (row > 1.0 && row > fixed) {
      const double shrink = std::max(0.0, 1.0 - fixed) / (row - fixed);
      for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t)
        if (!b.disabled[t]) c[t] *= shrink;
    }
  }
  return c;
}

}  // namespace musel
