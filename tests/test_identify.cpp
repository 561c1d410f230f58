// Identification of event costs from traces (docs/theory.md §5): the estimator, the Hoeffding
// bound, unmodelled events, unvisited states, the history, and the trace format.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/traces.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/measure/measure.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

TEST(Hoeffding, BoundAndSampleSize) {
  // docs/theory.md §5: ε = 0.02 at α = 0.05 needs 4612 visits.
  EXPECT_EQ(hoeffding_visits(0.02, 0.05), 4612u);
  EXPECT_LE(hoeffding_epsilon(4612, 0.05), 0.02);
  EXPECT_GT(hoeffding_epsilon(4611, 0.05), 0.02);
  EXPECT_NEAR(hoeffding_epsilon(100, 0.05), std::sqrt(std::log(40.0) / 200.0), 1e-15);
  EXPECT_TRUE(std::isinf(hoeffding_epsilon(0, 0.05)));
  EXPECT_THROW(hoeffding_epsilon(10, 0.0), model_error);
  EXPECT_THROW(hoeffding_epsilon(10, 1.0), model_error);
  EXPECT_THROW(hoeffding_visits(0.0, 0.05), model_error);
}

TEST(Traces, FormatLinesCommentsBlanks) {
  const auto t =
      parse_traces("# header\nstart_mission  search\t\n\n  # only a comment\nx y # z\n", "t.txt");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].events, (std::vector<std::string>{"start_mission", "search"}));
  EXPECT_EQ(t[0].line, 2);
  EXPECT_EQ(t[1].events, (std::vector<std::string>{"x", "y"}));
  EXPECT_EQ(t[1].line, 5);
  EXPECT_EQ(parse_traces(to_trace_text(t), "u").size(), 2u);
  EXPECT_EQ(to_trace_text(t), "start_mission search\nx y\n");
  try {
    parse_traces(std::string("a b\nc\0d\n", 8), "bin.txt");
    ADD_FAILURE() << "no parse_error";
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().str(), "bin.txt:2:2: a NUL byte: this is not a trace file");
  }
}

// Sampling from a known Π̃ with the probabilistic reading of the measure: every estimate is
// within its Hoeffding accuracy, simultaneously for all entries at confidence 1 − α (a
// Bonferroni split of α over the entries), with a fixed seed.
void expect_within_hoeffding(const automaton& g, std::size_t walks, std::uint64_t seed) {
  const auto traces = sample_walks(g, walks, seed);
  identify_options o;
  o.theta = 0.0;
  o.restart_each_line = true;
  const identification id = identify(g, traces, o);
  EXPECT_TRUE(id.unmodelled.empty());
  std::size_t entries = g.num_transitions() + g.num_states();  // the exits estimate θ(q)
  const double alpha = 0.01 / static_cast<double>(entries);
  std::size_t checked = 0;
  double worst_ratio = 0.0;
  const auto totals = total_costs(g);
  for (state_id q = 0; q < g.num_states(); ++q) {
    if (id.visits[q] == 0) continue;
    const double eps = hoeffding_epsilon(id.visits[q], alpha);
    double estimated_total = 0.0;
    for (std::size_t t = g.offsets()[q]; t < g.offsets()[q + 1]; ++t) {
      const double err = std::abs(id.plant.costs()[t] - g.costs()[t]);
      EXPECT_LE(err, eps) << g.state_name(q) << " " << id.visits[q] << " visits";
      worst_ratio = std::max(worst_ratio, err / eps);
      estimated_total += id.plant.costs()[t];
      ++checked;
    }
    EXPECT_LE(std::abs((1.0 - estimated_total) - (1.0 - totals[q])), eps) << g.state_name(q);
  }
  EXPECT_GT(checked, 0u);
  ::testing::Test::RecordProperty("worst_error_over_bound", std::to_string(worst_ratio));
}

TEST(Identify, ThreeStateMachineWithinTheHoeffdingBound) {
  const automaton g = example_plant("three-state-machine.yaml");
  ASSERT_TRUE(g.has_costs());
  expect_within_hoeffding(g, 3000, 17);
}

TEST(Identify, RobotPlantWithinTheHoeffdingBound) {
  automaton g = robot_plant();
  // Known costs: at each state, unequal shares of 0.97 (θ = 0.03), heavier on later events.
  std::vector<double> c(g.num_transitions());
  for (state_id q = 0; q < g.num_states(); ++q) {
    const std::size_t k = g.offsets()[q + 1] - g.offsets()[q];
    double w = 0.0;
    for (std::size_t i = 1; i <= k; ++i) w += static_cast<double>(i);
    for (std::size_t i = 0; i < k; ++i)
      c[g.offsets()[q] + i] = 0.97 * static_cast<double>(i + 1) / w;
  }
  g.set_costs(c);
  validate_costs(g);
  expect_within_hoeffding(g, 2000, 23);
}

TEST(Identify, TheErrorShrinksWithMoreVisits) {
  const automaton g = example_plant("three-state-machine.yaml");
  identify_options o;
  o.theta = 0.0;
  o.restart_each_line = true;
  auto worst = [&](std::size_t walks) {
    const identification id = identify(g, sample_walks(g, walks, 5), o);
    double w = 0.0;
    for (std::size_t t = 0; t < g.num_transitions(); ++t)
      w = std::max(w, std::abs(id.plant.costs()[t] - g.costs()[t]));
    return w;
  };
  EXPECT_LT(worst(20000), worst(200));
}

TEST(Identify, RecursiveEstimateIsTheFrequencyWithResidue) {
  const automaton g = example_plant("three-state-machine.yaml");
  const auto traces = sample_walks(g, 500, 3);
  identify_options o;
  o.theta = 0.05;
  o.restart_each_line = true;
  const identification id = identify(g, traces, o);
  for (state_id q = 0; q < g.num_states(); ++q) {
    ASSERT_GT(id.visits[q], 0u);
    for (std::size_t t = g.offsets()[q]; t < g.offsets()[q + 1]; ++t) {
      const double batch =
          0.95 * static_cast<double>(id.counts[t]) / static_cast<double>(id.visits[q]);
      EXPECT_NEAR(id.plant.costs()[t], batch, 1e-12);
    }
  }
}

TEST(Identify, AnAccuracyAboveOneIsShownAsNone) {
  // sqrt(ln(2/0.05)/(2n)): 1.3581 at one visit says nothing about a probability; at 500
  // visits of every state the bound is 0.0607.
  const automaton g = example_plant("three-state-machine.yaml");
  identify_options o;
  o.restart_each_line = true;
  const identification one = identify(g, sample_walks(g, 1, 3), o);
  ASSERT_EQ(one.min_visits(), 1u);
  EXPECT_EQ(accuracy_phrase(one),
            "no Hoeffding accuracy at confidence 0.95: too few visits, the bound at 1 is 1.3581");
  const identification many = identify(g, sample_walks(g, 2000, 3), o);
  const std::size_t n = many.min_visits();
  ASSERT_GE(n, 100u);
  EXPECT_EQ(accuracy_phrase(many),
            fmt::format("Hoeffding accuracy {:.4f} at confidence 0.95",
                        std::sqrt(std::log(2.0 / 0.05) / (2.0 * static_cast<double>(n)))));
}

TEST(Identify, UnmodelledEventsAreReportedAndRaiseTheta) {
  const automaton g = example_plant("three-state-machine.yaml");
  // idle -a-> busy -b-> idle; "f" at idle is not allowed there; "zap" is no event at all.
  const auto traces = parse_traces("a b f a\na zap b\n", "t.txt");
  identify_options o;
  o.theta = 0.1;
  const identification id = identify(g, traces, o);
  ASSERT_EQ(id.unmodelled.size(), 2u);
  const state_id idle = *g.find_state("idle");
  const state_id busy = *g.find_state("busy");
  bool saw_f = false, saw_zap = false;
  for (const auto& u : id.unmodelled) {
    if (u.event == "f") {
      saw_f = true;
      EXPECT_EQ(u.state, idle);
      EXPECT_EQ(u.count, 1u);
      EXPECT_TRUE(u.in_alphabet);
      EXPECT_EQ(u.first_line, 1);
    }
    if (u.event == "zap") {
      saw_zap = true;
      EXPECT_EQ(u.state, busy);
      EXPECT_FALSE(u.in_alphabet);
      EXPECT_EQ(u.first_line, 2);
    }
  }
  EXPECT_TRUE(saw_f && saw_zap);
  // idle: visited 4 times (a, f, a, and a again on line 2): a 3 times, f unmodelled once.
  EXPECT_EQ(id.visits[idle], 4u);
  EXPECT_EQ(id.others[idle], 1u);
  const std::size_t a = g.find_transition(idle, *g.events().find("a"));
  EXPECT_NEAR(id.plant.costs()[a], 0.9 * 3.0 / 4.0, 1e-12);
  // busy: b twice, zap once.
  const auto totals = total_costs(id.plant);
  EXPECT_NEAR(1.0 - totals[busy], 1.0 - 0.9 * 2.0 / 3.0, 1e-12);
  EXPECT_EQ(id.events, 7u);
}

TEST(Identify, UnvisitedStatesGetTheDocumentedFallback) {
  const automaton g = example_plant("three-state-machine.yaml");
  const auto traces = parse_traces("a b a b\n", "t.txt");  // never reaches "down"
  identify_options o;
  o.theta = 0.02;
  identification id = identify(g, traces, o);
  const state_id down = *g.find_state("down");
  ASSERT_EQ(id.unvisited, std::vector<state_id>{down});
  const std::size_t r = g.find_transition(down, *g.events().find("r"));
  EXPECT_DOUBLE_EQ(id.plant.costs()[r], 0.98);  // uniform: (1 − θ)/1
  EXPECT_EQ(id.unobserved, 1u);                 // busy -f-> down was never seen
  o.fallback = unvisited_fallback::zero;
  id = identify(g, traces, o);
  EXPECT_DOUBLE_EQ(id.plant.costs()[r], 0.0);
  EXPECT_EQ(parse_unvisited_fallback("zero"), unvisited_fallback::zero);
  EXPECT_THROW(parse_unvisited_fallback("flat"), model_error);
}

TEST(Identify, StateCarriesOverLinesAndRestartsWhenItMust) {
  const automaton g = example_plant("three-state-machine.yaml");
  // Line 1 ends in busy; line 2 starts with b, which busy allows: carried over.
  // Line 3 starts with a at idle... line 2 ended in idle, fine. Line 4 starts with a after
  // line 3 ended in busy, which cannot take a while the initial state can: a restart.
  const auto traces = parse_traces("a\nb\na\na b\n", "t.txt");
  const identification id = identify(g, traces, {});
  EXPECT_EQ(id.resyncs, 1u);
  EXPECT_TRUE(id.unmodelled.empty());
  identify_options each;
  each.restart_each_line = true;
  const identification id2 = identify(g, traces, each);
  EXPECT_EQ(id2.resyncs, 0u);
  ASSERT_EQ(id2.unmodelled.size(), 1u);  // line 2: b at idle
  EXPECT_EQ(id2.unmodelled.front().event, "b");
}

TEST(Identify, HistoryOfTrackedEntries) {
  const automaton g = example_plant("three-state-machine.yaml");
  identify_options o;
  o.theta = 0.0;
  o.restart_each_line = true;
  o.track = {{"busy", "b"}, {"idle", "a"}};
  const identification id = identify(g, sample_walks(g, 5000, 8), o);
  ASSERT_EQ(id.history.size(), 2u);
  for (const auto& h : id.history) {
    ASSERT_FALSE(h.visits.empty());
    EXPECT_EQ(h.visits.back(), id.visits[h.state]);
    EXPECT_DOUBLE_EQ(h.estimate.back(), id.plant.costs()[h.transition]);
    for (std::size_t i = 1; i < h.visits.size(); ++i) {
      EXPECT_LT(h.visits[i - 1], h.visits[i]);
      EXPECT_LE(h.step[i - 1], h.step[i]);
    }
    // Every one of the first 100 visits, then about 1 % apart: a few hundred samples.
    EXPECT_GE(h.visits.size(), 100u);
    EXPECT_LT(h.visits.size(), 600u);
  }
  const std::string csv = history_csv(id);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "state,event,visits,step,estimate");
  o.track = {{"bussy", "b"}};
  try {
    identify(g, {}, o);
    ADD_FAILURE() << "no model_error";
  } catch (const model_error& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'busy'"), std::string::npos) << e.what();
  }
  o.track = {{"busy", "a"}};
  EXPECT_THROW(identify(g, {}, o), model_error);
}

TEST(Identify, AutomaticTrackingPicksBusyEntriesAtStatesWithAChoice) {
  const automaton g = example_plant("three-state-machine.yaml");
  identify_options o;
  o.restart_each_line = true;
  const identification id = identify(g, sample_walks(g, 200, 2), o);
  ASSERT_FALSE(id.history.empty());
  for (const auto& h : id.history) EXPECT_EQ(g.state_name(h.state), "busy");  // two events
}

TEST(Identify, CostsCsvRoundTrip) {
  const automaton g = example_plant("three-state-machine.yaml");
  const identification id = identify(g, sample_walks(g, 300, 4), {.theta = 0.01});
  const std::string csv = to_costs_csv(id.plant);
  automaton back = g;
  apply_costs(back, parse_costs_csv(csv, "c.csv"));
  for (std::size_t t = 0; t < g.num_transitions(); ++t)
    EXPECT_DOUBLE_EQ(back.costs()[t], id.plant.costs()[t]);
  automaton bare = robot_plant();
  EXPECT_THROW(to_costs_csv(bare), model_error);
}

TEST(Identify, RejectsBadOptions) {
  const automaton g = example_plant("three-state-machine.yaml");
  EXPECT_THROW(identify(g, {}, {.theta = 1.0}), model_error);
  EXPECT_THROW(identify(g, {}, {.theta = -0.1}), model_error);
  EXPECT_THROW(identify(g, {}, {.theta = 0.01, .alpha = 0.0}), model_error);
}

}  // namespace

TEST(TraceFile, WrittenAsMissionsFinishAndWholeAtTheEnd) {
  const auto dir = fixtures::scratch_dir();
  const auto file = dir / "run.txt";
  const auto partial = dir / "run.txt.partial";
  {
    trace_file_writer w(file, "# robot 7, missions 0..9 asked for\n");
    w.add(mission_trace{{"start_mission", "search"}, 0});
    w.flush();
    EXPECT_FALSE(std::filesystem::exists(file));  // never a half-written FILE
    EXPECT_EQ(fixtures::read_file(partial),
              "# robot 7, missions 0..9 asked for\nstart_mission search\n");
    w.add(mission_trace{{"start_mission", "return_to_base"}, 0}, "mission 1 was cut short");
    EXPECT_EQ(w.missions(), 2u);
    w.finish("# robot 7, missions 0..1 (2 of the 10 asked for)\n");
  }
  EXPECT_FALSE(std::filesystem::exists(partial));
  EXPECT_EQ(fixtures::read_file(file),
            "# robot 7, missions 0..1 (2 of the 10 asked for)\nstart_mission search\n"
            "# mission 1 was cut short\nstart_mission return_to_base\n");
  const auto back = read_traces(file);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].events, (std::vector<std::string>{"start_mission", "return_to_base"}));
  EXPECT_EQ(back[1].line, 4);

  // A run that throws before finish(): FILE.partial keeps every mission, and says it stopped.
  const auto cut = dir / "cut.txt";
  try {
    trace_file_writer w(cut, "# robot 8\n");
    w.add(mission_trace{{"start_mission"}, 0});
    throw std::runtime_error("the DCM is gone");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(std::filesystem::exists(cut));
  EXPECT_EQ(fixtures::read_file(dir / "cut.txt.partial"),
            "# robot 8\nstart_mission\n# interrupted: 1 mission above; the run stopped before "
            "its end\n");
  EXPECT_THROW(trace_file_writer(dir / "no-such-dir" / "t.txt", ""), std::runtime_error);

  trace_file_writer none(std::nullopt, "# nothing\n");  // no file: writes nothing, never fails
  none.add(mission_trace{{"search"}, 0});
  none.finish();
}
