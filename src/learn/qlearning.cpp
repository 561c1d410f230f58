// Tabular Q-learning over (plant state, controllable event), docs/learning.md.
#include "musel/learn/qlearning.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"
#include "util/random.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {

using detail::uniform01;

// The stream numbers of the simulator's world and decisions (simulator.cpp), so that the chain
// environment's decision stream is the one a policy would get in the simulator.
constexpr std::uint64_t world_stream = 1;
constexpr std::uint64_t decision_stream = 6;

}  // namespace

void validate(const qlearning_options& o) {
  auto fail = [](const std::string& what) { throw model_error("Q-learning: " + what); };
  if (o.checkpoint_every == 0) fail("checkpoint_every must be at least 1");
  if (!(o.epsilon_start >= 0.0 && o.epsilon_start <= 1.0))
    fail(fmt::format("epsilon_start must be in [0, 1], got {}", o.epsilon_start));
  if (!(o.epsilon_min >= 0.0 && o.epsilon_min <= 1.0))
    fail(fmt::format("epsilon_min must be in [0, 1], got {}", o.epsilon_min));
  if (!(o.epsilon_half_life > 0.0) || !std::isfinite(o.epsilon_half_life))
    fail(fmt::format("epsilon_half_life must be positive, got {}", o.epsilon_half_life));
  if (!(o.learning_rate_exponent > 0.5 && o.learning_rate_exponent <= 1.0))
    fail(fmt::format("learning_rate_exponent must be in (0.5, 1], got {}",
                     o.learning_rate_exponent));
  if (!(o.learning_rate_scale >= 1.0) || !std::isfinite(o.learning_rate_scale))
    fail(fmt::format("learning_rate_scale must be at least 1, got {}", o.learning_rate_scale));
  if (!std::isfinite(o.initial_q)) fail("initial_q must be finite");
  if (!(o.target > 0.0)) fail(fmt::format("target must be positive, got {}", o.target));
}

q_learner::q_learner(const automaton& plant, std::vector<double> discount,
                     const qlearning_options& o, std::string name)
    : plant_(plant),
      discount_(std::move(discount)),
      o_(o),
      name_(std::move(name)),
      q_(plant.num_transitions(), o.initial_q),
      n_(plant.num_transitions(), 0),
      controllable_(plant.num_transitions(), 0),
      decisions_(plant.num_states(), 0) {
  validate(o_);
  if (discount_.size() != plant_.num_states())
    throw model_error(fmt::format("Q-learning: {} discounts for a plant of {} states",
                                  discount_.size(), plant_.num_states()));
  for (state_id s = 0; s < plant_.num_states(); ++s)
    if (!(discount_[s] >= 0.0 && discount_[s] < 1.0))
      throw model_error(
          fmt::format("Q-learning: the discount T(q) at state '{}' is {}, not in "
                      "[0, 1)",
                      plant_.state_name(s), discount_[s]));
  const auto tr = plant_.transitions();
  for (std::size_t t = 0; t < tr.size(); ++t) {
    controllable_[t] = plant_.events().controllable(tr[t].event) ? 1 : 0;
    entries_ += controllable_[t];
  }
}

double q_learner::epsilon_at(std::size_t n) const {
  const double h = o_.epsilon_half_life;
  const double before = n == 0 ? 0.0 : static_cast<double>(n - 1);
  return std::max(o_.epsilon_min, o_.epsilon_start * h / (h + before));
}

void q_learner::start_run() {
  open_ = automaton::npos;
}

std::optional<event_id> q_learner::choose(const decision& d, std::mt19937_64& rng) {
  const state_id s = d.plant_state;
  candidates_.clear();
  choices_.clear();
  if (s < plant_.num_states()) {
    for (event_id e : d.defined) {
      const std::size_t t = plant_.find_transition(s, e);
      if (t != automaton::npos && controllable_[t]) {
        candidates_.push_back(t);
        choices_.push_back(e);
      }
    }
  }
  if (candidates_.empty()) return uniform_choice(d.offered, rng);

  double best = q_[candidates_.front()];
  for (std::size_t t : candidates_) best = std::max(best, q_[t]);
  if (learning_ && open_ != automaton::npos) {
    // One-step Q-learning between consecutive decisions (a semi-Markov step): the discounted
    // χ collected since the last decision, plus the discounted value of the best action here
    // (Q(s, a) holds T(s) already, so the discount stops before this state's).
    const double target = reward_ + carry_ * best;
    const double c = o_.learning_rate_scale;
    const double alpha =
        std::pow(c / (c + static_cast<double>(n_[open_]++)), o_.learning_rate_exponent);
    q_[open_] += alpha * (target - q_[open_]);
    ++total_updates_;
  }

  const double u = uniform01(rng);
  std::optional<event_id> pick;
  const bool explore = learning_ && u < epsilon_at(++decisions_[s]);
  if (learning_) {
    ++decisions_total_;
    explorations_ += explore;
  }
  if (explore) {
    pick = uniform_choice(choices_, rng);
  } else {
    std::vector<event_id>& tied = choices_;
    std::size_t k = 0;
    for (std::size_t i = 0; i < candidates_.size(); ++i)
      if (q_[candidates_[i]] == best) tied[k++] = tied[i];
    pick = uniform_choice(std::span<const event_id>(tied.data(), k), rng);
  }
  open_ = plant_.find_transition(s, *pick);
  reward_ = 0.0;
  carry_ = 1.0;
  scale_ = discount_[s];
  return pick;
}

void q_learner::observe(const observed_step& step) {
  if (!learning_ || open_ == automaton::npos || !step.modelled) return;
  // The discount of a state is applied on entering it, so that a state without events
  // (T(q) = 0) ends the sum even though no step leaves it. Unmodelled events leave the model's
  // state where it was; the identification counted them into θ(q), so T(q) already discounts
  // for them.
  carry_ = scale_;
  reward_ += scale_ * plant_.chi(step.to);
  scale_ *= discount_[step.to];
}

std::size_t q_learner::visited_entries() const {
  return static_cast<std::size_t>(
      std::count_if(n_.begin(), n_.end(), [](std::size_t n) { return n > 0; }));
}

state_feedback q_learner::greedy() const {
  state_feedback f = permissive(plant_);
  const auto off = plant_.offsets();
  for (state_id s = 0; s < plant_.num_states(); ++s) {
    bool any = false;
    double best = 0.0;
    for (auto t = off[s]; t < off[s + 1]; ++t) {
      if (!controllable_[t]) continue;
      best = any ? std::max(best, q_[t]) : q_[t];
      any = true;
    }
    if (!any) continue;
    for (auto t = off[s]; t < off[s + 1]; ++t)
      if (controllable_[t]) f.enabled[t] = q_[t] == best;
  }
  return f;
}

chain_environment::chain_environment(automaton costed_plant, std::size_t mission_length)
    : plant_(std::move(costed_plant)), length_(mission_length) {
  validate_costs(plant_);
  if (plant_.initial() == no_state)
    throw model_error("chain environment: the plant has no initial state");
  if (length_ == 0) throw model_error("chain environment: the mission length must be positive");
}

mission_result chain_environment::run_mission(decision_policy& p, std::size_t index,
                                              std::uint64_t seed, state_id& state) const {
  std::mt19937_64 world(stream_seed(seed, index, world_stream));
  std::mt19937_64 decide(stream_seed(seed, index, decision_stream));
  const auto tr = plant_.transitions();
  const auto cost = plant_.costs();
  const auto off = plant_.offsets();
  const event_table& ev = plant_.events();

  mission_result m;
  m.index = index;
  m.outcome = mission_outcome::timeout;
  p.start_mission(index);
  std::vector<event_id> offered;
  std::vector<std::size_t> enabled;
  for (std::size_t k = 0; k < length_; ++k) {
    const state_id q = state;
    if (off[q] == off[q + 1]) {
      state = plant_.initial();
      break;
    }
    offered.clear();
    for (auto t = off[q]; t < off[q + 1]; ++t)
      if (ev.controllable(tr[t].event)) offered.push_back(tr[t].event);
    std::optional<event_id> chosen;
    if (!offered.empty()) {
      decision d;
      d.mission = index;
      d.time = static_cast<double>(k);
      d.plant_state = q;
      d.offered = offered;
      d.defined = offered;
      ++m.decisions;
      chosen = p.choose(d, decide);
      if (chosen && std::find(offered.begin(), offered.end(), *chosen) == offered.end())
        throw model_error(fmt::format("policy '{}' chose '{}', which is not offered at '{}'",
                                      p.name(), ev.name(*chosen), plant_.state_name(q)));
      if (!chosen) ++m.waits;
    }
    // The redistribute convention: the chosen event and the uncontrollable ones, in proportion
    // to their costs. A policy that enables nothing where nothing else can happen cannot make
    // the chain wait; the state's controllable events then all stay enabled.
    enabled.clear();
    bool any_uncontrollable = false;
    for (auto t = off[q]; t < off[q + 1]; ++t)
      if (!ev.controllable(tr[t].event)) {
        enabled.push_back(t);
        any_uncontrollable = true;
      }
    for (auto t = off[q]; t < off[q + 1]; ++t)
      if (ev.controllable(tr[t].event) && (chosen ? tr[t].event == *chosen : !any_uncontrollable))
        enabled.push_back(t);
    double total = 0.0;
    for (std::size_t t : enabled) total += cost[t];
    const double u = uniform01(world);
    std::size_t pick = enabled.back();
    if (total > 0.0) {
      double acc = 0.0;
      for (std::size_t t : enabled) {
        acc += cost[t];
        if (u * total < acc) {
          pick = t;
          break;
        }
      }
    } else {
      pick = enabled[std::min(enabled.size() - 1,
                              static_cast<std::size_t>(u * static_cast<double>(enabled.size())))];
    }
    observed_step st;
    st.mission = index;
    st.time = static_cast<double>(k);
    st.from = q;
    st.event = tr[pick].event;
    st.to = tr[pick].target;
    st.modelled = true;
    st.decided = ev.controllable(st.event);
    state = st.to;
    m.performance += plant_.chi(st.to);
    m.events.push_back(st.event);
    m.states.push_back(st.to);
    m.modelled.push_back(1);
    p.observe(st);
  }
  m.duration = static_cast<double>(m.events.size());
  p.end_mission(index, m.outcome);
  return m;
}

namespace {

template <class Environment>
qlearning_result learn(const Environment& env, const automaton& plant, const automaton& costed,
                       const qlearning_options& o, std::optional<double> mu_star) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(o);
  validate_costs(costed);
  if (costed.num_states() != plant.num_states() ||
      costed.num_transitions() != plant.num_transitions())
    throw model_error(fmt::format(
        "Q-learning: the costed plant ({} states, {} transitions) is not the environment's "
        "plant ({} states, {} transitions)",
        costed.num_states(), costed.num_transitions(), plant.num_states(),
        plant.num_transitions()));
  if (plant.initial() == no_state) throw model_error("Q-learning: the plant has no initial state");
  if (mu_star && !std::isfinite(*mu_star)) throw model_error("Q-learning: mu* is not finite");

  q_learner q(plant, total_costs(costed), o);
  qlearning_result r;
  r.mu_star = mu_star;
  r.table_size = q.table_size();
  const double scale = mu_star ? std::max(std::abs(*mu_star), 1e-12) : 1.0;

  std::size_t events = 0;
  double block_performance = 0.0;
  std::size_t block_missions = 0;
  std::size_t block_decisions = 0, block_explorations = 0;
  auto checkpoint = [&](std::size_t missions) {
    qlearning_checkpoint c;
    c.missions = missions;
    c.events = events;
    c.exploration = q.decisions() > block_decisions
                        ? static_cast<double>(q.explorations() - block_explorations) /
                              static_cast<double>(q.decisions() - block_decisions)
                        : 0.0;
    block_decisions = q.decisions();
    block_explorations = q.explorations();
    c.mu_greedy = closed_loop_mu_initial(costed, supervisor{q.greedy()}, convention::redistribute);
    c.mean_performance =
        block_missions ? block_performance / static_cast<double>(block_missions) : 0.0;
    c.gap = mu_star ? (*mu_star - c.mu_greedy) / scale : 0.0;
    block_performance = 0.0;
    block_missions = 0;
    r.curve.push_back(c);
    if (o.on_checkpoint) o.on_checkpoint(c);
  };

  q.start_run();
  state_id state = plant.initial();
  checkpoint(0);
  for (std::size_t i = 0; i < o.missions; ++i) {
    const mission_result m = env.run_mission(q, i, o.seed, state);
    events += m.events.size();
    block_performance += m.performance;
    ++block_missions;
    if ((i + 1) % o.checkpoint_every == 0 || i + 1 == o.missions) checkpoint(i + 1);
  }

  r.policy = q.greedy();
  r.mu_initial = r.curve.back().mu_greedy;
  r.missions = o.missions;
  r.events = events;
  r.visited_entries = q.visited_entries();
  r.updates = q.total_updates();
  if (mu_star) {
    for (const auto& c : r.curve)
      if (c.gap <= o.target) {
        r.missions_to_target = c.missions;
        break;
      }
    std::size_t k = r.curve.size();
    while (k > 0 && r.curve[k - 1].gap <= o.target) --k;
    if (k < r.curve.size()) r.missions_to_stay = r.curve[k].missions;
  }
  r.seconds = detail::seconds_since(t0);
  return r;
}

}  // namespace

qlearning_result q_learn(const mission_environment& env, const automaton& costed_plant,
                         const qlearning_options& options, std::optional<double> mu_star) {
  return learn(env, env.plant(), costed_plant, options, mu_star);
}

qlearning_result q_learn(const chain_environment& env, const qlearning_options& options,
                         std::optional<double> mu_star) {
  return learn(env, env.plant(), env.plant(), options, mu_star);
}

std::string learning_curve_csv(const qlearning_result& r) {
  std::string out = "missions,events,exploration,mu_greedy,mean_performance,gap\n";
  for (const auto& c : r.curve)
    out += fmt::format("{},{},{},{},{},{}\n", c.missions, c.events, c.exploration, c.mu_greedy,
                       c.mean_performance, c.gap);
  return out;
}

}  // namespace musel
