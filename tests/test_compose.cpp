#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "musel/compose/compose.hpp"
#include "musel/error.hpp"

using namespace musel;

namespace {

// ---------------------------------------------------------------------------------------
// The naive reference: every tuple of the cartesian product, every event name of the union
// alphabet, then a plain breadth-first search for the accessible part. It works on event
// names, so it does not share the implementation's table merge.

using tuple_t = std::vector<state_id>;

struct reference {
  std::set<tuple_t> states;                                 // accessible tuples
  std::map<tuple_t, std::map<std::string, tuple_t>> edges;  // per tuple: name -> target
  std::set<std::string> alphabet;
};

reference naive_product(const std::vector<const automaton*>& parts) {
  reference r;
  for (const automaton* g : parts)
    for (event_id e : g->alphabet()) r.alphabet.insert(g->events().name(e));
  for (const automaton* g : parts)
    if (g->initial() == no_state) return r;

  // All tuples and their successors (full cartesian product).
  std::vector<tuple_t> all(1);
  for (const automaton* g : parts) {
    std::vector<tuple_t> longer;
    for (const auto& t : all) {
      for (state_id s = 0; s < g->num_states(); ++s) {
        auto u = t;
        u.push_back(s);
        longer.push_back(u);
      }
    }
    all = longer;
  }
  std::map<tuple_t, std::map<std::string, tuple_t>> full;
  for (const auto& t : all) {
    for (const std::string& name : r.alphabet) {
      tuple_t u = t;
      bool enabled = true;
      for (std::size_t i = 0; i < parts.size(); ++i) {
        auto e = parts[i]->events().find(name);
        if (!e || !parts[i]->in_alphabet(*e)) continue;
        state_id next = parts[i]->next(t[i], *e);
        if (next == no_state) {
          enabled = false;
          break;
        }
        u[i] = next;
      }
      if (enabled) full[t][name] = u;
    }
  }
  tuple_t init;
  for (const automaton* g : parts) init.push_back(g->initial());
  std::vector<tuple_t> queue{init};
  r.states.insert(init);
  while (!queue.empty()) {
    tuple_t t = queue.back();
    queue.pop_back();
    r.edges[t] = full[t];
    for (const auto& [name, u] : full[t])
      if (r.states.insert(u).second) queue.push_back(u);
  }
  return r;
}

// Random deterministic automata over a pool of events. Parts either share one event table or
// bring their own (then the same name means the same event); controllability is fixed by the
// name, so tables never disagree.
struct random_model {
  std::vector<std::shared_ptr<event_table>> tables;
  std::vector<automaton> parts;
};

random_model make_random(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto pick = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  random_model m;
  const int n = pick(1, 4);
  const bool own_tables = pick(0, 1) == 1;
  const int shared_events = pick(1, 3);
  auto shared_table = std::make_shared<event_table>();
  for (int i = 0; i < n; ++i) {
    auto table = own_tables ? std::make_shared<event_table>() : shared_table;
    m.tables.push_back(table);
    // In own tables, add events in a part-dependent order so that ids differ between parts.
    std::vector<std::string> names;
    for (int k = 0; k < shared_events; ++k) names.push_back(fmt::format("s{}", k));
    const int private_events = pick(0, 3);
    for (int k = 0; k < private_events; ++k) names.push_back(fmt::format("p{}_{}", i, k));
    std::shuffle(names.begin(), names.end(), rng);
    // Only part of the pool goes into the alphabet; the rest may sit in the table unused.
    std::vector<event_id> alphabet;
    for (const auto& name : names) {
      event_id e = table->add(name, name.back() % 2 == 0);
      if (pick(0, 4) != 0) alphabet.push_back(e);
    }
    automaton_builder b(table, fmt::format("g{}", i));
    const int states = pick(1, 5);
    const int naming = pick(0, 2);  // 0: unnamed, 1: all named, 2: some named
    for (int s = 0; s < states; ++s) {
      std::string name;
      if (naming == 1 || (naming == 2 && pick(0, 1) == 1)) name = fmt::format("q{}_{}", i, s);
      double chi = pick(0, 2) == 0 ? 0.0 : pick(-10, 10) / 10.0;
      state_id id = b.add_state(name, chi);
      b.set_marked(id, pick(0, 2) != 0);
    }
    for (event_id e : alphabet) {
      b.add_to_alphabet(e);
      for (int s = 0; s < states; ++s)
        if (pick(0, 2) != 0)
          b.add_transition(static_cast<state_id>(s), e, static_cast<state_id>(pick(0, states - 1)));
    }
    if (pick(0, 15) != 0) b.set_initial(static_cast<state_id>(pick(0, states - 1)));
    m.parts.push_back(std::move(b).build());
  }
  return m;
}

// Checks one composition against the reference: states, transitions, marking, χ and origin.
void check_against_reference(const std::vector<const automaton*>& parts, const composition& c) {
  reference r = naive_product(parts);
  const automaton& g = c.plant;
  ASSERT_EQ(c.arity, parts.size());
  ASSERT_EQ(g.num_states(), r.states.size());
  ASSERT_EQ(c.origin.size(), g.num_states() * parts.size());

  std::set<std::string> alphabet;
  for (event_id e : g.alphabet()) alphabet.insert(g.events().name(e));
  EXPECT_EQ(alphabet, r.alphabet);

  if (g.num_states() == 0) {
    EXPECT_EQ(g.initial(), no_state);
    return;
  }
  ASSERT_EQ(g.initial(), 0u);
  tuple_t init;
  for (const automaton* p : parts) init.push_back(p->initial());
  EXPECT_EQ(tuple_t(c.tuple(0).begin(), c.tuple(0).end()), init);

  std::set<tuple_t> seen;
  std::size_t transitions = 0;
  for (state_id s = 0; s < g.num_states(); ++s) {
    tuple_t t(c.tuple(s).begin(), c.tuple(s).end());
    ASSERT_TRUE(r.states.count(t)) << "state " << s << " is not accessible in the reference";
    ASSERT_TRUE(seen.insert(t).second) << "tuple of state " << s << " occurs twice";
    bool marked = true;
    double chi = 0.0;
    for (std::size_t i = 0; i < parts.size(); ++i) {
      marked = marked && parts[i]->marked(t[i]);
      chi += parts[i]->chi(t[i]);
    }
    EXPECT_EQ(g.marked(s), marked) << "state " << s;
    EXPECT_DOUBLE_EQ(g.chi(s), std::clamp(chi, -1.0, 1.0)) << "state " << s;
    std::map<std::string, tuple_t> edges;
    for (const auto& tr : g.out(s)) {
      edges[g.events().name(tr.event)] =
          tuple_t(c.tuple(tr.target).begin(), c.tuple(tr.target).end());
    }
    EXPECT_EQ(edges, r.edges.at(t)) << "state " << s;
    transitions += g.out(s).size();
  }
  EXPECT_EQ(transitions, g.num_transitions());
  EXPECT_FALSE(g.has_costs());

  // Ids are in breadth-first discovery order, expanding each state's row in CSR order.
  std::vector<state_id> order{0};
  std::vector<bool> found(g.num_states(), false);
  found[0] = true;
  for (std::size_t head = 0; head < order.size(); ++head) {
    for (const auto& tr : g.out(order[head])) {
      if (!found[tr.target]) {
        found[tr.target] = true;
        order.push_back(tr.target);
      }
    }
  }
  for (state_id s = 0; s < order.size(); ++s) ASSERT_EQ(order[s], s);
}

std::shared_ptr<event_table> table_of(std::initializer_list<std::pair<const char*, bool>> evs) {
  auto t = std::make_shared<event_table>();
  for (const auto& [name, c] : evs) t->add(name, c);
  return t;
}

// A two-state machine idle --start--> busy --done--> idle on the given table.
automaton machine(const std::shared_ptr<event_table>& t, const std::string& name,
                  const std::string& start, const std::string& done, bool named = true) {
  automaton_builder b(t, name);
  state_id idle = b.add_state(named ? "idle" : "", 0.5);
  state_id busy = b.add_state(named ? "busy" : "", 0.0);
  b.add_transition(idle, *t->find(start), busy);
  b.add_transition(busy, *t->find(done), idle);
  b.set_initial(idle);
  return std::move(b).build();
}

}  // namespace

TEST(Compose, MatchesNaiveReferenceOnRandomAutomata) {
  std::size_t nonempty = 0, merged_tables = 0;
  for (std::uint64_t seed = 1; seed <= 400; ++seed) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    random_model m = make_random(seed);
    std::vector<const automaton*> parts;
    for (const auto& g : m.parts) parts.push_back(&g);
    composition c = compose(parts);
    check_against_reference(parts, c);
    if (HasFatalFailure()) return;
    // The hash table finds the same states in the same order as the dense index.
    composition h = compose(parts, {.index = compose_index::hash});
    EXPECT_FALSE(h.dense_index);
    EXPECT_EQ(h.origin, c.origin);
    EXPECT_TRUE(std::equal(h.plant.transitions().begin(), h.plant.transitions().end(),
                           c.plant.transitions().begin(), c.plant.transitions().end()));
    if (c.plant.num_states() > 1) ++nonempty;
    if (parts.size() > 1 && m.tables[0] != m.tables[1]) ++merged_tables;
  }
  // The generator must actually exercise non-trivial products and the table merge.
  EXPECT_GT(nonempty, 150u);
  EXPECT_GT(merged_tables, 50u);
}

TEST(Compose, SharedEventsSynchroniseOthersInterleave) {
  auto t = table_of({{"a", true}, {"b", false}, {"c", true}});
  automaton g1 = machine(t, "m1", "a", "b");
  automaton g2 = machine(t, "m2", "b", "c");
  composition c = compose({&g1, &g2});
  // b needs m1 busy and m2 idle; a and c interleave:
  // (idle,idle) -a-> (busy,idle) -b-> (idle,busy) -a-> (busy,busy), -c-> (idle,idle);
  // (busy,busy) -c-> (busy,idle), and b is blocked there because m2 is busy.
  ASSERT_EQ(c.plant.num_states(), 4u);
  EXPECT_EQ(c.plant.num_transitions(), 5u);
  EXPECT_EQ(c.plant.events_ptr(), g1.events_ptr());  // one shared table is reused
  EXPECT_EQ(c.plant.state_name(0), "idle|idle");
  EXPECT_EQ(c.plant.state_name(1), "busy|idle");
  EXPECT_EQ(c.plant.state_name(2), "idle|busy");
  EXPECT_EQ(c.plant.state_name(3), "busy|busy");
  EXPECT_EQ(c.plant.next(0, 1), no_state);  // b needs m1 busy
  EXPECT_EQ(c.plant.next(1, 1), 2u);
  EXPECT_EQ(c.plant.next(3, 1), no_state);  // and m2 idle
  EXPECT_EQ(c.plant.next(3, 2), 1u);
  EXPECT_TRUE(c.plant.marked(0));
  EXPECT_FALSE(c.plant.marked(1));
  EXPECT_DOUBLE_EQ(c.plant.chi(0), 1.0);
  EXPECT_DOUBLE_EQ(c.plant.chi(1), 0.5);
  EXPECT_DOUBLE_EQ(c.plant.chi(3), 0.0);
  EXPECT_EQ((std::vector<state_id>(c.tuple(2).begin(), c.tuple(2).end())),
            (std::vector<state_id>{0, 1}));
  EXPECT_EQ(c.plant.name(), "m1||m2");
}

TEST(Compose, ChiIsClampedSum) {
  auto t = table_of({{"a", true}});
  auto single = [&](double chi) {
    automaton_builder b(t);
    b.set_initial(b.add_state("x", chi));
    return std::move(b).build();
  };
  automaton p = single(0.75), q = single(0.5), r = single(-0.5), s = single(-0.75);
  EXPECT_DOUBLE_EQ(compose({&p, &q}).plant.chi(0), 1.0);
  EXPECT_DOUBLE_EQ(compose({&p, &r}).plant.chi(0), 0.25);
  EXPECT_DOUBLE_EQ(compose({&r, &s}).plant.chi(0), -1.0);
}

TEST(Compose, NamesJoinedWithSeparator) {
  auto t = table_of({{"a", true}, {"b", false}, {"c", true}});
  automaton g1 = machine(t, "m1", "a", "b");
  automaton g2 = machine(t, "m2", "c", "b");
  compose_options o;
  o.separator = " / ";
  composition c = compose({&g1, &g2}, o);
  EXPECT_EQ(c.plant.state_name(0), "idle / idle");
  EXPECT_TRUE(c.plant.find_state("busy / busy").has_value());

  o.name_states = false;
  EXPECT_FALSE(compose({&g1, &g2}, o).plant.has_state_names());

  // A part without names leaves the product unnamed.
  automaton g3 = machine(t, "m3", "c", "b", false);
  EXPECT_FALSE(compose({&g1, &g3}).plant.has_state_names());

  // A named part whose state lacks a name contributes the state's index.
  automaton_builder b(t, "half");
  state_id x = b.add_state("x");
  state_id y = b.add_state("");
  b.add_transition(x, 0, y);
  b.add_transition(y, 1, x);
  b.set_initial(x);
  automaton half = std::move(b).build();
  composition h = compose({&half, &g2});
  EXPECT_EQ(h.plant.state_name(0), "x|idle");
  EXPECT_TRUE(h.plant.find_state("1|idle").has_value());
}

TEST(Compose, EmptyOperandGivesEmptyProductWithUnionAlphabet) {
  auto t = table_of({{"a", true}, {"b", false}, {"c", true}});
  automaton g1 = machine(t, "m1", "a", "b");
  automaton_builder b(t, "none");
  b.add_state("lonely");
  b.add_to_alphabet(2);
  automaton no_initial = std::move(b).build();
  composition c = compose({&g1, &no_initial});
  EXPECT_EQ(c.plant.num_states(), 0u);
  EXPECT_EQ(c.plant.num_transitions(), 0u);
  EXPECT_EQ(c.plant.initial(), no_state);
  EXPECT_TRUE(c.origin.empty());
  EXPECT_EQ(c.plant.alphabet(), (std::vector<event_id>{0, 1, 2}));

  automaton empty(automaton_builder(t).build());
  EXPECT_EQ(compose({&empty, &g1}).plant.num_states(), 0u);
}

TEST(Compose, EventInAlphabetWithoutTransitionsBlocks) {
  auto t = table_of({{"a", true}, {"b", false}});
  automaton g1 = machine(t, "m1", "a", "b");
  automaton_builder b(t, "blocker");
  b.set_initial(b.add_state("x"));
  b.add_to_alphabet(1);
  automaton blocker = std::move(b).build();
  composition c = compose({&g1, &blocker});
  EXPECT_EQ(c.plant.num_states(), 2u);
  EXPECT_EQ(c.plant.num_transitions(), 1u);  // b never occurs
}

TEST(Compose, MergesTablesByName) {
  auto t1 = table_of({{"a", true}, {"b", false}});
  auto t2 = table_of({{"z", false}, {"b", false}, {"a", true}});
  automaton g1 = machine(t1, "m1", "a", "b");
  automaton g2 = machine(t2, "m2", "b", "z");
  composition c = compose({&g1, &g2});
  const event_table& ev = c.plant.events();
  ASSERT_TRUE(ev.find("a") && ev.find("b") && ev.find("z"));
  EXPECT_EQ(ev.size(), 3u);
  EXPECT_TRUE(ev.controllable(*ev.find("a")));
  EXPECT_FALSE(ev.controllable(*ev.find("z")));
  EXPECT_EQ(c.plant.num_states(), 4u);
  EXPECT_EQ(c.plant.num_transitions(), 5u);
  EXPECT_EQ(c.plant.next(1, *ev.find("b")), 2u);
  EXPECT_EQ(c.plant.next(0, *ev.find("b")), no_state);
}

TEST(Compose, ControllabilityConflictThrows) {
  auto t1 = table_of({{"a", true}, {"b", false}});
  auto t2 = table_of({{"a", false}, {"c", false}});
  automaton g1 = machine(t1, "m1", "a", "b");
  automaton g2 = machine(t2, "m2", "a", "c");
  try {
    (void)compose({&g1, &g2});
    FAIL() << "expected model_error";
  } catch (const model_error& e) {
    EXPECT_STREQ(e.what(),
                 "event 'a' is controllable in 'm1' and uncontrollable in 'm2'; composed parts "
                 "must agree");
  }
  // When the second part merely lists `a` in its table without using it, there is no
  // conflict, and the part that uses it decides the flag.
  automaton g3 = machine(t2, "m3", "c", "c");
  composition c = compose({&g1, &g3});
  EXPECT_TRUE(c.plant.events().controllable(*c.plant.events().find("a")));
}

TEST(Compose, RejectsNoParts) {
  std::vector<const automaton*> none;
  EXPECT_THROW((void)compose(none), model_error);
  std::vector<const automaton*> null_part{nullptr};
  EXPECT_THROW((void)compose(null_part), model_error);
}

TEST(Compose, ManyPartsUseTheGenericPath) {
  // Six machines (more than the specialised arities) with private starts a_i and one common
  // finish b that needs all of them busy: 2^6 = 64 states, 6 * 32 starts + 1 finish.
  auto t = table_of({{"a0", true},
                     {"a1", true},
                     {"a2", true},
                     {"a3", true},
                     {"a4", true},
                     {"a5", true},
                     {"b", false}});
  std::vector<automaton> ms;
  for (int i = 0; i < 6; ++i)
    ms.push_back(machine(t, fmt::format("m{}", i), fmt::format("a{}", i), "b"));
  std::vector<const automaton*> parts;
  for (const auto& m : ms) parts.push_back(&m);
  composition c = compose(parts);
  check_against_reference(parts, c);
  EXPECT_EQ(c.plant.num_states(), 64u);
  EXPECT_EQ(c.plant.num_transitions(), 193u);
  EXPECT_EQ(c.plant.state_name(63), "busy|busy|busy|busy|busy|busy");
}

// Two disjoint 300-state cycles (events x and y): their product interleaves completely, 90000
// states and 180000 transitions.
std::pair<automaton, automaton> two_cycles() {
  auto t = table_of({{"x", true}, {"y", false}});
  auto cycle = [&](event_id e) {
    automaton_builder b(t);
    for (int i = 0; i < 300; ++i) b.add_state();
    for (state_id i = 0; i < 300; ++i) b.add_transition(i, e, (i + 1) % 300);
    b.set_initial(0);
    return std::move(b).build();
  };
  return {cycle(0), cycle(1)};
}

TEST(Compose, ProductsPastTheDenseLimitUseTheHashTable) {
  // Three 600-state chains: 2.16e8 tuples, past the 2^27 of the dense index, of which the
  // product reaches only the diagonal (one shared event).
  auto t = table_of({{"x", true}});
  auto chain = [&] {
    automaton_builder b(t);
    for (int i = 0; i < 600; ++i) b.add_state();
    for (state_id i = 0; i + 1 < 600; ++i) b.add_transition(i, 0, i + 1);
    b.set_initial(0);
    return std::move(b).build();
  };
  const automaton a = chain(), b = chain(), c = chain();
  const composition p = compose({&a, &b, &c});
  EXPECT_FALSE(p.dense_index);
  ASSERT_EQ(p.plant.num_states(), 600u);
  for (state_id s = 0; s < 600; ++s)
    EXPECT_EQ(std::vector<state_id>(p.tuple(s).begin(), p.tuple(s).end()),
              (std::vector<state_id>{s, s, s}));
  const composition two = compose({&a, &b});  // 360 000 tuples: dense
  EXPECT_TRUE(two.dense_index);
  EXPECT_EQ(two.plant.num_states(), 600u);
}

TEST(Compose, LargeProductMatchesInterleavingCount) {
  // Two disjoint 300-state cycles interleave completely: 90000 states, 180000 transitions.
  // Large enough to make the hash table grow many times.
  const auto [g1, g2] = two_cycles();
  composition c = compose({&g1, &g2}, {.index = compose_index::hash});
  EXPECT_FALSE(c.dense_index);
  const composition dense = compose({&g1, &g2});
  EXPECT_TRUE(dense.dense_index);
  EXPECT_EQ(dense.origin, c.origin);
  EXPECT_TRUE(std::equal(dense.plant.offsets().begin(), dense.plant.offsets().end(),
                         c.plant.offsets().begin(), c.plant.offsets().end()));
  EXPECT_TRUE(std::equal(dense.plant.transitions().begin(), dense.plant.transitions().end(),
                         c.plant.transitions().begin(), c.plant.transitions().end()));
  ASSERT_EQ(c.plant.num_states(), 90000u);
  EXPECT_EQ(c.plant.num_transitions(), 180000u);
  std::set<std::pair<state_id, state_id>> tuples;
  for (state_id s = 0; s < c.plant.num_states(); ++s) tuples.insert({c.tuple(s)[0], c.tuple(s)[1]});
  EXPECT_EQ(tuples.size(), 90000u);
  for (state_id s = 0; s < c.plant.num_states(); s += 997) {
    for (const auto& tr : c.plant.out(s)) {
      auto from = c.tuple(s), to = c.tuple(tr.target);
      if (tr.event == 0) {
        EXPECT_EQ(to[0], (from[0] + 1) % 300);
        EXPECT_EQ(to[1], from[1]);
      } else {
        EXPECT_EQ(to[0], from[0]);
        EXPECT_EQ(to[1], (from[1] + 1) % 300);
      }
    }
  }
}

TEST(Compose, NamesOfALargeProductAreBuiltOnAllCoresInStateOrder) {
  // 400 × 400 named states: past the size from which names are built in parallel ranges.
  auto t = table_of({{"x", true}, {"y", false}});
  auto cycle = [&](event_id e, const char* prefix) {
    automaton_builder b(t);
    for (int i = 0; i < 400; ++i) b.add_state(fmt::format("{}{}", prefix, i));
    for (state_id i = 0; i < 400; ++i) b.add_transition(i, e, (i + 1) % 400);
    b.set_initial(0);
    return std::move(b).build();
  };
  const automaton g1 = cycle(0, "p"), g2 = cycle(1, "q");
  composition c = compose({&g1, &g2});
  ASSERT_EQ(c.plant.num_states(), 160000u);
  ASSERT_TRUE(c.plant.has_state_names());
  for (state_id s = 0; s < c.plant.num_states(); ++s)
    ASSERT_EQ(c.plant.state_name(s), fmt::format("p{}|q{}", c.tuple(s)[0], c.tuple(s)[1])) << s;
  compose_options unnamed;
  unnamed.name_states = false;
  composition d = compose({&g1, &g2}, unnamed);
  EXPECT_FALSE(d.plant.has_state_names());
  EXPECT_EQ(d.origin, c.origin);  // names change nothing else
}

TEST(Compose, AStateLimitStopsTheProductAndSaysHowFarItGot) {
  // The 90000-state product of two 300-cycles, limited to 50000 states: the search is
  // breadth-first, so when state 50000 is found the explored ones are those with fewer
  // successors found than that.
  const auto [g1, g2] = two_cycles();
  compose_options o;
  o.max_states = 50000;
  std::vector<std::pair<std::size_t, std::size_t>> progress;
  o.on_progress = [&](std::size_t explored, std::size_t found) {
    progress.emplace_back(explored, found);
  };
  try {
    compose({&g1, &g2}, o);
    FAIL() << "no limit error";
  } catch (const compose_limit_error& e) {
    EXPECT_EQ(e.limit, 50000u);
    EXPECT_EQ(e.found, 50000u);
    EXPECT_LT(e.explored, e.found);
    EXPECT_GT(e.explored, 40000u);  // a BFS of the grid: the frontier is a diagonal of ≤ 600
    EXPECT_NE(std::string(e.what()).find("more than 50000 states"), std::string::npos);
  }
  // Within the limit the product is whole, and progress came every 65536 states explored.
  o.max_states = 90000;
  progress.clear();
  EXPECT_EQ(compose({&g1, &g2}, o).plant.num_states(), 90000u);
  ASSERT_EQ(progress.size(), 1u);
  EXPECT_EQ(progress[0].first, 65536u);
  EXPECT_GE(progress[0].second, 65536u);
  // What a state costs: 2 parts, 2 transitions each, no names: 8 + 33 + 16 = 57 bytes.
  EXPECT_EQ(bytes_per_state(2, 2.0, false), 57u);
}
