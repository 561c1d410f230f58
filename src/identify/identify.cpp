// Identification of event costs from traces (docs/theory.md §5).
#include "musel/identify/identify.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "musel/error.hpp"

namespace musel {

double hoeffding_epsilon(std::size_t n, double alpha) {
  if (!(alpha > 0.0 && alpha < 1.0))
    throw model_error(
        fmt::format("the Hoeffding confidence level alpha must be in (0, 1), got {}", alpha));
  if (n == 0) return std::numeric_limits<double>::infinity();
  return std::sqrt(std::log(2.0 / alpha) / (2.0 * static_cast<double>(n)));
}

std::size_t hoeffding_visits(double epsilon, double alpha) {
  if (!(alpha > 0.0 && alpha < 1.0))
    throw model_error(
        fmt::format("the Hoeffding confidence level alpha must be in (0, 1), got {}", alpha));
  if (!(epsilon > 0.0)) throw model_error("the Hoeffding accuracy epsilon must be > 0");
  return static_cast<std::size_t>(std::ceil(std::log(2.0 / alpha) / (2.0 * epsilon * epsilon)));
}

std::string to_string(unvisited_fallback f) {
  return f == unvisited_fallback::uniform ? "uniform" : "zero";
}

unvisited_fallback parse_unvisited_fallback(const std::string& name) {
  if (name == "uniform") return unvisited_fallback::uniform;
  if (name == "zero") return unvisited_fallback::zero;
  throw model_error(
      fmt::format("unknown fallback for unvisited states '{}' (known: uniform, zero)", name));
}

cost_estimator::cost_estimator(const automaton& plant, double theta)
    : plant_(&plant),
      theta_(theta),
      visits_(plant.num_states(), 0),
      counts_(plant.num_transitions(), 0),
      estimate_(plant.num_transitions(), 0.0) {
  if (!(theta >= 0.0 && theta < 1.0))
    throw model_error(fmt::format("the residue theta must be in [0, 1), got {}", theta));
}

void cost_estimator::observe_transition(std::size_t t) {
  const auto& offsets = plant_->offsets();
  // The source state of t: the last state whose transitions start at or before t.
  const auto it = std::upper_bound(offsets.begin(), offsets.end(), static_cast<std::uint64_t>(t));
  const auto q = static_cast<state_id>(it - offsets.begin() - 1);
  const double n = static_cast<double>(++visits_[q]);
  ++counts_[t];
  for (std::size_t u = offsets[q]; u < offsets[q + 1]; ++u) {
    const double target = u == t ? 1.0 - theta_ : 0.0;
    estimate_[u] += (target - estimate_[u]) / n;
  }
}

void cost_estimator::observe_other(state_id q) {
  const double n = static_cast<double>(++visits_[q]);
  const auto& offsets = plant_->offsets();
  for (std::size_t u = offsets[q]; u < offsets[q + 1]; ++u) estimate_[u] -= estimate_[u] / n;
}

void cost_estimator::forget(state_id q) {
  visits_[q] = 0;
  const auto& offsets = plant_->offsets();
  for (std::size_t u = offsets[q]; u < offsets[q + 1]; ++u) {
    counts_[u] = 0;
    estimate_[u] = 0.0;
  }
}

std::vector<double> cost_estimator::costs(unvisited_fallback fallback) const {
  std::vector<double> c = estimate_;
  const auto& offsets = plant_->offsets();
  for (state_id q = 0; q < plant_->num_states(); ++q) {
    if (visits_[q] != 0) continue;
    const std::size_t k = offsets[q + 1] - offsets[q];
    for (std::size_t u = offsets[q]; u < offsets[q + 1]; ++u)
      c[u] =
          fallback == unvisited_fallback::uniform ? (1.0 - theta_) / static_cast<double>(k) : 0.0;
  }
  return c;
}

std::size_t identification::min_visits() const {
  std::size_t best = 0;
  bool any = false;
  for (std::size_t v : visits) {
    if (v == 0) continue;
    if (!any || v < best) best = v;
    any = true;
  }
  return best;
}

double identification::worst_epsilon() const {
  return hoeffding_epsilon(min_visits(), alpha);
}

namespace {

struct unmodelled_key {
  state_id state;
  std::string event;
  friend bool operator<(const unmodelled_key& a, const unmodelled_key& b) {
    return std::tie(a.state, a.event) < std::tie(b.state, b.event);
  }
};

// Replays every line through the model, calling `step(q, t)` for each modelled event (t the
// transition index) and `other(q, name, line)` for each unmodelled event or exit (name empty).
template <class Step, class Other>
std::size_t replay(const automaton& plant, const std::vector<mission_trace>& traces,
                   bool restart_each_line, Step step, Other other) {
  std::size_t resyncs = 0;
  state_id q = plant.initial();
  for (const mission_trace& m : traces) {
    if (restart_each_line) {
      q = plant.initial();
    } else if (!m.events.empty()) {
      if (auto e = plant.events().find(m.events.front())) {
        if (plant.next(q, *e) == no_state && plant.next(plant.initial(), *e) != no_state) {
          q = plant.initial();
          ++resyncs;
        }
      }
    }
    for (const std::string& name : m.events) {
      const auto e = plant.events().find(name);
      const std::size_t t = e ? plant.find_transition(q, *e) : automaton::npos;
      if (t == automaton::npos) {
        other(q, name, m.line);
        continue;
      }
      step(q, t);
      q = plant.transitions()[t].target;
    }
    if (restart_each_line) other(q, std::string(), m.line);
  }
  return resyncs;
}

}  // namespace

identification identify(const automaton& plant, const std::vector<mission_trace>& traces,
                        const identify_options& options) {
  if (plant.initial() == no_state) throw model_error("identify: the plant has no initial state");
  cost_estimator est(plant, options.theta);
  hoeffding_epsilon(1, options.alpha);  // checks alpha

  // Entries to track: named ones, or the most frequent at states with a choice (two per state
  // at most, so that the history shows several states), from a counting pass.
  std::vector<std::size_t> tracked;
  for (const auto& [sname, ename] : options.track) {
    auto s = plant.find_state(sname);
    if (!s)
      throw model_error(fmt::format("--track: no state '{}' in the plant{}", sname,
                                    did_you_mean(sname, plant.state_names())));
    auto e = plant.events().find(ename);
    const std::size_t t = e ? plant.find_transition(*s, *e) : automaton::npos;
    if (t == automaton::npos) {
      std::vector<std::string> defined;
      for (const auto& tr : plant.out(*s)) defined.push_back(plant.events().name(tr.event));
      throw model_error(fmt::format("--track: event '{}' is not defined at state '{}'{}", ename,
                                    sname, did_you_mean(ename, defined)));
    }
    tracked.push_back(t);
  }
  if (options.track.empty() && options.auto_track > 0) {
    std::vector<std::size_t> counts(plant.num_transitions(), 0);
    replay(
        plant, traces, options.restart_each_line, [&](state_id, std::size_t t) { ++counts[t]; },
        [](state_id, const std::string&, int) {});
    std::vector<std::size_t> order;
    for (std::size_t t = 0; t < plant.num_transitions(); ++t) {
      if (counts[t] == 0) continue;
      order.push_back(t);
    }
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return counts[a] > counts[b]; });
    std::map<state_id, int> per_state;
    const auto& offsets = plant.offsets();
    for (std::size_t t : order) {
      if (tracked.size() >= options.auto_track) break;
      const auto it =
          std::upper_bound(offsets.begin(), offsets.end(), static_cast<std::uint64_t>(t));
      const auto q = static_cast<state_id>(it - offsets.begin() - 1);
      if (offsets[q + 1] - offsets[q] < 2) continue;
      if (per_state[q] >= 2) continue;
      ++per_state[q];
      tracked.push_back(t);
    }
  }
  std::sort(tracked.begin(), tracked.end());
  tracked.erase(std::unique(tracked.begin(), tracked.end()), tracked.end());

  identification id;
  id.theta = options.theta;
  id.alpha = options.alpha;
  id.missions = traces.size();
  id.others.assign(plant.num_states(), 0);
  std::vector<std::vector<std::size_t>> tracked_at(plant.num_states());
  for (std::size_t k = 0; k < tracked.size(); ++k) {
    const std::size_t t = tracked[k];
    entry_history h;
    h.transition = t;
    h.event = plant.transitions()[t].event;
    const auto it = std::upper_bound(plant.offsets().begin(), plant.offsets().end(),
                                     static_cast<std::uint64_t>(t));
    h.state = static_cast<state_id>(it - plant.offsets().begin() - 1);
    tracked_at[h.state].push_back(k);
    id.history.push_back(std::move(h));
  }
  std::vector<std::size_t> next_sample(plant.num_states(), 1);
  auto record = [&](state_id q) {
    if (tracked_at[q].empty()) return;
    const std::size_t n = est.visits(q);
    if (n < next_sample[q]) return;
    next_sample[q] = n < 100 ? n + 1 : n + std::max<std::size_t>(1, n / 100);
    for (std::size_t k : tracked_at[q]) {
      entry_history& h = id.history[k];
      h.visits.push_back(n);
      h.step.push_back(id.events);
      h.estimate.push_back(est.estimate(h.transition));
    }
  };

  std::map<unmodelled_key, unmodelled_event> unmodelled;
  id.resyncs = replay(
      plant, traces, options.restart_each_line,
      [&](state_id q, std::size_t t) {
        ++id.events;
        est.observe_transition(t);
        record(q);
      },
      [&](state_id q, const std::string& name, int line) {
        est.observe_other(q);
        ++id.others[q];
        if (!name.empty()) {
          ++id.events;
          auto [it, fresh] = unmodelled.try_emplace(unmodelled_key{q, name});
          unmodelled_event& u = it->second;
          if (fresh) {
            u.state = q;
            u.event = name;
            const auto e = plant.events().find(name);
            u.in_alphabet = e && plant.in_alphabet(*e);
            u.first_line = line;
          }
          ++u.count;
        }
        record(q);
      });
  // The last value of every history, if the schedule skipped it.
  for (entry_history& h : id.history) {
    const std::size_t n = est.visits(h.state);
    if (n != 0 && (h.visits.empty() || h.visits.back() != n)) {
      h.visits.push_back(n);
      h.step.push_back(id.events);
      h.estimate.push_back(est.estimate(h.transition));
    }
  }

  for (auto& [key, u] : unmodelled) id.unmodelled.push_back(std::move(u));
  std::stable_sort(id.unmodelled.begin(), id.unmodelled.end(),
                   [](const auto& a, const auto& b) { return a.count > b.count; });

  id.visits.resize(plant.num_states());
  id.epsilon.resize(plant.num_states());
  for (state_id q = 0; q < plant.num_states(); ++q) {
    id.visits[q] = est.visits(q);
    id.epsilon[q] = hoeffding_epsilon(id.visits[q], options.alpha);
    if (id.visits[q] == 0) id.unvisited.push_back(q);
  }
  id.counts.resize(plant.num_transitions());
  for (std::size_t t = 0; t < plant.num_transitions(); ++t) {
    id.counts[t] = est.count(t);
  }
  const auto& offsets = plant.offsets();
  for (state_id q = 0; q < plant.num_states(); ++q) {
    if (id.visits[q] == 0) continue;
    for (std::size_t t = offsets[q]; t < offsets[q + 1]; ++t) id.unobserved += id.counts[t] == 0;
  }
  id.plant = plant;
  id.plant.set_costs(est.costs(options.fallback));
  return id;
}

}  // namespace musel
