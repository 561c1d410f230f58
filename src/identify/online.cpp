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

drift_report test_drift(const online_estimator& est, std::span<const double> costs_in_force,
                        const drift_options& o) {
  if (!(o.epsilon >= 0.0) || !std::isfinite(o.epsilon))
    throw model_error(fmt::format("drift test: epsilon must be >= 0, got {}", o.epsilon));
  if (!(o.delta > 0.0 && o.delta < 1.0))
    throw model_error(fmt::format("drift test: delta must be in (0, 1), got {}", o.delta));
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

}  // namespace musel
