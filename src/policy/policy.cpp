// The built-in policies of the supervisor in the loop.
#include "musel/policy/policy.hpp"
#include "musel/policy/environment.hpp"
#include "util/random.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "musel/error.hpp"

namespace musel {

std::string to_string(mission_outcome o) {
  switch (o) {
    case mission_outcome::returned:
      return "returned";
    case mission_outcome::destroyed:
      return "destroyed";
    case mission_outcome::stranded:
      return "stranded";
    case mission_outcome::timeout:
      return "timeout";
  }
  return "?";
}

std::optional<event_id> uniform_choice(std::span<const event_id> options, std::mt19937_64& rng) {
  // Exactly one draw per decision, whatever the options, so that policies that face the same
  // decisions stay on the same decision stream. The modulo of a 64-bit draw is biased by less
  // than 2^-60 for the few options a decision has, and unlike uniform_int_distribution it gives
  // the same choice with every standard library.
  const std::uint64_t x = rng();
  if (options.empty()) return std::nullopt;
  return options[static_cast<std::size_t>(x % options.size())];
}

std::optional<event_id> uniform_policy::choose(const decision& d, std::mt19937_64& rng) {
  return uniform_choice(d.offered, rng);
}

feedback_policy::feedback_policy(const automaton& plant, state_feedback f, std::string name)
    : plant_(plant), f_(std::move(f)), name_(std::move(name)) {
  validate(plant_, f_);
}

std::optional<event_id> feedback_policy::choose(const decision& d, std::mt19937_64& rng) {
  std::vector<event_id> allowed;
  for (event_id e : d.offered) {
    if (e >= plant_.events().size()) {
      allowed.push_back(e);
      continue;
    }
    const std::size_t t = d.plant_state < plant_.num_states()
                              ? plant_.find_transition(d.plant_state, e)
                              : automaton::npos;
    if (t == automaton::npos || f_.enabled[t]) allowed.push_back(e);
  }
  return uniform_choice(allowed, rng);
}

automaton_policy::automaton_policy(const event_table& plant_events, automaton supervisor,
                                   std::string name)
    : sup_(std::move(supervisor)), name_(std::move(name)) {
  if (sup_.initial() == no_state)
    throw model_error(fmt::format("supervisor '{}' has no initial state", name_));
  map_.assign(plant_events.size(), no_state);
  for (event_id e = 0; e < plant_events.size(); ++e) {
    if (auto s = sup_.events().find(plant_events.name(e)); s && sup_.in_alphabet(*s)) map_[e] = *s;
  }
  state_ = sup_.initial();
}

void automaton_policy::start_run() {
  state_ = sup_.initial();
  desync_ = 0;
}

void automaton_policy::start_mission(std::size_t) {
  first_event_ = true;
}

bool automaton_policy::allows(event_id e) const {
  if (e >= map_.size() || map_[e] == no_state) return true;
  return sup_.next(state_, map_[e]) != no_state;
}

std::optional<event_id> automaton_policy::choose(const decision& d, std::mt19937_64& rng) {
  std::vector<event_id> allowed;
  for (event_id e : d.offered)
    if (allows(e)) allowed.push_back(e);
  return uniform_choice(allowed, rng);
}

void automaton_policy::observe(const observed_step& step) {
  const bool first = first_event_;
  first_event_ = false;
  if (step.event >= map_.size() || map_[step.event] == no_state) return;
  const event_id e = map_[step.event];
  state_id next = sup_.next(state_, e);
  if (next == no_state && first) {
    next = sup_.next(sup_.initial(), e);
  }
  if (next == no_state) {
    ++desync_;
    return;
  }
  state_ = next;
}

std::unique_ptr<decision_policy> make_policy(const automaton& plant, const event_table& events,
                                             const supervisor& s, std::string name) {
  if (const auto* f = std::get_if<state_feedback>(&s))
    return std::make_unique<feedback_policy>(plant, *f, std::move(name));
  return std::make_unique<automaton_policy>(events, std::get<automaton>(s), std::move(name));
}

std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t mission, std::uint64_t stream) {
  return detail::splitmix64(detail::splitmix64(detail::splitmix64(seed) ^ mission) ^
                            (stream * 0xd1b54a32d192ed03ULL));
}

}  // namespace musel
