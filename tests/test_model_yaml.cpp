// The musel model format: parsing, composition of components, χ overrides, costs, error
// messages, round trips and atomic writes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "musel/compose/compose.hpp"
#include "musel/io/model_file.hpp"

#include "support/models.hpp"

namespace fs = std::filesystem;
using namespace musel;
using namespace musel::fixtures;

namespace {

const fs::path data_dir = test_data_dir("yaml");

std::string parse_error_of(const std::string& text) {
  return message_of<parse_error>([&] { parse_model_yaml(text, "m.yaml"); });
}

std::string plant_error_of(const std::string& text) {
  return message_of<parse_error>([&] { build_plant(parse_model_yaml(text, "m.yaml")); });
}

state_id state(const automaton& g, const std::string& name) {
  auto s = g.find_state(name);
  if (!s) throw std::runtime_error("no state " + name);
  return *s;
}

// Structural equality by names: same states, χ, marks, initial, events, transitions, costs.
void expect_same(const automaton& a, const automaton& b) {
  ASSERT_EQ(a.num_states(), b.num_states());
  ASSERT_EQ(a.num_transitions(), b.num_transitions());
  EXPECT_EQ(a.name(), b.name());
  EXPECT_EQ(a.state_names(), b.state_names());
  EXPECT_EQ(a.events().names(), b.events().names());
  for (event_id e = 0; e < a.events().size(); ++e) {
    EXPECT_EQ(a.events().controllable(e), b.events().controllable(e));
    EXPECT_EQ(a.in_alphabet(e), b.in_alphabet(e)) << a.events().name(e);
  }
  EXPECT_EQ(a.initial(), b.initial());
  for (state_id s = 0; s < a.num_states(); ++s) {
    EXPECT_EQ(a.chi(s), b.chi(s)) << a.state_name(s);
    EXPECT_EQ(a.marked(s), b.marked(s)) << a.state_name(s);
  }
  EXPECT_TRUE(std::equal(a.transitions().begin(), a.transitions().end(), b.transitions().begin(),
                         b.transitions().end()));
  EXPECT_TRUE(
      std::equal(a.offsets().begin(), a.offsets().end(), b.offsets().begin(), b.offsets().end()));
  ASSERT_EQ(a.has_costs(), b.has_costs());
  EXPECT_TRUE(std::equal(a.costs().begin(), a.costs().end(), b.costs().begin(), b.costs().end()));
}

}  // namespace

TEST(ModelYaml, ReadsTheThreeStateExample) {
  model m = read_model(example_file("three-state-machine.yaml"));
  EXPECT_EQ(m.name, "three-state-machine");
  ASSERT_EQ(m.components.size(), 1u);
  ASSERT_EQ(m.events->size(), 4u);
  EXPECT_TRUE(m.events->controllable(*m.events->find("a")));
  EXPECT_FALSE(m.events->controllable(*m.events->find("b")));
  EXPECT_FALSE(m.events->controllable(*m.events->find("f")));
  EXPECT_TRUE(m.events->controllable(*m.events->find("r")));

  automaton g = build_plant(m);
  EXPECT_EQ(g.name(), "machine");
  ASSERT_EQ(g.num_states(), 3u);
  EXPECT_EQ(g.num_transitions(), 4u);
  EXPECT_EQ(g.state_name(g.initial()), "idle");
  EXPECT_EQ(g.chi(state(g, "idle")), 0.2);
  EXPECT_EQ(g.chi(state(g, "busy")), 0.0);
  EXPECT_EQ(g.chi(state(g, "down")), -1.0);
  EXPECT_TRUE(g.marked(state(g, "idle")));
  EXPECT_FALSE(g.marked(state(g, "busy")));
  EXPECT_TRUE(g.marked(state(g, "down")));
  ASSERT_TRUE(g.has_costs());
  EXPECT_EQ(cost_of(g, "idle", "a"), 0.5);
  EXPECT_EQ(cost_of(g, "busy", "b"), 0.4);
  EXPECT_EQ(cost_of(g, "busy", "f"), 0.1);
  EXPECT_EQ(cost_of(g, "down", "r"), 0.6);
  EXPECT_EQ(g.state_name(g.next(state(g, "busy"), *g.events().find("f"))), "down");
}

TEST(ModelYaml, JsonModelReadsLikeTheYamlOne) {
  automaton yaml = example_plant("three-state-machine.yaml");
  automaton json = build_plant(read_model(data_dir / "three-state-machine.json"));
  expect_same(yaml, json);
}

TEST(ModelYaml, BareStatesMarkedFlagsAndExtraAlphabet) {
  model m = parse_model_yaml(R"(musel: 1
events: [{name: a, controllable: true}, b, {name: c}]
automata:
  - name: g
    initial: s0
    states: [s0, {name: s1, chi: 0.5, marked: false}, {name: s2, marked: true}]
    alphabet: [c]
    transitions:
      - [s0, a, s1]
      - [s1, b, s2]
      - [s1, b, s2]
)",
                             "m.yaml");
  automaton g = build_plant(m);
  EXPECT_EQ(g.num_states(), 3u);
  EXPECT_EQ(g.num_transitions(), 2u);  // the repeated transition counts once
  EXPECT_FALSE(g.marked(state(g, "s0")));
  EXPECT_FALSE(g.marked(state(g, "s1")));
  EXPECT_EQ(g.chi(state(g, "s1")), 0.5);
  EXPECT_TRUE(g.marked(state(g, "s2")));
  EXPECT_TRUE(g.in_alphabet(*g.events().find("c")));
  EXPECT_FALSE(g.events().controllable(*g.events().find("b")));
  EXPECT_FALSE(g.has_costs());
}

TEST(ModelYaml, TwoComponentsComposeWithNamesChiOverridesAndCosts) {
  model m = read_model(data_dir / "two-component.yaml");
  ASSERT_EQ(m.components.size(), 2u);
  EXPECT_EQ(m.chi_overrides.size(), 2u);
  EXPECT_EQ(m.costs.size(), 10u);
  automaton g = build_plant(m);
  EXPECT_EQ(g.name(), "machine-and-buffer");
  ASSERT_EQ(g.num_states(), 6u);
  EXPECT_EQ(g.num_transitions(), 10u);
  EXPECT_EQ(g.state_name(g.initial()), "idle|empty");
  // χ: sums of the components' χ, then the overrides in order.
  EXPECT_EQ(g.chi(state(g, "idle|empty")), 0.0);
  EXPECT_EQ(g.chi(state(g, "idle|full")), 0.3);
  EXPECT_EQ(g.chi(state(g, "working|full")), 0.1);  // override
  EXPECT_EQ(g.chi(state(g, "down|empty")), -1.0);   // override down|*
  EXPECT_EQ(g.chi(state(g, "down|full")), -1.0);    // override down|*
  // Marked iff every component is: buffer 'empty' is marked by flag, machine only 'down'.
  EXPECT_TRUE(g.marked(state(g, "down|empty")));
  EXPECT_TRUE(g.marked(state(g, "down|full")));
  EXPECT_FALSE(g.marked(state(g, "idle|full")));
  EXPECT_FALSE(g.marked(state(g, "idle|empty")));
  // Synchronisation on 'finish': no finish from working|full (the buffer is full).
  EXPECT_EQ(g.next(state(g, "working|full"), *g.events().find("finish")), no_state);
  EXPECT_EQ(g.state_name(g.next(state(g, "working|empty"), *g.events().find("finish"))),
            "idle|full");
  ASSERT_TRUE(g.has_costs());
  EXPECT_EQ(cost_of(g, "idle|empty", "start"), 0.6);
  EXPECT_EQ(cost_of(g, "down|full", "take"), 0.4);
  EXPECT_EQ(cost_of(g, "working|full", "take"), 0.5);
}

TEST(ModelYaml, ComposedChiIsClampedSum) {
  automaton g = build_plant(parse_model_yaml(R"(musel: 1
events: [x, y]
automata:
  - {name: p, initial: a, states: [{name: a, chi: 0.8}, {name: b, chi: -0.8}], transitions: [[a, x, b]]}
  - {name: q, initial: c, states: [{name: c, chi: 0.7}, {name: d, chi: -0.7}], transitions: [[c, y, d]]}
)",
                                             "m.yaml"));
  EXPECT_EQ(g.num_states(), 4u);
  EXPECT_EQ(g.chi(state(g, "a|c")), 1.0);
  EXPECT_EQ(g.chi(state(g, "b|d")), -1.0);
  EXPECT_NEAR(g.chi(state(g, "a|d")), 0.1, 1e-12);
  EXPECT_NEAR(g.chi(state(g, "b|c")), -0.1, 1e-12);
  EXPECT_FALSE(g.has_costs());
}

TEST(ModelYaml, ChiOverrideOnASingleComponent) {
  automaton g = build_plant(parse_model_yaml(R"(musel: 1
events: [x]
automata:
  - {initial: a, states: [a, b], transitions: [[a, x, b]]}
chi:
  - {state: "*", chi: 0.25}
  - {state: b, chi: -0.5}
)",
                                             "m.yaml"));
  EXPECT_EQ(g.chi(state(g, "a")), 0.25);
  EXPECT_EQ(g.chi(state(g, "b")), -0.5);
}

TEST(ModelYaml, NoCostsMeansAPlantWithoutCosts) {
  automaton g = build_plant(parse_model_yaml(
      "musel: 1\nevents: [x]\nautomata: [{initial: a, states: [a], transitions: [[a, x, a]]}]\n",
      "m.yaml"));
  EXPECT_FALSE(g.has_costs());
}

TEST(ModelYaml, EmptyAutomatonIsAllowed) {
  model m = parse_model_yaml("musel: 1\nevents: []\nautomata: [{name: e, states: []}]\n", "m.yaml");
  automaton g = build_plant(m);
  EXPECT_EQ(g.num_states(), 0u);
  EXPECT_EQ(g.initial(), no_state);
  expect_same(g, build_plant(parse_model_yaml(to_yaml(g), "back.yaml")));
}

// Golden messages: exact `file:line:column: message` text for each kind of mistake.
struct golden {
  const char* what;
  const char* text;
  const char* expected;
};

class GoldenErrors : public ::testing::TestWithParam<golden> {};

TEST_P(GoldenErrors, ExactMessage) {
  EXPECT_EQ(plant_error_of(GetParam().text), GetParam().expected) << GetParam().what;
}

const golden golden_cases[] = {
    {"unknown event with a suggestion",
     R"(musel: 1
events: [{name: search, controllable: true}, found]
automata:
  - name: robot
    initial: idle
    states: [idle, busy]
    transitions:
      - [idle, serch, busy]
)",
     "m.yaml:8:16: unknown event 'serch' (did you mean 'search'?)"},
    {"unknown event without a suggestion",
     R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [s], transitions: [[s, zzzz, s]]}
)",
     "m.yaml:4:58: unknown event 'zzzz' (events are declared in the top-level 'events:' list)"},
    {"unknown state",
     R"(musel: 1
events: [a]
automata:
  - name: machine
    initial: idle
    states: [idle, busy]
    transitions:
      - [idle, a, bsy]
)",
     "m.yaml:8:19: unknown state 'bsy' in automaton 'machine' (did you mean 'busy'?)"},
    {"missing initial state",
     R"(musel: 1
events: [a]
automata:
  - name: machine
    states: [idle]
)",
     "m.yaml:4:5: automaton 'machine' has no initial state (add 'initial: <state>')"},
    {"unknown initial state",
     R"(musel: 1
events: [a]
automata:
  - name: machine
    initial: idel
    states: [idle]
)",
     "m.yaml:5:14: unknown initial state 'idel' in automaton 'machine' (did you mean 'idle'?)"},
    {"chi outside [-1, 1]",
     R"(musel: 1
events: [a]
automata:
  - name: machine
    initial: idle
    states:
      - {name: idle, chi: 1.5}
)",
     "m.yaml:7:27: chi 1.5 of state 'idle' is outside [-1, 1]"},
    {"chi NaN",
     R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [{name: s, chi: .nan}]}
)",
     "m.yaml:4:51: chi must be a finite number, got '.nan'"},
    {"wrong type: chi given as a string",
     R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [{name: s, chi: "high"}]}
)",
     "m.yaml:4:51: expected a number for chi, got the string 'high'"},
    {"wrong type: controllable not a boolean",
     R"(musel: 1
events:
  - {name: a, controllable: maybe}
automata:
  - {name: g, initial: s, states: [s]}
)",
     "m.yaml:3:29: expected true or false for 'controllable', got 'maybe'"},
    {"wrong type: states is a map",
     R"(musel: 1
events: [a]
automata:
  - name: g
    initial: s
    states: {s: 1}
)",
     "m.yaml:6:13: expected a list of states after 'states:', got a map"},
    {"unknown key with a suggestion",
     R"(musel: 1
events: [a]
automata:
  - name: g
    initial: s
    states: [s]
    trasitions: []
)",
     "m.yaml:7:5: unknown key 'trasitions' in an automaton (did you mean 'transitions'?)"},
    {"unknown top-level key without a suggestion",
     R"(musel: 1
author: me
events: [a]
automata: [{name: g, initial: s, states: [s]}]
)",
     "m.yaml:2:1: unknown key 'author' (expected one of: musel, name, events, automata, chi, "
     "costs)"},
    {"missing version",
     R"(name: x
events: [a]
automata: [{name: g, initial: s, states: [s]}]
)",
     "m.yaml:1:1: missing format version: the file must start with 'musel: 1'"},
    {"unsupported version",
     R"(musel: 2
events: [a]
automata: [{name: g, initial: s, states: [s]}]
)",
     "m.yaml:1:8: unsupported model format version 2 (this musel reads version 1)"},
    {"nondeterminism",
     R"(musel: 1
events: [a]
automata:
  - name: g
    initial: s
    states: [s, t, u]
    transitions:
      - [s, a, t]
      - [s, a, u]
)",
     "m.yaml:9:9: nondeterministic: state 's' has two transitions on event 'a' (to 't' at line "
     "8 and to 'u')"},
    {"costs on components of a composed model",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s], transitions: [[s, a, s, 0.5]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
)",
     "m.yaml:4:64: cost on a transition of automaton 'p' in a model of 2 automata: event costs "
     "of a composed plant belong to composed states, so give them in the top-level 'costs:' "
     "list or in a --costs CSV"},
    {"malformed YAML",
     R"(musel: 1
events: [a, b
automata: []
)",
     "m.yaml:3:9: malformed YAML: did not find expected ',' or ']' (while parsing a flow sequence "
     "that starts at line 2, column 9)"},
    {"no automata", "musel: 1\nevents: [a]\nautomata: []\n",
     "m.yaml:3:11: the model has no automata: 'automata' needs at least one"},
    {"duplicate state",
     R"(musel: 1
events: [a]
automata:
  - name: g
    initial: s
    states:
      - s
      - {name: s, chi: 1}
)",
     "m.yaml:8:9: duplicate state 's' in automaton 'g' (first declared at line 7)"},
    {"duplicate event",
     R"(musel: 1
events:
  - a
  - {name: a, controllable: true}
automata: [{name: g, initial: s, states: [s]}]
)",
     "m.yaml:4:5: duplicate event 'a' (first declared at line 3)"},
    {"transition of the wrong length",
     R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [s], transitions: [[s, a]]}
)",
     "m.yaml:4:54: a transition is [source, event, target] or [source, event, target, cost]; got "
     "a list of 2"},
    {"negative cost",
     R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [s], transitions: [[s, a, s, -0.1]]}
)",
     "m.yaml:4:64: cost -0.1 is negative (event costs are in [0, 1))"},
    {"chi pattern with the wrong number of components",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s], transitions: [[s, a, s]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
chi:
  - {state: "s|t|*", chi: 1}
)",
     "m.yaml:7:5: chi pattern 's|t|*' has 3 components, the plant has 2 (p|q)"},
    {"chi pattern naming no state",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s], transitions: [[s, a, s]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
chi:
  - {state: "*|tt", chi: 1}
)",
     "m.yaml:7:5: chi pattern '*|tt': 'q' has no state 'tt' (did you mean 't'?)"},
    {"chi pattern matching no reachable state",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s, s2], transitions: [[s, a, s]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
chi:
  - {state: "s2|*", chi: 1}
)",
     "m.yaml:7:5: chi pattern 's2|*' matches no reachable state of the plant"},
    {"cost list naming an unknown composed state",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s], transitions: [[s, a, s]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
costs:
  - ["s|x", a, 0.5]
)",
     "m.yaml:7:5: unknown state 's|x' (did you mean 's|t'?)"},
    {"cost on an undefined transition",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: s, states: [s], transitions: [[s, a, s]]}
  - {name: q, initial: t, states: [t], transitions: [[t, b, t]]}
costs:
  - ["s|t", a, 0.5]
  - ["s|t", b, 0.2]
  - ["s|t", a, 0.1]
)",
     "m.yaml:9:5: duplicate cost for state 's|t', event 'a' (first given at line 7)"},
    {"state name with a bar in a composed model",
     R"(musel: 1
events: [a, b]
automata:
  - {name: p, initial: "s|1", states: ["s|1"]}
  - {name: q, initial: t, states: [t]}
)",
     "m.yaml:4:40: state name 's|1' contains '|', which joins component state names in a "
     "composed plant"},
    {"two documents", "musel: 1\nevents: []\nautomata: [{states: []}]\n---\nmusel: 1\n",
     "m.yaml:4:1: unexpected text after the end of the YAML document (a model file holds one "
     "document)"},
    {"junk after a flow document", "{musel: 1, events: [], automata: [{states: []}]}, x\n",
     "m.yaml:1:49: unexpected text after the end of the YAML document (a model file holds one "
     "document)"},
    {"events given as a map", "musel: 1\nevents: {a: 1}\nautomata: [{states: []}]\n",
     "m.yaml:2:9: expected a list of events after 'events:', got a map"},
    {"events key without a value", "musel: 1\nevents:\nautomata: [{states: []}]\n",
     "m.yaml:2:1: expected a list of events after 'events:', got nothing"},
    {"costs given as a scalar", "musel: 1\nevents: []\nautomata: [{states: []}]\ncosts: 0.5\n",
     "m.yaml:4:8: expected a list of costs ([state, event, cost]) after 'costs:', got '0.5'"},
    {"empty file", "# nothing here\n",
     "m.yaml:1:1: empty model: expected a map with the keys musel, name, events and automata"},
};

INSTANTIATE_TEST_SUITE_P(Model, GoldenErrors, ::testing::ValuesIn(golden_cases));

TEST(ModelYaml, SeveralMistakesAreReportedTogether) {
  const std::string text = R"(musel: 1
events: [a]
automata:
  - name: g
    initial: s
    states: [s, {name: t, chi: 2}]
    transitions:
      - [s, bogus, s]
      - [x, a, s]
)";
  try {
    parse_model_yaml(text, "m.yaml");
    FAIL() << "no error";
  } catch (const parse_error& e) {
    ASSERT_EQ(e.diagnostics().size(), 3u) << e.what();
    EXPECT_EQ(e.diagnostics()[0].str(), "m.yaml:6:32: chi 2 of state 't' is outside [-1, 1]");
    EXPECT_EQ(e.diagnostics()[1].str(),
              "m.yaml:8:13: unknown event 'bogus' (events are declared in the top-level "
              "'events:' list)");
    EXPECT_EQ(e.diagnostics()[2].str(),
              "m.yaml:9:10: unknown state 'x' in automaton 'g' (did you mean 's'?)");
  }
}

TEST(ModelYaml, BothTransitionCostsAndCostListIsAnError) {
  EXPECT_EQ(parse_error_of(R"(musel: 1
events: [a]
automata:
  - {name: g, initial: s, states: [s], transitions: [[s, a, s, 0.5]]}
costs:
  - [s, a, 0.5]
)"),
            "m.yaml:5:1: costs are given both on transitions and in the top-level 'costs:' list; "
            "give them in one place");
}

TEST(ModelYaml, PathologicalInputIsRejectedNotCrashed) {
  const std::string head = "musel: 1\nevents: [a]\nautomata:\n  - {name: g, initial: s, states: ";
  // Huge, infinite and not-a-number values.
  for (const char* chi : {"1e999", "-1e999", ".inf", "-.inf", ".NaN", "nan", "0x1", "1_0", "--1",
                          "+-1", "1.0.0", ""}) {
    std::string text = head + "[{name: s, chi: " + chi + "}]}\n";
    EXPECT_NE(parse_error_of(text), "(no error)") << chi;
  }
  // Deep nesting.
  std::string deep = "musel: 1\nevents: " + std::string(100000, '[') + "\n";
  EXPECT_NE(parse_error_of(deep), "(no error)");
  std::string deep_maps = "musel: 1\nevents: ";
  for (int i = 0; i < 20000; ++i) deep_maps += "{a: ";
  EXPECT_NE(parse_error_of(deep_maps), "(no error)");
  // A cyclic alias and an alias bomb: the reader never walks into them.
  EXPECT_NE(parse_error_of("musel: 1\nevents: &e [*e]\nautomata: &a [*a]\n"), "(no error)");
  std::string bomb = "musel: 1\nx0: &x0 [a, a, a, a, a, a, a, a, a, a]\n";
  for (int i = 1; i < 12; ++i) {
    bomb += "x" + std::to_string(i) + ": &x" + std::to_string(i) + " [";
    for (int j = 0; j < 10; ++j) bomb += (j ? ", *x" : "*x") + std::to_string(i - 1);
    bomb += "]\n";
  }
  bomb += "events: *x11\nautomata: [{initial: s, states: *x11, transitions: *x11}]\n";
  EXPECT_NE(parse_error_of(bomb), "(no error)");
  // Very long names: no quadratic "did you mean" search.
  const std::string x(200000, 'x'), y(200000, 'y');
  EXPECT_NE(parse_error_of(head + "[" + x + "], transitions: [[" + x + ", a, " + y + "]]}\n"),
            "(no error)");
  // Binary junk and a lone tab.
  EXPECT_NE(parse_error_of(std::string("\0\xff\xfe\t\x01", 5)), "(no error)");
  EXPECT_NE(parse_error_of("\t"), "(no error)");
}

// Fuzz finding: yaml-cpp's LoadAll never returns on text after a flow document.
TEST(ModelYaml, RegressionJunkAfterDocumentIsAnError) {
  const fs::path file = data_dir / "regress-junk-after-document.yaml";
  try {
    read_model(file);
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(std::string(e.what()),
              file.string() +
                  ":3:49: unexpected text after the end of the YAML document (a model file "
                  "holds one document)");
  }
}

TEST(ModelYaml, ManyMistakesStopAfterTwenty) {
  std::string text =
      "musel: 1\nevents: [a]\nautomata:\n  - {name: g, initial: s, states: [s], "
      "transitions: [";
  for (int i = 0; i < 100; ++i) text += "[s, zz, s], ";
  text += "]}\n";
  try {
    parse_model_yaml(text, "m.yaml");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().size(), 21u);
    EXPECT_EQ(e.diagnostics().back().message, "too many errors; stopping here");
  }
}

TEST(ModelYaml, ReadModelRejectsUnknownExtensionsAndMissingFiles) {
  try {
    read_model("plant.txt");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "plant.txt: unknown model format '.txt' (known: .yaml, .yml, .json, .gen, .mbp)");
  }
  try {
    read_model(data_dir / "does-not-exist.yaml");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().message,
              "cannot open the model file: No such file or directory");
  }
}

TEST(ModelYaml, YamlRoundTripOfTheExample) {
  automaton g = example_plant("three-state-machine.yaml");
  const std::string text = to_yaml(g);
  automaton back = build_plant(parse_model_yaml(text, "back.yaml"));
  expect_same(g, back);
  EXPECT_EQ(to_yaml(back), text);
}

TEST(ModelYaml, YamlRoundTripOfAComposedPlant) {
  automaton g = build_plant(read_model(data_dir / "two-component.yaml"));
  const std::string text = to_yaml(g);
  EXPECT_NE(text.find("\"idle|empty\""), std::string::npos) << text;
  automaton back = build_plant(parse_model_yaml(text, "back.yaml"));
  expect_same(g, back);
  // Marked flags that differ from χ ≠ 0 are written out.
  EXPECT_NE(text.find("marked: false"), std::string::npos) << text;
}

TEST(ModelYaml, YamlRoundTripOfAwkwardNames) {
  auto events = std::make_shared<event_table>();
  event_id a = events->add("a b", true);
  event_id n = events->add("null");
  event_id q = events->add("say \"hi\"\\");
  event_id extra = events->add("- x: y");
  automaton_builder b(events, "name: with # colon");
  state_id s0 = b.add_state("1", 0.5);
  state_id s1 = b.add_state("~", -0.25);
  state_id s2 = b.add_state("tab\there\nnewline|bar", 1e-300);
  b.set_marked(s2, false);
  b.set_marked(s0, true);
  b.add_transition(s0, a, s1, 0.125);
  b.add_transition(s1, n, s2, 0.1);
  b.add_transition(s2, q, s0, 0.0);
  b.add_to_alphabet(extra);
  b.set_initial(s1);
  automaton g = std::move(b).build();
  expect_same(g, build_plant(parse_model_yaml(to_yaml(g), "back.yaml")));
  expect_same(g, build_plant(parse_model_yaml(to_json_model(g), "back.json")));
}

TEST(ModelYaml, JsonModelIsValidJsonWithTheSameContent) {
  automaton g = build_plant(read_model(data_dir / "two-component.yaml"));
  const std::string text = to_json_model(g);
  nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["musel"], 1);
  EXPECT_EQ(j["automata"].size(), 1u);
  EXPECT_EQ(j["automata"][0]["states"].size(), 6u);
  EXPECT_EQ(j["automata"][0]["transitions"].size(), 10u);
  EXPECT_EQ(j["automata"][0]["initial"], "idle|empty");
  expect_same(g, build_plant(parse_model_yaml(text, "back.json")));
}

TEST(ModelYaml, UnnamedAutomatonRoundTripsByIndex) {
  automaton_builder b(std::make_shared<event_table>());
  b.set_initial(b.add_state());
  automaton g = std::move(b).build();
  automaton back = build_plant(parse_model_yaml(to_yaml(g), "back.yaml"));
  ASSERT_EQ(back.num_states(), 1u);
  EXPECT_EQ(back.state_name(0), "0");
}

TEST(ModelYaml, AutomatonWithoutInitialStateCannotBeWritten) {
  automaton_builder b(std::make_shared<event_table>(), "g");
  b.add_state("s");
  automaton g = std::move(b).build();
  EXPECT_THROW(to_yaml(g), model_error);
  EXPECT_THROW(to_json_model(g), model_error);
}

TEST(AtomicWrite, WritesAndReplaces) {
  fs::path dir = scratch_dir();
  fs::path file = dir / "out.txt";
  write_file_atomically(file, "first");
  write_file_atomically(file, "second");
  EXPECT_EQ(read_file(file), "second");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(AtomicWrite, MissingFolderFailsAndLeavesNothing) {
  fs::path dir = scratch_dir();
  fs::path file = dir / "no" / "such" / "folder" / "out.yaml";
  EXPECT_THROW(write_file_atomically(file, "x"), std::runtime_error);
  EXPECT_FALSE(fs::exists(dir / "no"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 0);
}

TEST(AtomicWrite, FailedRenameRemovesTheTemporaryFile) {
  fs::path dir = scratch_dir();
  fs::create_directories(dir / "taken" / "inside");  // a non-empty folder cannot be replaced
  EXPECT_THROW(write_file_atomically(dir / "taken", "x"), std::runtime_error);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  EXPECT_TRUE(fs::is_directory(dir / "taken" / "inside"));
}

TEST(WriteAutomaton, ByExtension) {
  fs::path dir = scratch_dir();
  automaton g = example_plant("three-state-machine.yaml");
  write_automaton(g, dir / "g.yaml");
  write_automaton(g, dir / "g.JSON");
  write_automaton(g, dir / "g.dot");
  expect_same(g, build_plant(read_model(dir / "g.yaml")));
  expect_same(g, build_plant(read_model(dir / "g.JSON")));
  std::ifstream dot(dir / "g.dot");
  std::string first;
  std::getline(dot, first);
  EXPECT_EQ(first.rfind("//", 0), 0u);
  try {
    write_automaton(g, dir / "g.txt");
    FAIL();
  } catch (const model_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot write '" + (dir / "g.txt").string() +
                  "': unknown output format '.txt' (known: .yaml, .yml, .json, .gen, .dot, .mbp)");
  }
  EXPECT_FALSE(fs::exists(dir / "g.txt"));
}
