#include <fmt/format.h>
#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/error.hpp"

using namespace musel;

namespace {
std::shared_ptr<event_table> abc() {
  auto t = std::make_shared<event_table>();
  t->add("a", true);
  t->add("b");
  t->add("c");
  return t;
}
}  // namespace

TEST(EventTable, InternsOnceAndChecksFlag) {
  event_table t;
  EXPECT_EQ(t.add("a", true), 0u);
  EXPECT_EQ(t.add("b"), 1u);
  EXPECT_EQ(t.add("a", true), 0u);
  EXPECT_TRUE(t.controllable(0));
  EXPECT_FALSE(t.controllable(1));
  EXPECT_THROW(t.add("a", false), model_error);
  EXPECT_EQ(t.find("b"), 1u);
  EXPECT_FALSE(t.find("zz").has_value());
}

TEST(Automaton, BuildsSortedCsr) {
  auto ev = abc();
  automaton_builder b(ev, "g");
  auto s0 = b.add_state("x", 0.5);
  auto s1 = b.add_state("y");
  b.add_transition(s1, 2, s0);
  b.add_transition(s0, 1, s1);
  b.add_transition(s0, 0, s0);
  b.set_initial(s0);
  automaton g = std::move(b).build();
  ASSERT_EQ(g.num_states(), 2u);
  ASSERT_EQ(g.num_transitions(), 3u);
  auto row = g.out(s0);
  ASSERT_EQ(row.size(), 2u);
  EXPECT_EQ(row[0].event, 0u);
  EXPECT_EQ(row[1].event, 1u);
  EXPECT_EQ(g.next(s0, 1), s1);
  EXPECT_EQ(g.next(s1, 0), no_state);
  EXPECT_TRUE(g.marked(s0));   // χ ≠ 0
  EXPECT_FALSE(g.marked(s1));  // χ = 0
  EXPECT_EQ(g.find_state("y"), s1);
  EXPECT_FALSE(g.find_state("q").has_value());
  EXPECT_FALSE(g.has_costs());
  EXPECT_TRUE(g.in_alphabet(2));
}

TEST(Automaton, NondeterminismNamesStateEventAndTargets) {
  auto ev = abc();
  automaton_builder b(ev);
  auto p = b.add_state("p");
  auto q = b.add_state("q");
  auto r = b.add_state("r");
  b.add_transition(p, 1, q);
  b.add_transition(p, 1, r);
  try {
    (void)std::move(b).build();
    FAIL() << "expected model_error";
  } catch (const model_error& e) {
    EXPECT_STREQ(
        e.what(),
        "nondeterministic: state 'p' has two transitions on event 'b' (to 'q' and to 'r')");
  }
}

TEST(Automaton, DuplicateTransitionCountsOnce) {
  auto ev = abc();
  automaton_builder b(ev);
  auto p = b.add_state();
  b.add_transition(p, 0, p);
  b.add_transition(p, 0, p);
  automaton g = std::move(b).build();
  EXPECT_EQ(g.num_transitions(), 1u);
  EXPECT_EQ(g.state_name(p), "0");
  EXPECT_EQ(g.find_state("0"), p);
}

TEST(Automaton, ChiOutOfRangeIsAnError) {
  automaton_builder b(abc());
  EXPECT_THROW(b.add_state("x", 1.5), model_error);
  auto s = b.add_state("x", 1.0);
  EXPECT_THROW(b.set_chi(s, -1.01), model_error);
}

// The location text of a χ error is made only when the check fails (set_chi runs once a state
// an evaluation in synthesis); it must still name the state, and NaN must still be refused.
TEST(Automaton, ChiErrorsNameTheState) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const model_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  automaton_builder b(abc());
  EXPECT_EQ(message([&] { b.add_state("idle", 1.5); }),
            "chi 1.5 of state 'idle' is outside [-1, 1]");
  EXPECT_EQ(message([&] { b.add_state("", -2); }), "chi -2 of state 0 is outside [-1, 1]");
  const state_id s = b.add_state("busy", 0.25);
  EXPECT_EQ(message([&] { b.set_chi(s, 3); }), "chi 3 of state 'busy' is outside [-1, 1]");
  automaton g = std::move(b).build();
  EXPECT_EQ(message([&] { g.set_chi(s, -1.5); }), "chi -1.5 of state 'busy' is outside [-1, 1]");
  EXPECT_THROW(g.set_chi(s, std::numeric_limits<double>::quiet_NaN()), model_error);
  EXPECT_DOUBLE_EQ(g.chi(s), 0.25);  // a refused value leaves χ as it was
  g.set_chi(s, -1.0);
  EXPECT_EQ(g.chi(s), -1.0);
}

TEST(Automaton, SwapCostsExchangesBuffers) {
  automaton_builder b(abc());
  auto p = b.add_state("p");
  auto q = b.add_state("q");
  b.add_transition(p, 0, q, 0.25);
  b.add_transition(p, 1, q, 0.5);
  automaton g = std::move(b).build();
  std::vector<double> other{0.125, 0.0625};
  g.swap_costs(other);
  EXPECT_EQ(std::vector<double>(g.costs().begin(), g.costs().end()),
            (std::vector<double>{0.125, 0.0625}));
  EXPECT_EQ(other, (std::vector<double>{0.25, 0.5}));  // the previous costs, by event order
  std::vector<double> wrong{0.1};
  EXPECT_THROW(g.swap_costs(wrong), model_error);
  EXPECT_EQ(wrong.size(), 1u);  // a refused swap changes neither side
  EXPECT_EQ(g.costs().size(), 2u);
  std::vector<double> none;
  g.swap_costs(none);
  EXPECT_FALSE(g.has_costs());
  EXPECT_EQ(none.size(), 2u);
}

// Past 2^22 transitions from_parts checks the rows in parallel ranges; the result and the
// error (the first in state order) must be those of the serial check.
TEST(Automaton, FromPartsChecksLargeAutomataOnAllCores) {
  constexpr std::size_t n = 420000, degree = 10;  // 4.2·10^6 transitions, just past 2^22
  auto events = std::make_shared<event_table>();
  for (int e = 0; e < 14; ++e) events->add(fmt::format("e{}", e));
  auto make = [&] {
    automaton::parts p;
    p.events = events;
    p.offsets.resize(n + 1);
    p.chi.assign(n, 0.0);
    p.marked.assign(n, 0);
    p.transitions.reserve(n * degree);
    for (std::size_t s = 0; s < n; ++s) {
      p.offsets[s] = p.transitions.size();
      for (std::size_t k = 0; k < degree; ++k)
        p.transitions.push_back(
            {static_cast<event_id>(k), static_cast<state_id>((s * 7 + k + 1) % n)});
    }
    p.offsets[n] = p.transitions.size();
    p.initial = 0;
    return p;
  };
  auto message = [](automaton::parts p) {
    try {
      automaton::from_parts(std::move(p));
    } catch (const model_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  {
    automaton::parts p = make();
    p.transitions[p.offsets[n - 3] + degree - 1].event = 12;  // only the last range uses e12
    const automaton g = automaton::from_parts(std::move(p));
    EXPECT_EQ(g.num_transitions(), n * degree);
    std::vector<event_id> expected{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 12};
    EXPECT_EQ(g.alphabet(), expected);
  }
  {
    automaton::parts p = make();
    std::swap(p.transitions[p.offsets[300000]], p.transitions[p.offsets[300000] + 1]);
    EXPECT_EQ(message(std::move(p)),
              "automaton parts: state 300000 not sorted or nondeterministic");
  }
  {
    automaton::parts p = make();  // two errors: the one of the lower state is reported
    std::swap(p.transitions[p.offsets[350000]], p.transitions[p.offsets[350000] + 1]);
    p.transitions[p.offsets[100] + 3].target = static_cast<state_id>(n);
    EXPECT_EQ(message(std::move(p)), "automaton parts: transition out of range");
  }
  {
    automaton::parts p = make();
    p.transitions[p.offsets[419999] + 9].event = 14;  // not in the table
    EXPECT_EQ(message(std::move(p)), "automaton parts: transition out of range");
  }
}

TEST(Automaton, CostsParallelToTransitions) {
  automaton_builder b(abc());
  auto p = b.add_state("p");
  auto q = b.add_state("q");
  b.add_transition(p, 1, q, 0.25);
  b.add_transition(p, 0, q);  // no cost given: 0
  automaton g = std::move(b).build();
  ASSERT_TRUE(g.has_costs());
  EXPECT_EQ(g.costs()[g.find_transition(p, 1)], 0.25);
  EXPECT_EQ(g.costs()[g.find_transition(p, 0)], 0.0);
}
