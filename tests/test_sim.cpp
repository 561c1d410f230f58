// The mission simulator, the supervisor in the loop and the evaluation (Table III, Figure 5).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/robot/experiment/experiment.hpp"
#include "musel/robot/scenario/scenario.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/synthesize.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

scenario robot_scenario() {
  return read_scenario(robot_file("scenario.yaml"));
}

std::string expect_parse_error(const std::string& text) {
  try {
    parse_scenario_yaml(text, "s.yaml");
  } catch (const parse_error& e) {
    return e.diagnostics().front().str();
  }
  ADD_FAILURE() << "no parse_error for:\n" << text;
  return {};
}

TEST(Scenario, TheShippedScenarioReadsAndValidates) {
  const scenario s = robot_scenario();
  EXPECT_EQ(s.name, "supply-and-combat");
  EXPECT_DOUBLE_EQ(s.supply_pink.mean, 14.0);
  EXPECT_GT(s.drain[static_cast<std::size_t>(activity::fighting)],
            s.drain[static_cast<std::size_t>(activity::supplying)]);
  EXPECT_DOUBLE_EQ(s.win_probability(1.0), s.win_at_full);
  EXPECT_DOUBLE_EQ(s.win_probability(0.0), s.win_at_empty);
  EXPECT_DOUBLE_EQ(s.win_probability(0.5), 0.5 * (s.win_at_full + s.win_at_empty));
}

TEST(Scenario, LocatedErrors) {
  EXPECT_EQ(expect_parse_error("musel-scenario: 1\nsearch:\n  blue_units: 0.1\n"),
            "s.yaml:3:3: unknown key 'blue_units' in 'search' (did you mean 'blue_unit'?)");
  EXPECT_EQ(expect_parse_error("musel-scenario: 1\nsupply:\n  success: 1.5\n"),
            "s.yaml:3:12: supply.success must be in [0, 1], got 1.5");
  EXPECT_EQ(expect_parse_error("musel-scenario: 1\nfight:\n  duration: {mean: x}\n"),
            "s.yaml:3:20: fight.duration.mean must be a number, got 'x'");
  EXPECT_EQ(expect_parse_error("name: x\n"),
            "s.yaml:1:1: missing 'musel-scenario: 1' (the format version)");
  const std::string order =
      expect_parse_error("musel-scenario: 1\nbattery:\n  thresholds: {medium: 0.3, low: 0.6}\n");
  EXPECT_NE(order.find("1 > medium > low > dead"), std::string::npos) << order;
}

TEST(Simulator, SameSeedSameMissionsDifferentSeedDifferentMissions) {
  simulator sim(robot_scenario(), robot_plant());
  uniform_policy a, b;
  const run_result r1 = sim.run(a, {.missions = 200, .seed = 11});
  const run_result r2 = sim.run(b, {.missions = 200, .seed = 11});
  const run_result r3 = sim.run(a, {.missions = 200, .seed = 12});
  ASSERT_EQ(r1.missions.size(), 200u);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < 200; ++i) {
    EXPECT_EQ(r1.missions[i].events, r2.missions[i].events);
    EXPECT_EQ(r1.missions[i].duration, r2.missions[i].duration);
    differ += r1.missions[i].events != r3.missions[i].events;
  }
  EXPECT_GT(differ, 150u);
  EXPECT_EQ(traces_text(r1, sim.events()), traces_text(r2, sim.events()));
}

TEST(Simulator, MissionsRunFromStartToAReturnOrALoss) {
  const automaton plant = robot_plant();
  simulator sim(robot_scenario(), plant);
  uniform_policy g;
  const run_result r = sim.run(g, {.missions = 400, .seed = 3});
  const event_id start = *sim.events().find("start_mission");
  const event_id back = *sim.events().find("return_successfully");
  std::size_t lost = 0;
  for (const mission_result& m : r.missions) {
    ASSERT_FALSE(m.events.empty());
    EXPECT_EQ(m.events.front(), start);
    EXPECT_EQ(std::count(m.events.begin(), m.events.end(), start), 1);
    EXPECT_EQ(m.unmodelled, 0u);  // the shipped model covers everything the robot does
    switch (m.outcome) {
      case mission_outcome::returned:
        EXPECT_EQ(m.events.back(), back);
        EXPECT_EQ(m.states.back(), plant.initial());
        break;
      case mission_outcome::destroyed:
      case mission_outcome::stranded:
        ++lost;
        EXPECT_DOUBLE_EQ(plant.chi(m.states.back()), -1.0);
        break;
      case mission_outcome::timeout:
        ADD_FAILURE() << "mission " << m.index << " timed out";
    }
    // Performance is Σ χ over the visited states.
    double sum = 0.0;
    for (state_id s : m.states) sum += plant.chi(s);
    EXPECT_NEAR(m.performance, sum, 1e-12);
  }
  EXPECT_GT(lost, 0u);
  EXPECT_LT(lost, 200u);
}

TEST(Simulator, FourHundredMissionsEachEndOnce) {
  simulator sim(robot_scenario(), robot_plant());
  uniform_policy g;
  const run_result r = sim.run(g, {.missions = 400, .seed = 5});
  ASSERT_EQ(r.missions.size(), 400u);
  for (std::size_t i = 0; i < r.missions.size(); ++i) EXPECT_EQ(r.missions[i].index, i);
}

TEST(Simulator, CommonRandomNumbersGiveEveryPolicyTheSameWorld) {
  simulator sim(robot_scenario(), robot_plant());
  uniform_policy g;
  const automaton& plant = sim.plant();
  const supcon_result s2 = supcon(plant, example_plant("robot/spec-s2.yaml"));
  automaton_policy s(sim.events(), s2.supervisor, "S2");
  const run_result a = sim.run(g, {.missions = 300, .seed = 9});
  const run_result b = sim.run(s, {.missions = 300, .seed = 9});
  // The robot starts every mission searching: its first report does not depend on the policy.
  for (std::size_t i = 0; i < 300; ++i) {
    ASSERT_GE(a.missions[i].events.size(), 2u);
    ASSERT_GE(b.missions[i].events.size(), 2u);
    EXPECT_EQ(a.missions[i].events[1], b.missions[i].events[1]) << "mission " << i;
  }
  EXPECT_EQ(s.desynchronisations(), 0u);
}

// A policy that never enables anything: the robot waits until its battery dies.
class do_nothing final : public decision_policy {
 public:
  std::string name() const override { return "idle"; }
  std::optional<event_id> choose(const decision&, std::mt19937_64&) override {
    return std::nullopt;
  }
};

// A policy that answers with a command the robot did not offer.
class rogue final : public decision_policy {
 public:
  std::string name() const override { return "rogue"; }
  std::optional<event_id> choose(const decision& d, std::mt19937_64&) override {
    return d.offered.front() + 1000;
  }
};

TEST(Simulator, ASupervisorThatEnablesNothingMakesTheRobotWait) {
  simulator sim(robot_scenario(), robot_plant());
  do_nothing p;
  const run_result r = sim.run(p, {.missions = 20, .seed = 1});
  for (const mission_result& m : r.missions) {
    EXPECT_EQ(m.outcome, mission_outcome::stranded);
    EXPECT_GE(m.waits, 1u);
    // Battery reports at a decision state are unmodelled, and the model's state stays there.
    EXPECT_GT(m.unmodelled, 0u);
  }
  // Every mission after the first starts from a state that cannot take start_mission.
  EXPECT_TRUE(r.missions[1].resynced);
  EXPECT_FALSE(r.unmodelled.empty());
  rogue q;
  EXPECT_THROW(sim.run(q, {.missions = 1, .seed = 1}), model_error);
}

TEST(Simulator, UnmodelledEventsAreCountedNeverFatal) {
  // The plant without the gripper fault during a return trip: the robot still reports it.
  model m = read_model(robot_file("plant.yaml"));
  std::string text = read_file(robot_file("plant.yaml"));
  const std::string line = "      - [returning, gripper_fault, returning]\n";
  const std::size_t at = text.find(line);
  ASSERT_NE(at, std::string::npos);
  text.erase(at, line.size());
  const automaton reduced = build_plant(parse_model_yaml(text, "reduced.yaml"));
  simulator sim(robot_scenario(), reduced);
  uniform_policy g;
  const run_result r = sim.run(g, {.missions = 1500, .seed = 4});
  ASSERT_FALSE(r.unmodelled.empty());
  std::size_t total = 0;
  for (const auto& u : r.unmodelled) {
    EXPECT_EQ(sim.events().name(u.event), "gripper_fault");
    EXPECT_EQ(reduced.state_name(u.state).rfind("returning|", 0), 0u);
    total += u.count;
  }
  std::size_t per_mission = 0;
  for (const auto& mr : r.missions) per_mission += mr.unmodelled;
  EXPECT_EQ(total, per_mission);
  for (const auto& mr : r.missions) EXPECT_NE(mr.outcome, mission_outcome::timeout);
}

TEST(Simulator, EventsThePlantLacksAreStillReported) {
  // A one-state plant that knows only start_mission: every other report is unmodelled.
  const automaton tiny = build_plant(parse_model_yaml(
      "musel: 1\nevents: [{name: start_mission}]\nautomata:\n  - name: g\n    initial: x\n"
      "    states: [x]\n    transitions: [[x, start_mission, x]]\n",
      "tiny.yaml"));
  simulator sim(robot_scenario(), tiny);
  EXPECT_EQ(sim.events().size(), 21u);
  uniform_policy g;
  const run_result r = sim.run(g, {.missions = 10, .seed = 2});
  for (const auto& m : r.missions) EXPECT_EQ(m.unmodelled + 1, m.events.size());
}

TEST(Simulator, ControllabilityMustMatchTheRobot) {
  const automaton wrong = build_plant(parse_model_yaml(
      "musel: 1\nevents: [{name: start_mission, controllable: true}]\nautomata:\n  - name: g\n"
      "    initial: x\n    states: [x]\n    transitions: [[x, start_mission, x]]\n",
      "wrong.yaml"));
  EXPECT_THROW(simulator(robot_scenario(), wrong), model_error);
}

// The whole pipeline of Section V: identification from open-plant missions, S1 and S2 by
// supcon, S* by the paper's rule, the optimum, and 400 missions each.
evaluation paper_experiment(std::uint64_t seed) {
  const automaton plant = robot_plant();
  const simulator sim(robot_scenario(), plant);
  const identification id = identify_by_simulation(sim, 1200, seed + 1);
  const supcon_result s1 = supcon(plant, example_plant("robot/spec-s1.yaml"));
  const supcon_result s2 = supcon(plant, example_plant("robot/spec-s2.yaml"));
  synthesis_options paper;
  paper.rule = synthesis_rule::paper;
  const synthesis_result star = synthesize(id.plant, paper);
  const synthesis_result best = synthesize(id.plant);
  std::vector<contender> cs = {
      null_contender(id.plant),
      supervisor_contender(sim, id.plant, supervisor{s1.supervisor}, "S1"),
      supervisor_contender(sim, id.plant, supervisor{s2.supervisor}, "S2"),
      supervisor_contender(sim, id.plant, supervisor{star.policy}, "S*"),
      supervisor_contender(sim, id.plant, supervisor{best.policy}, "optimal")};
  return evaluate_supervisors(sim, cs, {.missions = 400, .seed = seed});
}

TEST(Evaluation, SameSeedSameReport) {
  const evaluation a = paper_experiment(2004);
  const evaluation b = paper_experiment(2004);
  EXPECT_EQ(table_text(a), table_text(b));
  EXPECT_EQ(cumulative_csv(a), cumulative_csv(b));
  ASSERT_EQ(a.rows.size(), 5u);
  for (const auto& row : a.rows) {
    EXPECT_EQ(row.missions, 400u);
    EXPECT_EQ(row.cumulative.size(), 400u);
    EXPECT_EQ(row.unmodelled, 0u);
    EXPECT_EQ(row.timeouts, 0u);
    EXPECT_TRUE(row.mu_initial.has_value());
  }
}

// Different seeds, same conclusions: the optimum has the largest μ at the initial state, and
// the best cumulative performance over the 400 missions. S* (the paper's rule) makes the same
// choice as the optimum at every frequently visited state on this plant, so the two differ
// only in the few missions that reach a state where they disagree: there the optimum is
// allowed a small shortfall (2 % of its total).
TEST(Evaluation, DifferentSeedsSameConclusions) {
  for (std::uint64_t seed : {2004u, 7u, 31u}) {
    const evaluation ev = paper_experiment(seed);
    const auto& g = ev.rows[0];
    const auto& s1 = ev.rows[1];
    const auto& s2 = ev.rows[2];
    const auto& star = ev.rows[3];
    const auto& opt = ev.rows[4];
    for (const auto& row : ev.rows)
      EXPECT_GE(*opt.mu_initial, *row.mu_initial - 1e-9) << row.name << " seed " << seed;
    EXPECT_GT(*star.mu_initial, *s1.mu_initial) << seed;
    EXPECT_GT(*s1.mu_initial, *g.mu_initial) << seed;
    EXPECT_GT(*s2.mu_initial, *g.mu_initial) << seed;
    for (const auto* row : {&g, &s1, &s2})
      EXPECT_GT(opt.cumulative_performance(), row->cumulative_performance())
          << row->name << " seed " << seed;
    EXPECT_GE(opt.cumulative_performance(), 0.98 * star.cumulative_performance()) << seed;
    // S* and the optimum supply at every unit they find with a working gripper, as in the
    // paper, where S* proceeds to supply far more often than S1 and S2.
    EXPECT_GT(star.proceed_ratio(), 0.9) << seed;
    EXPECT_LT(s1.proceed_ratio(), 0.7) << seed;
    EXPECT_GT(s1.cumulative_performance(), g.cumulative_performance()) << seed;
  }
}

TEST(Evaluation, StatisticsAddUp) {
  const evaluation ev = paper_experiment(99);
  for (const auto& row : ev.rows) {
    EXPECT_EQ(row.returned + row.robots_lost + row.timeouts, row.missions) << row.name;
    EXPECT_LE(row.wins, row.fights);
    EXPECT_LE(row.finish_supply + row.fail_supply, row.proceed_to_supply);
    EXPECT_LE(row.proceed_to_supply, row.units_found);
    double sum = 0.0;
    for (double p : row.performance) sum += p;
    EXPECT_NEAR(sum, row.cumulative_performance(), 1e-9);
  }
  const std::string csv = cumulative_csv(ev);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "mission,G,S1,S2,S*,optimal");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 401);
}

TEST(Evaluation, MissionsReplayedByNameGiveTheSimulatorsRow) {
  // Two independent paths to one Table III row: the simulator's own bookkeeping (ids, states
  // and performance as it ran) and a replay of the event names alone, as the Enki test bed
  // reports its missions.
  simulator sim(robot_scenario(), robot_plant());
  uniform_policy g;
  const run_result r = sim.run(g, {.missions = 300, .seed = 17});
  std::vector<named_mission> named;
  for (const mission_result& m : r.missions) {
    named_mission n;
    for (event_id e : m.events) n.events.push_back(sim.events().name(e));
    n.outcome = m.outcome;
    n.duration = m.duration;
    n.waits = m.waits;
    named.push_back(std::move(n));
  }
  const mission_statistics a = summarize(sim, r);
  const mission_statistics b = summarize_missions(sim.plant(), sim.world().events, named, "G");
  EXPECT_EQ(b.missions, 300u);
  EXPECT_EQ(a.units_found, b.units_found);
  EXPECT_EQ(a.proceed_to_supply, b.proceed_to_supply);
  EXPECT_EQ(a.finish_supply, b.finish_supply);
  EXPECT_EQ(a.fail_supply, b.fail_supply);
  EXPECT_EQ(a.fights, b.fights);
  EXPECT_EQ(a.wins, b.wins);
  EXPECT_EQ(a.aborts, b.aborts);
  EXPECT_EQ(a.destroyed, b.destroyed);
  EXPECT_EQ(a.stranded, b.stranded);
  EXPECT_EQ(a.returned, b.returned);
  EXPECT_EQ(a.events, b.events);
  EXPECT_EQ(a.unmodelled, b.unmodelled);
  ASSERT_EQ(a.performance.size(), b.performance.size());
  for (std::size_t i = 0; i < a.performance.size(); ++i)
    EXPECT_DOUBLE_EQ(a.performance[i], b.performance[i]) << "mission " << i;
  EXPECT_GT(a.fights, 0u);
  EXPECT_GT(a.robots_lost, 0u);
}

TEST(Evaluation, ReplayedMissionsCountUnknownAndImpossibleEventsAsUnmodelled) {
  const automaton plant = robot_plant();
  const scenario_events names;
  // find_enemy cannot happen at the base; "meteor" is no event of the model; the rest is a
  // won fight (chi 0.5) and a return home.
  const std::vector<named_mission> missions = {
      {{"find_enemy", "start_mission", "find_enemy", "fight_enemy", "win_fight", "meteor",
        "return_to_base", "return_successfully"},
       mission_outcome::returned,
       3.0,
       0}};
  const mission_statistics s = summarize_missions(plant, names, missions, "x");
  EXPECT_EQ(s.unmodelled, 2u);
  EXPECT_EQ(s.enemies_found, 2u);
  EXPECT_EQ(s.fights, 1u);
  EXPECT_EQ(s.wins, 1u);
  EXPECT_EQ(s.returned, 1u);
  ASSERT_EQ(s.performance.size(), 1u);
  EXPECT_DOUBLE_EQ(s.performance[0], 0.5);
}

}  // namespace

// The experiment pipeline on the simulator gives, contender for contender, what the
// simulator's own evaluation gives for the same supervisors (two paths to Table III).
TEST(Experiment, ThePipelineEqualsTheSimulatorsEvaluationOfTheSameSupervisors) {
  const simulator sim(robot_scenario(), robot_plant());
  simulator_engine engine(sim);
  experiment_options o;
  o.costed_plant = costed_robot_plant();
  o.specs = {{"S1", example_plant("robot/spec-s1.yaml")}};
  o.evaluate_missions = 60;
  o.seed = 11;
  const experiment_result x = run_experiment(engine, o);
  ASSERT_EQ(x.plan.contenders.size(), 4u);  // G, S1, S*, optimal, in that order
  EXPECT_EQ(x.plan.contenders[0].key, "null");
  EXPECT_EQ(x.plan.contenders[1].key, "S1");
  EXPECT_EQ(x.plan.contenders[2].key, "S*");
  EXPECT_EQ(x.plan.contenders[3].key, "optimal");
  EXPECT_FALSE(x.plan.id);  // the costs were given
  EXPECT_EQ(x.plan.contenders[1].states, x.plan.supcon[0].supervisor.num_states());

  const automaton& costed = *o.costed_plant;
  const synthesis_result opt = synthesize(costed);
  const evaluation by_hand = evaluate_supervisors(
      sim,
      {null_contender(costed),
       supervisor_contender(sim, costed, supervisor{x.plan.supcon[0].supervisor}, "S1"),
       supervisor_contender(sim, costed, supervisor{opt.policy}, "optimal")},
      {.missions = 60, .seed = 11});
  for (const auto& [i, j] : {std::pair{0, 0}, std::pair{1, 1}, std::pair{3, 2}}) {
    EXPECT_EQ(x.ev.rows[i].cumulative, by_hand.rows[j].cumulative) << by_hand.rows[j].name;
    EXPECT_EQ(x.ev.rows[i].events, by_hand.rows[j].events) << by_hand.rows[j].name;
    EXPECT_EQ(x.ev.rows[i].mu_initial, by_hand.rows[j].mu_initial) << by_hand.rows[j].name;
  }
  EXPECT_NEAR(*x.ev.rows[3].mu_initial, opt.mu[costed.initial()], 1e-12);
}

TEST(Experiment, AnEmptySupconSupervisorIsAnErrorNamingTheSpecification) {
  const simulator sim(robot_scenario(), robot_plant());
  simulator_engine engine(sim);
  experiment_options o;
  o.costed_plant = costed_robot_plant();
  // A specification without a marked state: no nonblocking supervisor exists.
  o.specs = {{"never", build_plant(parse_model_yaml(
                           "musel: 1\nname: never\nevents:\n  - {name: start_mission}\n"
                           "automata:\n  - name: never\n    initial: s\n    states:\n"
                           "      - {name: s}\n    transitions:\n      - [s, start_mission, s]\n",
                           "never.yaml"))}};
  try {
    plan_experiment(engine, o);
    FAIL() << "no error";
  } catch (const model_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "never: the supremal controllable sublanguage of the specification is empty (no "
              "supervisor meets it)");
  }
}

// A scenario with a change (docs/scenario-format.md, "change"): missions before it are those of
// the scenario as written, bit for bit; from after_mission on the world is changed(scenario).
namespace {

scenario drift_scenario() {
  return read_scenario(robot_file("scenario-drift.yaml"));
}

void expect_same_mission(const mission_result& a, const mission_result& b) {
  EXPECT_EQ(a.index, b.index);
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.duration, b.duration);  // bit for bit
  EXPECT_EQ(a.final_battery, b.final_battery);
  EXPECT_EQ(a.events, b.events);
  EXPECT_EQ(a.states, b.states);
  EXPECT_EQ(a.modelled, b.modelled);
  EXPECT_EQ(a.performance, b.performance);
  EXPECT_EQ(a.decisions, b.decisions);
}

}  // namespace

TEST(ScenarioChange, TheShippedDriftScenarioReadsAndChanges) {
  const scenario s = drift_scenario();
  const scenario plain = robot_scenario();
  ASSERT_TRUE(s.change.has_value());
  EXPECT_EQ(s.change->after_mission, 600u);
  const std::vector<std::pair<std::string, double>> scale = {{"enemy_rate", 3.0},
                                                             {"win_at_full", 0.6},
                                                             {"win_at_empty", 0.5},
                                                             {"gripper_fault_rate", 4.0}};
  EXPECT_EQ(s.change->scale, scale);
  EXPECT_EQ(s.enemy_rate, plain.enemy_rate);  // before the change: the shipped scenario
  EXPECT_EQ(s.gripper_fault_rate, plain.gripper_fault_rate);
  const scenario after = changed(s);
  EXPECT_FALSE(after.change.has_value());
  EXPECT_DOUBLE_EQ(after.enemy_rate, 3 * plain.enemy_rate);
  EXPECT_DOUBLE_EQ(after.gripper_fault_rate, 4 * plain.gripper_fault_rate);
  EXPECT_DOUBLE_EQ(after.win_at_full, 0.6 * plain.win_at_full);
  EXPECT_DOUBLE_EQ(after.win_at_empty, 0.5 * plain.win_at_empty);
  EXPECT_EQ(after.blue_unit_rate, plain.blue_unit_rate);
  EXPECT_EQ(after.supply_success, plain.supply_success);
  EXPECT_FALSE(changed(plain).change.has_value());  // no change: the scenario as it is
  EXPECT_EQ(changed(plain).enemy_rate, plain.enemy_rate);
  EXPECT_EQ(&at_mission(s, after, 599), &s);
  EXPECT_EQ(&at_mission(s, after, 600), &after);
}

TEST(ScenarioChange, LocatedErrors) {
  const std::string head = "musel-scenario: 1\nchange:\n";
  EXPECT_EQ(expect_parse_error(head + "  after_mission: 5\n  scale: {enemy_rte: 3}\n"),
            "s.yaml:4:11: unknown key 'enemy_rte' in 'change.scale' (did you mean "
            "'enemy_rate'?)");
  EXPECT_EQ(expect_parse_error(head + "  after_mision: 5\n"),
            "s.yaml:3:3: unknown key 'after_mision' in 'change' (did you mean 'after_mission'?)");
  EXPECT_EQ(expect_parse_error(head + "  after_mission: 0\n  scale: {enemy_rate: 3}\n"),
            "s.yaml:3:18: change.after_mission must be >= 1");
  EXPECT_EQ(expect_parse_error(head + "  after_mission: 5\n  scale: {enemy_rate: -1}\n"),
            "s.yaml:4:23: change.scale.enemy_rate must be a factor > 0");
  EXPECT_EQ(expect_parse_error(head + "  scale: {enemy_rate: 3}\n"),
            "s.yaml:3:3: change needs after_mission (the first mission of the changed world)");
  EXPECT_EQ(expect_parse_error(head + "  after_mission: 5\n"),
            "s.yaml:3:3: change needs scale (the factors, e.g. {enemy_rate: 3})");
  const std::string p =
      expect_parse_error(head + "  after_mission: 5\n  scale: {supply_success: 2}\n");
  EXPECT_NE(p.find("change.scale.supply_success: 0.9 x 2 = 1.8 is not a probability in [0, 1]"),
            std::string::npos)
      << p;
}

TEST(ScenarioChange, ValidateChecksAChangeMadeInCode) {
  scenario s = robot_scenario();
  s.change = scenario_change{.after_mission = 10, .scale = {{"enemy_rat", 2.0}}};
  EXPECT_EQ(message_of<model_error>([&] { validate(s); }),
            "scenario: change.scale: 'enemy_rat' is not a rate or probability of the scenario (did "
            "you mean 'enemy_rate'?)");
  s.change->scale = {{"enemy_rate", std::numeric_limits<double>::infinity()}};
  EXPECT_NE(message_of<model_error>([&] { validate(s); }).find("finite factor > 0"),
            std::string::npos);
  s.change->scale = {{"enemy_rate", 2.0}, {"enemy_rate", 3.0}};
  EXPECT_EQ(message_of<model_error>([&] { validate(s); }),
            "scenario: change.scale names 'enemy_rate' twice");
  s.change->scale = {{"win_at_full", 1.5}};
  EXPECT_NE(message_of<model_error>([&] { changed(s); }).find("is not a probability"),
            std::string::npos);
  EXPECT_THROW(simulator(s, robot_plant()), model_error);
  s.change->scale = {{"enemy_rate", 2.0}};
  s.change->after_mission = 0;
  EXPECT_NE(message_of<model_error>([&] { validate(s); }).find("after_mission must be >= 1"),
            std::string::npos);
  for (const std::string& name : scalable_scenario_fields()) {
    s.change = scenario_change{.after_mission = 1, .scale = {{name, 1.0}}};
    EXPECT_NO_THROW(validate(s)) << name;
  }
}

// Missions before the change are the unchanged scenario's, bit for bit; missions from it on are
// those of changed(scenario) (from the same model state). After the change the enemy is met
// about 3 times as often: the encounters are independent exponential clocks in searching time,
// so the expected number of finds of each kind is its rate times the expected searching time
// whatever the policy, and the ratio (enemies found)/(units found) is 0.04/0.09 as written and
// 0.12/0.09 after the change. With more than 2 000 finds of each kind on each side, each
// measured ratio has a relative standard deviation of about 2.5 % and their quotient about
// 3.5 % (less, for the common random numbers): the bounds (each ratio within 10 % of its
// expected value, the quotient in [2.5, 3.6]) are about 4 and more than 5 standard deviations
// away (and the run is seeded, so it is the same every time).
TEST(ScenarioChange, TheSimulatorSwitchesWorldsAtTheChange) {
  const automaton plant = robot_plant();
  const simulator drift(drift_scenario(), plant);
  const simulator plain(robot_scenario(), plant);
  const simulator after(changed(drift_scenario()), plant);
  EXPECT_EQ(&drift.world_at(599), &drift.world());
  EXPECT_DOUBLE_EQ(drift.world_at(600).enemy_rate, 3 * drift.world().enemy_rate);
  const std::size_t n = 3000, at = 600;
  uniform_policy p1, p2, p3;
  const run_result d = drift.run(p1, {.missions = n, .seed = 31});
  const run_result u = plain.run(p2, {.missions = n, .seed = 31});
  ASSERT_EQ(d.missions.size(), n);
  for (std::size_t i = 0; i < at; ++i) {
    SCOPED_TRACE(i);
    expect_same_mission(d.missions[i], u.missions[i]);
  }
  std::size_t differ = 0;
  for (std::size_t i = at; i < n; ++i) {
    state_id des = d.missions[i - 1].states.back();
    const mission_result m = after.run_mission(p3, i, 31, des);
    SCOPED_TRACE(i);
    expect_same_mission(d.missions[i], m);
    differ += d.missions[i].events != u.missions[i].events;
  }
  EXPECT_GT(differ, (n - at) / 2);

  const event_table& ev = drift.events();
  const event_id enemy = *ev.find("find_enemy"), blue = *ev.find("find_blue_unit"),
                 pink = *ev.find("find_pink_unit");
  struct finds {
    std::size_t enemies = 0, units = 0;
    double ratio() const { return static_cast<double>(enemies) / static_cast<double>(units); }
  };
  auto count = [&](const run_result& r, std::size_t from, std::size_t to) {
    finds f;
    for (std::size_t i = from; i < to; ++i)
      for (event_id e : r.missions[i].events) {
        f.enemies += e == enemy;
        f.units += e == blue || e == pink;
      }
    return f;
  };
  const finds before = count(u, 0, n);  // the scenario as written, all 3000 missions
  const finds later = count(d, at, n);  // the changed world, missions 600..2999
  const scenario& w = drift.world();
  const double expected_before = w.enemy_rate / (w.blue_unit_rate + w.pink_unit_rate);
  std::printf(
      "enemies/units found: %zu/%zu = %.4f as written (expected %.4f), %zu/%zu = %.4f "
      "after the change (expected %.4f); ratio %.3f (expected 3)\n",
      before.enemies, before.units, before.ratio(), expected_before, later.enemies, later.units,
      later.ratio(), 3 * expected_before, later.ratio() / before.ratio());
  EXPECT_GT(std::min({before.enemies, before.units, later.enemies, later.units}), 2000u);
  EXPECT_GE(later.ratio() / before.ratio(), 2.5);
  EXPECT_LE(later.ratio() / before.ratio(), 3.6);
  EXPECT_NEAR(before.ratio() / expected_before, 1.0, 0.1);
  EXPECT_NEAR(later.ratio() / (3 * expected_before), 1.0, 0.1);
}
