// PRISM export: the files are read back and solved here (value iteration on the parsed chain
// or decision process), and must give musel's μ and μ*.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/prism.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/synthesize.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

struct parsed {
  std::size_t states = 0, choices = 0, transitions = 0;
  // choices[s][c] = list of (target, probability); labels per choice
  std::vector<std::vector<std::vector<std::pair<std::size_t, double>>>> rows;
  std::vector<std::vector<std::string>> actions;
  std::vector<double> reward;
  std::map<std::string, std::vector<std::size_t>> labels;
};

parsed parse(const prism_model& m) {
  parsed p;
  std::istringstream tra(m.tra);
  std::string header;
  std::getline(tra, header);
  std::istringstream h(header);
  if (m.mdp)
    h >> p.states >> p.choices >> p.transitions;
  else
    h >> p.states >> p.transitions;
  p.rows.resize(p.states);
  p.actions.resize(p.states);
  std::string line;
  std::size_t lines = 0;
  while (std::getline(tra, line)) {
    std::istringstream l(line);
    std::size_t i, c = 0, j;
    double x;
    std::string action;
    if (m.mdp)
      l >> i >> c >> j >> x >> action;
    else
      l >> i >> j >> x;
    EXPECT_LT(i, p.states);
    EXPECT_LT(j, p.states);
    EXPECT_GT(x, 0.0);
    if (p.rows[i].size() <= c) {
      p.rows[i].resize(c + 1);
      p.actions[i].resize(c + 1);
    }
    p.rows[i][c].emplace_back(j, x);
    p.actions[i][c] = action;
    ++lines;
  }
  EXPECT_EQ(lines, p.transitions);
  p.reward.assign(p.states, 0.0);
  std::istringstream srew(m.srew);
  std::size_t n, nz;
  srew >> n >> nz;
  EXPECT_EQ(n, p.states);
  for (std::size_t k = 0; k < nz; ++k) {
    std::size_t i;
    double r;
    srew >> i >> r;
    p.reward[i] = r;
  }
  std::istringstream lab(m.lab);
  std::getline(lab, line);
  std::map<std::string, std::string> names;  // index -> name
  std::istringstream decl(line);
  std::string d;
  while (decl >> d) {
    auto eq = d.find('=');
    names[d.substr(0, eq)] = d.substr(eq + 2, d.size() - eq - 3);
  }
  while (std::getline(lab, line)) {
    std::istringstream l(line);
    std::string s;
    l >> s;
    std::size_t state = std::stoul(s.substr(0, s.size() - 1));
    std::string idx;
    while (l >> idx) p.labels[names.at(idx)].push_back(state);
  }
  return p;
}

// R=? [ F "sink" ] (or Rmax) by value iteration over the parsed model.
std::vector<double> expected_reward_to_sink(const parsed& p) {
  std::vector<double> v(p.states, 0.0);
  const std::size_t sink = p.labels.at("sink").at(0);
  for (int it = 0; it < 20000; ++it) {
    double delta = 0;
    for (std::size_t s = 0; s < p.states; ++s) {
      if (s == sink) continue;
      double best = -1e300;
      for (const auto& choice : p.rows[s]) {
        double q = p.reward[s];
        for (auto [t, x] : choice) q += x * v[t];
        best = std::max(best, q);
      }
      delta = std::max(delta, std::abs(best - v[s]));
      v[s] = best;
    }
    if (delta < 1e-14) break;
  }
  return v;
}

void expect_stochastic(const parsed& p) {
  for (const auto& state : p.rows)
    for (const auto& choice : state) {
      double sum = 0;
      for (auto [t, x] : choice) sum += x;
      EXPECT_NEAR(sum, 1.0, 1e-12);
    }
}

}  // namespace

TEST(Prism, ChainOfTheThreeStateMachine) {
  automaton g = example_plant("three-state-machine.yaml");
  prism_model m = to_prism_dtmc(g);
  EXPECT_FALSE(m.mdp);
  EXPECT_EQ(m.states, 4u);
  // Header: 4 states; 1 + 2 + 1 transitions plus θ edges of the three states and the sink loop.
  EXPECT_EQ(m.tra.substr(0, m.tra.find('\n')), "4 8");
  parsed p = parse(m);
  expect_stochastic(p);
  EXPECT_EQ(p.labels.at("init"), std::vector<std::size_t>{*g.find_state("idle")});
  EXPECT_EQ(p.labels.at("sink"), std::vector<std::size_t>{3});
  EXPECT_EQ(p.labels.at("bad"), std::vector<std::size_t>{*g.find_state("down")});
  auto v = expected_reward_to_sink(p);
  EXPECT_NEAR(v[*g.find_state("idle")], 15.0 / 77, 1e-12);
  EXPECT_NEAR(v[*g.find_state("busy")], -4.0 / 385, 1e-12);
  EXPECT_NEAR(v[*g.find_state("down")], -68.0 / 77, 1e-12);
}

TEST(Prism, LanguageFile) {
  automaton g = example_plant("three-state-machine.yaml");
  const std::string pm = to_prism_dtmc(g).language;
  EXPECT_NE(pm.find("dtmc\n"), std::string::npos);
  EXPECT_NE(pm.find("  s : [0..3] init 0;\n"), std::string::npos);
  EXPECT_NE(pm.find("  [] s=0 -> 0.5:(s'=1) + 0.5:(s'=3);\n"), std::string::npos);
  EXPECT_NE(pm.find("  [] s=3 -> 1:(s'=3);\n"), std::string::npos);
  EXPECT_NE(pm.find("  s=2 : -1;\n"), std::string::npos);
  EXPECT_NE(pm.find("label \"sink\" = s=3;"), std::string::npos);
  const std::string nm = to_prism_mdp(example_plant("counterexample.yaml")).language;
  EXPECT_NE(nm.find("mdp\n"), std::string::npos);
}

TEST(Prism, SplitRewardsRecombine) {
  automaton g = example_plant("three-state-machine.yaml");
  prism_model m = to_prism_dtmc(g);
  prism_model pos = m, neg = m;
  pos.srew = m.srew_positive;
  neg.srew = m.srew_negative;
  auto vp = expected_reward_to_sink(parse(pos));
  auto vn = expected_reward_to_sink(parse(neg));
  EXPECT_NEAR(vp[0] - vn[0], 15.0 / 77, 1e-12);
}

TEST(Prism, ClosedLoopChainGivesItsMeasure) {
  automaton g = example_plant("counterexample.yaml");
  for (convention c : {convention::redistribute, convention::selfloop}) {
    synthesis_options o;
    o.rule = synthesis_rule::paper;
    o.conv = c;
    auto r = synthesize(g, o);
    auto v = expected_reward_to_sink(parse(to_prism_dtmc(apply(g, r.policy, c).loop)));
    for (state_id s = 0; s < g.num_states(); ++s) EXPECT_NEAR(v[s], r.mu[s], 1e-12);
  }
}

TEST(Prism, DecisionProcessOfTheCounterexample) {
  automaton g = example_plant("counterexample.yaml");
  const state_id q0 = *g.find_state("q0");
  prism_mdp_options o;
  prism_model m = to_prism_mdp(g, o);
  EXPECT_TRUE(m.mdp);
  parsed p = parse(m);
  expect_stochastic(p);
  ASSERT_EQ(p.rows[q0].size(), 4u);  // {}, {a}, {b}, {a, b}: u keeps q0 alive
  EXPECT_EQ(p.actions[q0][3], "e_a_b");
  EXPECT_EQ(p.actions[*g.find_state("q1")][0], "all");
  // χ is signed: the rewards are shifted by c·(1 − T(q)) to be non-negative, and the value is
  // μ + c.
  EXPECT_GT(m.reward_shift, 0.0);
  EXPECT_NEAR(expected_reward_to_sink(p)[q0] - m.reward_shift, -2.0 / 11, 1e-12);
  o.single = true;
  const prism_model ms = to_prism_mdp(g, o);
  parsed single = parse(ms);
  ASSERT_EQ(single.rows[q0].size(), 2u);
  EXPECT_NEAR(expected_reward_to_sink(single)[q0] - ms.reward_shift, -9.0 / 22, 1e-12);
  o.single = false;
  o.max_choices = 2;
  EXPECT_THROW(to_prism_mdp(g, o), model_error);
}

TEST(Prism, DecisionProcessMatchesSynthesisOnRandomPlants) {
  for (std::uint64_t seed = 1; seed <= 40; ++seed)
    for (convention c : {convention::redistribute, convention::selfloop}) {
      automaton g = random_plant(3 + seed % 4, 4, 3, 0.6, seed);
      prism_mdp_options o;
      o.conv = c;
      const prism_model m = to_prism_mdp(g, o);
      const parsed p = parse(m);
      // Every reward is non-negative (PRISM refuses others), and the least shift that does it.
      const auto totals = total_costs(g);
      double least = 0.0;
      for (state_id s = 0; s < g.num_states(); ++s) {
        EXPECT_GE(p.reward[s], 0.0) << "seed " << seed;
        least = std::max(least, -g.chi(s) / (1.0 - totals[s]));
      }
      EXPECT_EQ(m.reward_shift, least) << "seed " << seed;
      auto v = expected_reward_to_sink(p);
      synthesis_options so;
      so.conv = c;
      auto r = synthesize(g, so);
      for (state_id s = 0; s < g.num_states(); ++s)
        EXPECT_NEAR(v[s] - m.reward_shift, r.mu[s], 1e-10)
            << "seed " << seed << " " << to_string(c);
    }
}

TEST(Prism, TheRewardsStaySignedWhereAChoiceLosesItsStatesMass) {
  // q0 (χ −0.5) has only the controllable a: with allow_deadlock the choice that disables it
  // ends the run there with probability 1 under redistribute, not 1 − T(q0), and c·(1 − T)
  // would no longer add c to its value: no shift, and the reason. Under selfloop the disabled
  // mass stays a self-loop and the shift is exact.
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a", true), u = events->add("u", false);
  automaton_builder b(events, "deadlock");
  const state_id q0 = b.add_state("q0", -0.5), q1 = b.add_state("q1", 1.0);
  b.set_initial(q0);
  b.add_transition(q0, a, q1, 0.5);
  b.add_transition(q1, u, q0, 0.5);
  const automaton g = std::move(b).build();
  prism_mdp_options o;
  o.allow_deadlock = true;
  const prism_model signed_rewards = to_prism_mdp(g, o);
  EXPECT_EQ(signed_rewards.reward_shift, 0.0);
  EXPECT_EQ(signed_rewards.unshifted_because.rfind("state 'q0' has a choice", 0), 0u);
  EXPECT_NEAR(expected_reward_to_sink(parse(signed_rewards))[q0],
              synthesize(g, {.allow_deadlock = true}).mu[q0], 1e-10);
  o.conv = convention::selfloop;
  const prism_model m = to_prism_mdp(g, o);
  EXPECT_DOUBLE_EQ(m.reward_shift, 1.0);  // −χ(q0)/(1 − T(q0)) = 0.5/0.5
  synthesis_options so;
  so.conv = convention::selfloop;
  so.allow_deadlock = true;
  const auto r = synthesize(g, so);
  const auto v = expected_reward_to_sink(parse(m));
  EXPECT_NEAR(v[q0] - m.reward_shift, r.mu[q0], 1e-10);
  EXPECT_NEAR(v[q1] - m.reward_shift, r.mu[q1], 1e-10);
}

TEST(Prism, WritesTheFiles) {
  automaton g = example_plant("three-state-machine.yaml");
  const auto dir = scratch_dir();
  auto written = write_prism(to_prism_dtmc(g), dir / "machine", true);
  ASSERT_EQ(written.size(), 6u);
  EXPECT_EQ(written[0].filename(), "machine.tra");
  EXPECT_EQ(written[3].filename(), "machine.pm");
  EXPECT_EQ(written[4].filename(), "machine.pos.srew");
  std::ifstream in(dir / "machine.lab");
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "0=\"init\" 1=\"sink\" 2=\"good\" 3=\"bad\"");
}

// The streamed export writes the same bytes as the texts of to_prism_* (which match the
// exporter that built every file as one string, checked by hand when it was replaced).
TEST(Prism, StreamedFilesAreTheTexts) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "musel-prism-stream";
  std::filesystem::create_directories(dir);
  auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  automaton g = random_chain(300, 4, 0.5, 0.99, 0.5, 9);
  for (state_id s = 0; s < g.num_states(); s += 4) g.set_chi(s, -0.75);
  const prism_model chain = to_prism_dtmc(g);
  std::vector<std::filesystem::path> written;
  const prism_model c = write_prism_dtmc(g, dir / "c", true, &written);
  ASSERT_EQ(written.size(), 6u);
  EXPECT_EQ(slurp(dir / "c.tra"), chain.tra);
  EXPECT_EQ(slurp(dir / "c.lab"), chain.lab);
  EXPECT_EQ(slurp(dir / "c.srew"), chain.srew);
  EXPECT_EQ(slurp(dir / "c.pos.srew"), chain.srew_positive);
  EXPECT_EQ(slurp(dir / "c.neg.srew"), chain.srew_negative);
  EXPECT_EQ(slurp(dir / "c.pm"), chain.language);
  EXPECT_EQ(c.transitions, chain.transitions);
  EXPECT_TRUE(c.tra.empty());
  const prism_model mdp = to_prism_mdp(g, {});
  const prism_model d = write_prism_mdp(g, {}, dir / "d");
  EXPECT_EQ(slurp(dir / "d.tra"), mdp.tra);
  EXPECT_EQ(slurp(dir / "d.srew"), mdp.srew);
  EXPECT_EQ(slurp(dir / "d.nm"), mdp.language);
  EXPECT_GT(d.reward_shift, 0.0);
  EXPECT_EQ(d.reward_shift, mdp.reward_shift);
  EXPECT_EQ(d.choices, mdp.choices);
  // Too many choices: nothing is written.
  prism_mdp_options few;
  few.max_choices = 1;
  EXPECT_THROW(write_prism_mdp(g, few, dir / "e"), model_error);
  EXPECT_FALSE(std::filesystem::exists(dir / "e.tra"));
  std::filesystem::remove_all(dir);
}
