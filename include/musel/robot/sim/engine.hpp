#pragma once
/// Where the missions of an experiment run: the mission simulator (simulator_engine, here) or
/// Enki robots against the DCM over TCP (fleet_engine, robot/testbed/). The experiment pipeline
/// (robot/experiment/) is written once over this interface.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "musel/identify/identify.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// A stage of a long run starting (total 0), or `done` of `total` missions into it: the
/// progress of engines, the experiment pipeline, the test bed and the paper's report alike.
struct stage_progress {
  std::string stage;
  std::size_t done = 0;
  std::size_t total = 0;
};

/// One contender of an experiment: a supervisor (none: the open plant) and its name.
struct engine_contender {
  std::string name;               ///< its column in Table III ("G", "S1", "S*", ...)
  std::optional<supervisor> sup;  ///< none: the open plant
  convention conv = convention::redistribute;
};

class mission_engine {
 public:
  virtual ~mission_engine() = default;
  /// "simulator" or "enki".
  virtual std::string name() const = 0;
  /// The model the missions are reported to.
  virtual const automaton& plant() const = 0;
  /// `missions` open-plant missions (decisions uniform) from `seed`, and the costs identified
  /// from their events (the result's plant carries them).
  virtual identification identify(std::size_t missions, std::uint64_t seed,
                                  const identify_options& options) = 0;
  /// Every contender over the same missions (common random numbers), each row with μ at the
  /// initial state of its closed loop on `costed_plant`, in the order given.
  virtual evaluation evaluate(const std::vector<engine_contender>& contenders,
                              const automaton& costed_plant, const evaluation_options& options) = 0;
};

/// The mission simulator as an engine; refers to `sim`, which must outlive it.
class simulator_engine final : public mission_engine {
 public:
  explicit simulator_engine(const simulator& sim) : sim_(sim) {}
  std::string name() const override { return "simulator"; }
  const automaton& plant() const override { return sim_.plant(); }
  identification identify(std::size_t missions, std::uint64_t seed,
                          const identify_options& options) override;
  evaluation evaluate(const std::vector<engine_contender>& contenders,
                      const automaton& costed_plant, const evaluation_options& options) override;

 private:
  const simulator& sim_;
};

}  // namespace musel
