#pragma once
/// A decision_policy whose decisions come from a DES control module (DCM) over a dcm_link: the
/// mission simulator (or any mission_environment) then runs with the DCM in the loop, as a
/// robot does. Every mission starts with a reset, every event the environment reports is
/// reported to the DCM, and every decision is the DCM's among the offered commands. With an
/// adaptive DCM (dcm_server_config::adapt) the DCM learns from these missions and swaps its
/// supervisor at a mission's start, so the policy needs no knowledge of adaptation.
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "musel/automaton/event_table.hpp"
#include "musel/dcm/link.hpp"
#include "musel/policy/policy.hpp"

namespace musel {

/// Decisions of the DCM behind `link`. `events` is the environment's event table
/// (simulator::events()), whose names the DCM's plant must share. Mission i resets the DCM with
/// stream_seed(seed, i, 0), so a run is reproducible whatever came before on the link; the
/// environment's decision stream (choose's rng) is not used.
///
///     dcm d(config);
///     session_link link(d);
///     dcm_policy p(link, sim.events(), "adaptive", 2004);
///     run_result r = sim.run(p, {.missions = 1000});
class dcm_policy final : public decision_policy {
 public:
  /// Keeps a copy of the event table; `link` must outlive the policy.
  dcm_policy(dcm_link& link, const event_table& events, std::string name, std::uint64_t seed = 0);
  std::string name() const override { return name_; }
  /// link.reset(stream_seed(seed, mission, 0)).
  void start_mission(std::size_t mission) override;
  /// link.decide(the offered names): the DCM's decision, or none (the robot waits).
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override;
  /// link.report(the event's name), chosen commands included.
  void observe(const observed_step& step) override;

  /// Requests the DCM refused (an event its model does not allow where it is, say).
  std::uint64_t refused() const noexcept { return refused_; }
  /// The last refusal's message ("" if none).
  const std::string& last_refusal() const noexcept { return last_refusal_; }

 private:
  void note(const dcm_reply& r);
  dcm_link& link_;
  event_table events_;
  std::string name_;
  std::uint64_t seed_;
  std::vector<std::string> offered_;  // scratch
  std::uint64_t refused_ = 0;
  std::string last_refusal_;
};

}  // namespace musel
