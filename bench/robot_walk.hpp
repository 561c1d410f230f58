#pragma once
// The simulated robot of the live-view benchmarks (bench_http_view, http_view_clients): it
// takes the DCM's decision, else a random uncontrollable event of its plant state, and starts
// a new mission every 30 events or where no uncontrollable event is defined.
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/dcm/client.hpp"

namespace musel::bench {

/// The event to report after `reply` at the robot's k-th step, or none: reset then.
inline std::optional<std::string> next_robot_event(const automaton& g, const dcm_reply& reply,
                                                   int k, std::mt19937_64& rng) {
  if (reply.decision) return *reply.decision;
  std::vector<event_id> unc;
  for (const transition& t : g.out(static_cast<state_id>(reply.plant_state)))
    if (!g.events().controllable(t.event)) unc.push_back(t.event);
  if (unc.empty() || k % 30 == 29) return std::nullopt;
  return g.events().name(unc[rng() % unc.size()]);
}

}  // namespace musel::bench
