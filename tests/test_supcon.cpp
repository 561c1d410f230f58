#include <fmt/format.h>
#include <gtest/gtest.h>

#include <map>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "musel/compose/compose.hpp"
#include "musel/compose/reachability.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/supcon/supcon.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

using edge = std::tuple<std::string, std::string, std::string>;

// A small automaton from names: the first state is initial; `marked` lists the marked states.
automaton make(const std::shared_ptr<event_table>& t, const std::string& name,
               const std::vector<std::string>& states, const std::set<std::string>& marked,
               const std::vector<edge>& edges, const std::vector<std::string>& also = {}) {
  automaton_builder b(t, name);
  for (const auto& e : also) b.add_to_alphabet(*t->find(e));
  std::map<std::string, state_id> id;
  for (const auto& s : states) {
    id[s] = b.add_state(s);
    b.set_marked(id[s], marked.count(s) != 0);
  }
  for (const auto& [from, event, to] : edges)
    b.add_transition(id.at(from), *t->find(event), id.at(to));
  b.set_initial(0);
  return std::move(b).build();
}

// ---------------------------------------------------------------------------------------
// Wonham's small factory (Wonham & Cai 2019, the Small Factory example; TCT events 10–13, 20–23
// named here). MACHi: idle --alpha_i (c)--> working --beta_i (u)--> idle, working --lambda_i (u,
// breakdown)--> down --mu_i (c, repair)--> idle; idle marked. The spec is BUFSPEC (a buffer of
// one: beta1 fills it, alpha2 empties it, so neither overflow nor underflow) met with BRSPEC
// (repair priority: once machine 2 is down, mu1 is disabled until mu2).
struct small_factory {
  std::shared_ptr<event_table> t = std::make_shared<event_table>();
  automaton m1, m2, buf, br;
  small_factory() {
    for (int i = 1; i <= 2; ++i) {
      t->add(fmt::format("alpha{}", i), true);
      t->add(fmt::format("beta{}", i), false);
      t->add(fmt::format("lambda{}", i), false);
      t->add(fmt::format("mu{}", i), true);
    }
    auto machine = [&](int i) {
      auto e = [i](const char* base) { return fmt::format("{}{}", base, i); };
      return make(t, fmt::format("M{}", i), {"idle", "working", "down"}, {"idle"},
                  {{"idle", e("alpha"), "working"},
                   {"working", e("beta"), "idle"},
                   {"working", e("lambda"), "down"},
                   {"down", e("mu"), "idle"}});
    };
    m1 = machine(1);
    m2 = machine(2);
    buf = make(t, "BUF", {"empty", "full"}, {"empty"},
               {{"empty", "beta1", "full"}, {"full", "alpha2", "empty"}});
    br = make(t, "BR", {"ok", "m2down"}, {"ok"},
              {{"ok", "lambda2", "m2down"}, {"m2down", "mu2", "ok"}, {"ok", "mu1", "ok"}});
  }
};

// The transfer line (Wonham & Cai 2019, the Transfer Line example; TCT convention: odd events
// controllable, even ones uncontrollable). M1: 1 start, 2 finish (into B1); M2: 3 start (from B1),
// 4 finish (into B2); TU: 5 start test (from B2), 60 reject (back into B1), 80 accept (the part
// leaves). B1 has capacity 3 and is filled by 2 and 60 and emptied by 3; B2 has capacity 1, filled
// by 4 and emptied by 5. Idle machines and empty buffers are marked.
struct transfer_line {
  std::shared_ptr<event_table> t = std::make_shared<event_table>();
  automaton m1, m2, tu, b1, b2;
  transfer_line() {
    for (const char* e : {"1", "3", "5"}) t->add(e, true);
    for (const char* e : {"2", "4", "60", "80"}) t->add(e, false);
    m1 = make(t, "M1", {"idle", "busy"}, {"idle"}, {{"idle", "1", "busy"}, {"busy", "2", "idle"}});
    m2 = make(t, "M2", {"idle", "busy"}, {"idle"}, {{"idle", "3", "busy"}, {"busy", "4", "idle"}});
    tu = make(t, "TU", {"idle", "testing"}, {"idle"},
              {{"idle", "5", "testing"}, {"testing", "60", "idle"}, {"testing", "80", "idle"}});
    std::vector<edge> e1;
    for (int k = 0; k < 3; ++k) {
      const std::string here = fmt::format("b{}", k), up = fmt::format("b{}", k + 1);
      e1.push_back({here, "2", up});
      e1.push_back({here, "60", up});
      e1.push_back({up, "3", here});
    }
    b1 = make(t, "B1", {"b0", "b1", "b2", "b3"}, {"b0"}, e1);
    b2 = make(t, "B2", {"b0", "b1"}, {"b0"}, {{"b0", "4", "b1"}, {"b1", "5", "b0"}});
  }
};

// Checks that s is a trim, controllable sub-automaton of plant × spec.
void check_supervisor(const automaton& plant, const automaton& spec, const supcon_result& s) {
  const automaton& g = s.supervisor;
  ASSERT_EQ(s.plant_state.size(), g.num_states());
  ASSERT_EQ(s.spec_state.size(), g.num_states());
  std::set<std::pair<state_id, state_id>> pairs;
  for (state_id x = 0; x < g.num_states(); ++x) {
    const state_id p = s.plant_state[x], k = s.spec_state[x];
    EXPECT_TRUE(pairs.insert({p, k}).second);
    EXPECT_EQ(g.marked(x), plant.marked(p) && spec.marked(k));
    EXPECT_DOUBLE_EQ(g.chi(x), plant.chi(p));
    for (const auto& t : plant.out(p)) {
      const state_id y = g.next(x, t.event);
      if (y != no_state) {
        EXPECT_EQ(s.plant_state[y], t.target);
      } else {
        EXPECT_TRUE(plant.events().controllable(t.event))
            << "uncontrollable " << plant.events().name(t.event) << " disabled";
      }
    }
    for (const auto& t : g.out(x)) EXPECT_NE(plant.next(p, t.event), no_state);
  }
  if (g.num_states() > 0) {
    EXPECT_EQ(g.initial(), 0u);
    EXPECT_EQ(s.plant_state[0], plant.initial());
    EXPECT_EQ(s.spec_state[0], spec.initial());
    restriction t = trim(g);
    EXPECT_EQ(t.result.num_states(), g.num_states());
    EXPECT_EQ(t.result.num_transitions(), g.num_transitions());
  }
}

// The reference fixpoint, written plainly: every (plant, spec) pair, full passes until
// nothing changes, then the accessible part. Returns the surviving pairs and their edges.
std::map<std::pair<state_id, state_id>, std::map<event_id, std::pair<state_id, state_id>>>
naive_supcon(const automaton& plant, const automaton& spec) {
  using pair_t = std::pair<state_id, state_id>;
  auto spec_event = [&](event_id e) -> std::optional<event_id> {
    auto s = spec.events().find(plant.events().name(e));
    if (s && spec.in_alphabet(*s)) return s;
    return std::nullopt;
  };
  auto step = [&](pair_t x, event_id e, state_id p2) -> std::optional<pair_t> {
    auto se = spec_event(e);
    if (!se) return pair_t{p2, x.second};
    state_id k2 = spec.next(x.second, *se);
    if (k2 == no_state) return std::nullopt;
    return pair_t{p2, k2};
  };
  std::set<pair_t> good;
  for (state_id p = 0; p < plant.num_states(); ++p)
    for (state_id k = 0; k < spec.num_states(); ++k) good.insert({p, k});
  for (bool changed = true; changed;) {
    changed = false;
    for (auto it = good.begin(); it != good.end();) {
      bool bad = false;
      for (const auto& t : plant.out(it->first)) {
        if (plant.events().controllable(t.event)) continue;
        auto y = step(*it, t.event, t.target);
        if (!y || !good.count(*y)) bad = true;
      }
      if (bad) {
        it = good.erase(it);
        changed = true;
      } else {
        ++it;
      }
    }
    std::set<pair_t> co;
    for (const auto& x : good)
      if (plant.marked(x.first) && spec.marked(x.second)) co.insert(x);
    for (bool grew = true; grew;) {
      grew = false;
      for (const auto& x : good) {
        if (co.count(x)) continue;
        for (const auto& t : plant.out(x.first)) {
          auto y = step(x, t.event, t.target);
          if (y && co.count(*y)) {
            co.insert(x);
            grew = true;
            break;
          }
        }
      }
    }
    if (co.size() != good.size()) {
      good = co;
      changed = true;
    }
  }
  std::map<pair_t, std::map<event_id, pair_t>> out;
  if (plant.initial() == no_state || spec.initial() == no_state) return out;
  pair_t init{plant.initial(), spec.initial()};
  if (!good.count(init)) return out;
  std::vector<pair_t> queue{init};
  out[init];
  while (!queue.empty()) {
    pair_t x = queue.back();
    queue.pop_back();
    for (const auto& t : plant.out(x.first)) {
      auto y = step(x, t.event, t.target);
      if (!y || !good.count(*y)) continue;
      out[x][t.event] = *y;
      if (!out.count(*y)) {
        out[*y];
        queue.push_back(*y);
      }
    }
  }
  return out;
}

}  // namespace

TEST(Supcon, SmallFactoryPublishedSizes) {
  small_factory f;
  composition plant = compose({&f.m1, &f.m2});
  EXPECT_EQ(plant.plant.num_states(), 9u);
  EXPECT_EQ(plant.plant.num_transitions(), 24u);
  composition spec = compose({&f.buf, &f.br});
  EXPECT_EQ(spec.plant.num_states(), 4u);
  supcon_result s = supcon(plant.plant, spec.plant);
  EXPECT_EQ(s.supervisor.num_states(), 12u);
  EXPECT_EQ(s.supervisor.num_transitions(), 24u);
  EXPECT_EQ(s.supervisor.state_name(0), "idle|idle|empty|ok");
  EXPECT_EQ(s.supervisor.events_ptr(), plant.plant.events_ptr());
  check_supervisor(plant.plant, spec.plant, s);
  // Machine 1 may not start while the buffer is full: alpha1 is disabled in (idle,idle,full).
  auto full = s.supervisor.find_state("idle|idle|full|ok");
  ASSERT_TRUE(full.has_value());
  EXPECT_EQ(s.supervisor.next(*full, *f.t->find("alpha1")), no_state);
  EXPECT_NE(s.supervisor.next(*full, *f.t->find("alpha2")), no_state);
}

TEST(Supcon, TransferLinePublishedSizes) {
  transfer_line l;
  composition plant = compose({&l.m1, &l.m2, &l.tu});
  EXPECT_EQ(plant.plant.num_states(), 8u);
  EXPECT_EQ(plant.plant.num_transitions(), 28u);
  composition spec = compose({&l.b1, &l.b2});
  EXPECT_EQ(spec.plant.num_states(), 8u);
  supcon_result s = supcon(plant.plant, spec.plant);
  EXPECT_EQ(s.supervisor.num_states(), 28u);
  EXPECT_EQ(s.supervisor.num_transitions(), 65u);
  check_supervisor(plant.plant, spec.plant, s);
}

TEST(Supcon, ShippedWonhamExamplesGiveThePublishedSizes) {
  // examples/wonham/ holds the same models as the two tests above, in musel's YAML format.
  struct example {
    const char* plant;
    const char* spec;
    std::size_t plant_states, plant_transitions, sup_states, sup_transitions;
  };
  for (const example& e : {example{"small-factory", "small-factory-spec", 9, 24, 12, 24},
                           example{"transfer-line", "transfer-line-spec", 8, 28, 28, 65}}) {
    SCOPED_TRACE(e.plant);
    automaton plant = example_plant(std::string("wonham/") + e.plant + ".yaml");
    automaton spec = example_plant(std::string("wonham/") + e.spec + ".yaml");
    EXPECT_EQ(plant.num_states(), e.plant_states);
    EXPECT_EQ(plant.num_transitions(), e.plant_transitions);
    supcon_result s = supcon(plant, spec);
    EXPECT_EQ(s.supervisor.num_states(), e.sup_states);
    EXPECT_EQ(s.supervisor.num_transitions(), e.sup_transitions);
    check_supervisor(plant, spec, s);
  }
}

TEST(Supcon, ControllableSpecGivesTrimmedProduct) {
  // A spec that restricts only a controllable event (machine 2 may start only after machine 1
  // has finished a part; beta1 is allowed everywhere) is controllable, and every product
  // state can return to both machines idle, so supcon removes nothing.
  small_factory f;
  composition plant = compose({&f.m1, &f.m2});
  automaton order =
      make(f.t, "ORDER", {"wait", "go"}, {"wait", "go"},
           {{"wait", "beta1", "go"}, {"go", "beta1", "go"}, {"go", "alpha2", "wait"}});
  supcon_result s = supcon(plant.plant, order);
  composition product = compose({&plant.plant, &order});
  restriction t = trim(product.plant);
  ASSERT_EQ(s.supervisor.num_states(), t.result.num_states());
  EXPECT_EQ(s.supervisor.num_transitions(), t.result.num_transitions());
  EXPECT_GT(s.supervisor.num_states(), 1u);
  // Same pairs, same transitions.
  std::map<std::pair<state_id, state_id>,
           std::set<std::pair<event_id, std::pair<state_id, state_id>>>>
      a, b;
  auto pair_of_sup = [&](state_id x) { return std::pair{s.plant_state[x], s.spec_state[x]}; };
  auto pair_of_prod = [&](state_id x) {
    auto tup = product.tuple(t.origin[x]);
    return std::pair{tup[0], tup[1]};
  };
  for (state_id x = 0; x < s.supervisor.num_states(); ++x)
    for (const auto& tr : s.supervisor.out(x))
      a[pair_of_sup(x)].insert({tr.event, pair_of_sup(tr.target)});
  for (state_id x = 0; x < t.result.num_states(); ++x)
    for (const auto& tr : t.result.out(x))
      b[pair_of_prod(x)].insert({tr.event, pair_of_prod(tr.target)});
  EXPECT_EQ(a, b);
  check_supervisor(plant.plant, order, s);
}

TEST(Supcon, ForbiddenUncontrollableEventRemovesStatesLeadingThere) {
  // x0 --c (controllable)--> x1 --u (uncontrollable)--> x2 --f (uncontrollable)--> x3 --r--> x0.
  // A spec that forbids f removes x2, then x1 (u cannot be prevented), leaving x0 with c
  // disabled.
  auto t = std::make_shared<event_table>();
  t->add("c", true);
  t->add("u", false);
  t->add("f", false);
  t->add("r", true);
  automaton plant =
      make(t, "P", {"x0", "x1", "x2", "x3"}, {"x0"},
           {{"x0", "c", "x1"}, {"x1", "u", "x2"}, {"x2", "f", "x3"}, {"x3", "r", "x0"}});
  automaton_builder b(t, "no_f");
  state_id only = b.add_state("only");
  b.set_marked(only, true);
  b.set_initial(only);
  b.add_to_alphabet(2);
  automaton spec = std::move(b).build();
  supcon_result s = supcon(plant, spec);
  ASSERT_EQ(s.supervisor.num_states(), 1u);
  EXPECT_EQ(s.supervisor.num_transitions(), 0u);
  EXPECT_EQ(s.supervisor.state_name(0), "x0|only");
  EXPECT_TRUE(s.supervisor.marked(0));
  EXPECT_TRUE(s.supervisor.in_alphabet(0));  // the supervisor keeps the plant's alphabet
  check_supervisor(plant, spec, s);

  // If the initial state itself leads uncontrollably to the forbidden event, nothing is left.
  automaton plant2 = make(t, "P2", {"x0", "x1"}, {"x0"}, {{"x0", "u", "x1"}, {"x1", "f", "x0"}});
  supcon_result e = supcon(plant2, spec);
  EXPECT_EQ(e.supervisor.num_states(), 0u);
  EXPECT_EQ(e.supervisor.initial(), no_state);
  EXPECT_TRUE(e.plant_state.empty());
}

TEST(Supcon, BlockingIsRemovedThroughUncontrollableEvents) {
  // y0 --c--> y1 --u--> y2, and y2 is a dead end (not marked): y2 is not coaccessible, so y1
  // goes (u cannot be prevented), and c is disabled in y0.
  auto t = std::make_shared<event_table>();
  t->add("c", true);
  t->add("u", false);
  t->add("d", true);
  automaton plant =
      make(t, "P", {"y0", "y1", "y2", "y3"}, {"y0"},
           {{"y0", "c", "y1"}, {"y1", "u", "y2"}, {"y0", "d", "y3"}, {"y3", "d", "y0"}});
  automaton spec = make(t, "S", {"s"}, {"s"}, {{"s", "c", "s"}});
  supcon_result s = supcon(plant, spec);
  ASSERT_EQ(s.supervisor.num_states(), 2u);
  EXPECT_EQ(s.supervisor.num_transitions(), 2u);
  EXPECT_EQ(s.supervisor.state_name(1), "y3|s");
  check_supervisor(plant, spec, s);
}

TEST(Supcon, SpecEventMissingFromPlantIsNamed) {
  auto t = std::make_shared<event_table>();
  t->add("start", true);
  t->add("stop", false);
  t->add("reset", true);
  automaton plant = make(t, "P", {"idle", "busy"}, {"idle"},
                         {{"idle", "start", "busy"}, {"busy", "stop", "idle"}});
  auto expect_error = [&](const automaton& spec, const char* message) {
    try {
      (void)supcon(plant, spec);
      ADD_FAILURE() << "expected model_error";
    } catch (const model_error& e) {
      EXPECT_STREQ(e.what(), message);
    }
  };
  auto st = std::make_shared<event_table>();
  st->add("start", true);
  st->add("pause", false);
  st->add("resume", false);
  expect_error(
      make(st, "S", {"s"}, {"s"}, {{"s", "start", "s"}, {"s", "pause", "s"}, {"s", "resume", "s"}}),
      "supcon: the specification uses events 'pause', 'resume' that the plant does "
      "not have");
  // reset is in the plant's table but not in its alphabet: the plant never does it.
  expect_error(make(t, "S2", {"s"}, {"s"}, {{"s", "reset", "s"}}),
               "supcon: the specification uses event 'reset' that the plant does not have");
  auto typo = std::make_shared<event_table>();
  typo->add("stpo", false);
  expect_error(make(typo, "S3", {"s"}, {"s"}, {{"s", "stpo", "s"}}),
               "supcon: the specification uses event 'stpo' that the plant does not have (did "
               "you mean 'stop'?)");
}

TEST(Supcon, ControllabilityComesFromThePlant) {
  // The spec's own table calls u controllable; the plant says it is not, and the plant wins
  // (as libFAUDES's SupCon); controllability_mismatch names the disagreement for the CLI.
  auto t = std::make_shared<event_table>();
  t->add("c", true);
  t->add("u", false);
  automaton plant =
      make(t, "P", {"p0", "p1"}, {"p0", "p1"}, {{"p0", "c", "p1"}, {"p1", "u", "p0"}});
  auto st = std::make_shared<event_table>();
  st->add("c", true);
  st->add("u", true);
  automaton spec = make(st, "S", {"s0", "s1"}, {"s0", "s1"}, {{"s0", "c", "s1"}}, {"u"});
  supcon_result s = supcon(plant, spec);
  // (p1, s1) cannot refuse u, so it goes, and c is disabled at the start. Were u
  // controllable, (p1, s1) would stay with u disabled.
  ASSERT_EQ(s.supervisor.num_states(), 1u);
  EXPECT_EQ(s.supervisor.num_transitions(), 0u);
  EXPECT_EQ(s.supervisor.events_ptr(), plant.events_ptr());
  EXPECT_TRUE(s.why_empty.empty());
  EXPECT_EQ(controllability_mismatch(plant, spec),
            "event 'u' is controllable in the specification but uncontrollable in the plant; "
            "declare it the same in both (controllability is the plant's)");
  // A spec that declares no event controllable (a plain generator) and one sharing the
  // plant's table agree.
  auto plain = std::make_shared<event_table>();
  plain->add("c", false);
  plain->add("u", false);
  EXPECT_EQ(controllability_mismatch(plant, make(plain, "S", {"s0"}, {"s0"}, {{"s0", "c", "s0"}})),
            "");
  EXPECT_EQ(controllability_mismatch(plant, make(t, "S", {"s0"}, {"s0"}, {{"s0", "c", "s0"}})), "");
}

TEST(Supcon, AnEmptyResultSaysWhy) {
  // x0 --u1--> x1 --u2--> x2 --f--> x3 (all uncontrollable); the spec forbids f.
  auto t = std::make_shared<event_table>();
  t->add("u1", false);
  t->add("u2", false);
  t->add("f", false);
  automaton plant = make(t, "P", {"x0", "x1", "x2", "x3"}, {"x0"},
                         {{"x0", "u1", "x1"}, {"x1", "u2", "x2"}, {"x2", "f", "x3"}});
  automaton spec = make(t, "S", {"ok"}, {"ok"}, {}, {"f"});
  supcon_result s = supcon(plant, spec);
  EXPECT_EQ(s.supervisor.num_states(), 0u);
  EXPECT_EQ(s.why_empty,
            "uncontrollable events lead from the initial state: (x0|ok) --u1--> (x1|ok) --u2--> "
            "(x2|ok), where the specification refuses the plant's uncontrollable event 'f'");
}

TEST(Supcon, CarriesPlantCosts) {
  small_factory f;
  composition plant = compose({&f.m1, &f.m2});
  std::vector<double> costs(plant.plant.num_transitions());
  for (std::size_t i = 0; i < costs.size(); ++i) costs[i] = 0.01 * static_cast<double>(i + 1);
  plant.plant.set_costs(costs);
  composition spec = compose({&f.buf, &f.br});
  supcon_result s = supcon(plant.plant, spec.plant);
  ASSERT_TRUE(s.supervisor.has_costs());
  for (state_id x = 0; x < s.supervisor.num_states(); ++x) {
    for (const auto& tr : s.supervisor.out(x)) {
      const std::size_t i = s.supervisor.find_transition(x, tr.event);
      const std::size_t j = plant.plant.find_transition(s.plant_state[x], tr.event);
      EXPECT_DOUBLE_EQ(s.supervisor.costs()[i], plant.plant.costs()[j]);
    }
  }
}

TEST(Supcon, MatchesNaiveFixpointOnRandomModels) {
  std::size_t nonempty = 0, pruned = 0;
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    std::mt19937_64 rng(seed);
    auto pick = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    auto t = std::make_shared<event_table>();
    const int events = pick(2, 5);
    for (int e = 0; e < events; ++e) t->add(fmt::format("e{}", e), pick(0, 1) == 1);
    // The spec brings its own table half the time (same names, flags that may disagree).
    auto st = t;
    if (pick(0, 1)) {
      st = std::make_shared<event_table>();
      for (int e = events - 1; e >= 0; --e) st->add(fmt::format("e{}", e), pick(0, 1) == 1);
    }
    auto random_automaton = [&](const std::shared_ptr<event_table>& table, int states,
                                const std::vector<event_id>& alphabet) {
      automaton_builder b(table);
      for (int s = 0; s < states; ++s) {
        state_id id = b.add_state(fmt::format("q{}", s), pick(-2, 2) / 2.0);
        b.set_marked(id, pick(0, 2) != 0);
      }
      for (event_id e : alphabet) {
        b.add_to_alphabet(e);
        for (int s = 0; s < states; ++s)
          if (pick(0, 2) != 0)
            b.add_transition(static_cast<state_id>(s), e,
                             static_cast<state_id>(pick(0, states - 1)));
      }
      b.set_initial(0);
      return std::move(b).build();
    };
    std::vector<event_id> all;
    for (event_id e = 0; e < t->size(); ++e) all.push_back(e);
    automaton plant = random_automaton(t, pick(1, 8), all);
    std::vector<event_id> sub;
    for (event_id e = 0; e < st->size(); ++e)
      if (pick(0, 2) != 0) sub.push_back(e);
    automaton spec = random_automaton(st, pick(1, 5), sub);

    supcon_result s = supcon(plant, spec);
    auto ref = naive_supcon(plant, spec);
    ASSERT_EQ(s.supervisor.num_states(), ref.size());
    for (state_id x = 0; x < s.supervisor.num_states(); ++x) {
      std::pair<state_id, state_id> px{s.plant_state[x], s.spec_state[x]};
      ASSERT_TRUE(ref.count(px));
      std::map<event_id, std::pair<state_id, state_id>> edges;
      for (const auto& tr : s.supervisor.out(x))
        edges[tr.event] = {s.plant_state[tr.target], s.spec_state[tr.target]};
      EXPECT_EQ(edges, ref.at(px));
    }
    check_supervisor(plant, spec, s);
    if (HasFatalFailure()) return;
    if (s.supervisor.num_states() > 1) ++nonempty;
    // Count the cases where the supervisor disables a transition both plant and spec allow.
    bool acted = false;
    for (state_id x = 0; x < s.supervisor.num_states(); ++x) {
      for (const auto& tr : plant.out(s.plant_state[x])) {
        auto se = spec.events().find(t->name(tr.event));
        const bool allowed = !spec.in_alphabet(*se) || spec.next(s.spec_state[x], *se) != no_state;
        if (allowed && s.supervisor.next(x, tr.event) == no_state) acted = true;
      }
    }
    if (acted) ++pruned;
  }
  EXPECT_GT(nonempty, 60u);
  EXPECT_GT(pruned, 10u);
}
