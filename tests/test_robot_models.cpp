// The robot scenario's models (examples/robot/): the submodels G1, G2, G3 of Section V, their
// composition, and the supervisors S1 and S2 computed by supcon from their specifications.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include "musel/compose/reachability.hpp"
#include "musel/io/model_file.hpp"
#include "musel/supcon/supcon.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

// The component states of a composed state name "g1|g2|g3".
std::vector<std::string> parts_of(const std::string& name) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t bar = name.find('|', start);
    out.push_back(name.substr(start, bar - start));
    if (bar == std::string::npos) return out;
    start = bar + 1;
  }
}

class RobotModels : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    m_ = new model(read_model(robot_file("plant.yaml")));
    plant_ = new automaton(build_plant(*m_));
  }
  static void TearDownTestSuite() {
    delete plant_;
    delete m_;
  }
  static const automaton& plant() { return *plant_; }
  static inline model* m_ = nullptr;
  static inline automaton* plant_ = nullptr;
};

TEST_F(RobotModels, The21EventsOfTableOneInOrder) {
  const std::vector<std::string> table1 = {
      "start_mission",      "search",        "find_blue_unit", "find_pink_unit", "find_enemy",
      "proceed_to_supply",  "ignore_unit",   "fight_enemy",    "avoid_enemy",    "finish_supply",
      "fail_supply",        "win_fight",     "lose_fight",     "battery_medium", "battery_low",
      "battery_dead",       "gripper_fault", "abort_mission",  "return_to_base", "ignore_anomaly",
      "return_successfully"};
  ASSERT_EQ(m_->events->size(), 21u);
  EXPECT_EQ(m_->events->names(), table1);
  EXPECT_EQ(plant().alphabet().size(), 21u);
  // Decisions are controllable; findings, outcomes and battery/gripper reports are not.
  const std::set<std::string> decisions = {"search",         "proceed_to_supply", "ignore_unit",
                                           "fight_enemy",    "avoid_enemy",       "abort_mission",
                                           "return_to_base", "ignore_anomaly"};
  for (event_id e = 0; e < m_->events->size(); ++e)
    EXPECT_EQ(m_->events->controllable(e), decisions.count(m_->events->name(e)) == 1)
        << m_->events->name(e);
}

TEST_F(RobotModels, SubmodelsAndWhoOwnsWhichEvent) {
  ASSERT_EQ(m_->components.size(), 3u);
  const automaton& g1 = m_->components[0];
  const automaton& g2 = m_->components[1];
  const automaton& g3 = m_->components[2];
  EXPECT_EQ(g1.name(), "G1");
  EXPECT_EQ(g1.num_states(), 18u);
  EXPECT_EQ(g2.num_states(), 4u);
  EXPECT_EQ(g3.num_states(), 2u);
  auto names = [](const automaton& g) {
    std::set<std::string> s;
    for (event_id e : g.alphabet()) s.insert(g.events().name(e));
    return s;
  };
  EXPECT_EQ(names(g2), (std::set<std::string>{"battery_medium", "battery_low", "battery_dead",
                                              "return_successfully", "start_mission"}));
  EXPECT_EQ(names(g3), (std::set<std::string>{"gripper_fault", "finish_supply",
                                              "return_successfully", "start_mission"}));
  EXPECT_EQ(names(g1).size(), 21u);  // G1 synchronises with both on their events
}

TEST_F(RobotModels, ComposedPlantSizeAgainstThePapers139) {
  // The paper reports 139 accessible states; ours has 92 of the 18 * 4 * 2 = 144 tuples
  // (examples/robot/README.md explains the difference).
  EXPECT_EQ(plant().num_states(), 92u);
  EXPECT_EQ(plant().num_transitions(), 214u);
  const auto acc = accessible_states(plant());
  EXPECT_EQ(std::count(acc.begin(), acc.end(), true), 92);
  // Nonblocking and live: every state reaches a marked state, and no state is a deadlock.
  const auto coacc = coaccessible_states(plant());
  EXPECT_EQ(std::count(coacc.begin(), coacc.end(), true), 92);
  for (state_id s = 0; s < plant().num_states(); ++s)
    EXPECT_FALSE(plant().out(s).empty()) << plant().state_name(s);
  EXPECT_EQ(plant().state_name(plant().initial()), "base|full|ok");
}

TEST_F(RobotModels, ChiOfTheComposedStates) {
  for (state_id s = 0; s < plant().num_states(); ++s) {
    const std::string g1 = parts_of(plant().state_name(s))[0];
    double expected = 0.0;
    if (g1 == "supplied") expected = 0.3;
    if (g1 == "won") expected = 0.5;
    if (g1 == "destroyed" || g1 == "stranded") expected = -1.0;
    if (g1 == "supply_failed") expected = -0.1;
    EXPECT_DOUBLE_EQ(plant().chi(s), expected) << plant().state_name(s);
  }
  // A dead battery only ever comes with a stranded robot.
  for (state_id s = 0; s < plant().num_states(); ++s) {
    const auto p = parts_of(plant().state_name(s));
    if (p[1] == "dead") {
      EXPECT_EQ(p[0], "stranded");
    }
  }
}

TEST_F(RobotModels, AFaultyGripperCannotFinishASupply) {
  const event_id finish = *plant().events().find("finish_supply");
  for (state_id s = 0; s < plant().num_states(); ++s) {
    const auto p = parts_of(plant().state_name(s));
    if (p[0].rfind("supplying_", 0) != 0) continue;
    EXPECT_EQ(plant().next(s, finish) != no_state, p[2] == "ok") << plant().state_name(s);
  }
}

// L(S) ⊆ L(G) and S never disables an uncontrollable event the plant can do.
void expect_controllable_supervisor(const automaton& g, const supcon_result& r) {
  const automaton& s = r.supervisor;
  ASSERT_GT(s.num_states(), 0u);
  ASSERT_EQ(r.plant_state.size(), s.num_states());
  for (state_id x = 0; x < s.num_states(); ++x) {
    const state_id p = r.plant_state[x];
    for (const auto& t : s.out(x)) {
      const event_id pe = *g.events().find(s.events().name(t.event));
      EXPECT_EQ(g.next(p, pe), r.plant_state[t.target]);
    }
    for (const auto& t : g.out(p)) {
      if (g.events().controllable(t.event)) continue;
      const auto se = s.events().find(g.events().name(t.event));
      ASSERT_TRUE(se);
      EXPECT_NE(s.next(x, *se), no_state)
          << "uncontrollable " << g.events().name(t.event) << " disabled at " << g.state_name(p);
    }
  }
}

// The controllable events the supervisor enables at each plant state it can be in.
std::vector<std::pair<std::vector<std::string>, std::string>> enabled_decisions(
    const automaton& g, const supcon_result& r) {
  std::vector<std::pair<std::vector<std::string>, std::string>> out;
  for (state_id x = 0; x < r.supervisor.num_states(); ++x)
    for (const auto& t : r.supervisor.out(x)) {
      const std::string e = r.supervisor.events().name(t.event);
      if (g.events().controllable(*g.events().find(e)))
        out.emplace_back(parts_of(g.state_name(r.plant_state[x])), e);
    }
  return out;
}

TEST_F(RobotModels, SupervisorS1SizeAndRules) {
  const supcon_result s1 = supcon(plant(), example_plant("robot/spec-s1.yaml"));
  // The paper reports 109 states for S1.
  EXPECT_EQ(s1.supervisor.num_states(), 63u);
  EXPECT_EQ(s1.supervisor.num_transitions(), 130u);
  expect_controllable_supervisor(plant(), s1);
  std::size_t fights = 0, ignores = 0;
  for (const auto& [p, e] : enabled_decisions(plant(), s1)) {
    if (e == "fight_enemy") {
      ++fights;
      EXPECT_EQ(p[1], "full");  // rule 1: no fight below a full battery
    }
    if (p[1] == "low") {
      EXPECT_TRUE(e != "ignore_anomaly" && e != "search");
    }  // rule 2
    if (p[2] == "faulty") {
      EXPECT_NE(e, "proceed_to_supply");
    }  // rule 3
    if (p[2] == "faulty" && p[0].rfind("supply_alert", 0) == 0) {
      EXPECT_NE(e, "ignore_anomaly");
    }
    ignores += e == "ignore_anomaly";
  }
  EXPECT_GT(fights, 0u);
  EXPECT_GT(ignores, 0u);
}

TEST_F(RobotModels, SupervisorS2SizeAndRules) {
  const supcon_result s2 = supcon(plant(), example_plant("robot/spec-s2.yaml"));
  // The paper reports 54 states for S2.
  EXPECT_EQ(s2.supervisor.num_states(), 28u);
  EXPECT_EQ(s2.supervisor.num_transitions(), 56u);
  expect_controllable_supervisor(plant(), s2);
  for (const auto& [p, e] : enabled_decisions(plant(), s2)) {
    const bool trouble = p[1] != "full" || p[2] == "faulty";
    if (trouble) {
      EXPECT_TRUE(e != "ignore_anomaly" && e != "search") << p[0] << " " << e;
    }
  }
}

TEST_F(RobotModels, S2IsMoreRestrictiveThanS1AndBothThanThePlant) {
  const supcon_result s1 = supcon(plant(), example_plant("robot/spec-s1.yaml"));
  const supcon_result s2 = supcon(plant(), example_plant("robot/spec-s2.yaml"));
  std::set<state_id> p1(s1.plant_state.begin(), s1.plant_state.end());
  std::set<state_id> p2(s2.plant_state.begin(), s2.plant_state.end());
  EXPECT_LT(p2.size(), p1.size());
  EXPECT_LT(p1.size(), plant().num_states());
}

}  // namespace
