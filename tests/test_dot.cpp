// Graphviz DOT export: colours, marks, controllable events, costs, dashed transitions, and
// that `dot` accepts the output.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "musel/io/dot.hpp"
#include "musel/io/model_file.hpp"

#include "support/models.hpp"

namespace fs = std::filesystem;
using namespace musel;
using namespace musel::fixtures;

namespace {

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// Runs `dot -Tsvg` on the text; returns false when dot rejects it. Skips when dot is missing.
bool dot_accepts(const std::string& text, const std::string& name) {
  const fs::path dir = scratch_dir(name);
  fs::path in = dir / (name + ".dot");
  fs::path out = dir / (name + ".svg");
  std::ofstream(in) << text;
  const std::string cmd = "dot -Tsvg '" + in.string() + "' -o '" + out.string() + "' 2>/dev/null";
  return std::system(cmd.c_str()) == 0 && fs::file_size(out) > 0;
}

bool have_dot() {
  return std::system("dot -V > /dev/null 2>&1") == 0;
}

}  // namespace

TEST(Dot, StatesEventsAndCosts) {
  const std::string text = to_dot(example_plant("three-state-machine.yaml"));
  EXPECT_EQ(text.rfind("// 'machine': 3 states, 4 transitions\n// Legend:", 0), 0u) << text;
  EXPECT_TRUE(has(text, "digraph \"machine\" {"));
  EXPECT_TRUE(has(text, "__start [shape=point, style=invis"));
  EXPECT_TRUE(has(text, "__start -> s0;"));
  // idle: good marked, blue; busy: unmarked, plain; down: bad marked, red.
  EXPECT_TRUE(has(text, "s0 [label=\"idle\\nchi=0.2\", shape=doublecircle, color=blue"));
  EXPECT_TRUE(has(text, "s1 [label=\"busy\"];"));
  EXPECT_TRUE(has(text, "s2 [label=\"down\\nchi=-1\", shape=doublecircle, color=red"));
  // a and r are controllable: bold with '!'; b and f plain.
  EXPECT_TRUE(has(text, "s0 -> s1 [label=\"a! / 0.5\", style=bold];"));
  EXPECT_TRUE(has(text, "s1 -> s0 [label=\"b / 0.4\"];"));
  EXPECT_TRUE(has(text, "s1 -> s2 [label=\"f / 0.1\"];"));
  EXPECT_TRUE(has(text, "s2 -> s0 [label=\"r! / 0.6\", style=bold];"));
  EXPECT_TRUE(has(text, "'/ x' after the event = its cost"));
}

TEST(Dot, WithoutCostsAndWithDashedTransitions) {
  automaton g = example_plant("three-state-machine.yaml");
  dot_options o;
  o.show_costs = false;
  o.dashed.assign(g.num_transitions(), false);
  o.dashed[g.find_transition(*g.find_state("idle"), *g.events().find("a"))] = true;
  o.dashed[g.find_transition(*g.find_state("busy"), *g.events().find("b"))] = true;
  const std::string text = to_dot(g, o);
  EXPECT_TRUE(has(text, "s0 -> s1 [label=\"a!\", style=\"dashed,bold\", color=gray"));
  EXPECT_TRUE(has(text, "s1 -> s0 [label=\"b\", style=dashed, color=gray"));
  EXPECT_TRUE(has(text, "s1 -> s2 [label=\"f\"];"));
  EXPECT_FALSE(has(text, " / "));
  o.dashed.pop_back();
  EXPECT_THROW(to_dot(g, o), model_error);
}

TEST(Dot, EscapesNamesAndAcceptedByGraphviz) {
  auto events = std::make_shared<event_table>();
  event_id q = events->add("say \"hi\"\\n", true);
  automaton_builder b(events, "odd \"name\"\nsecond line");
  state_id s0 = b.add_state("a|b", 0.5);
  state_id s1 = b.add_state("back\\slash\nnew line", 0.0);
  b.set_marked(s1, true);
  b.add_transition(s0, q, s1);
  b.set_initial(s0);
  automaton g = std::move(b).build();
  const std::string text = to_dot(g);
  EXPECT_TRUE(has(text, "label=\"say \\\"hi\\\"\\\\n!\""));
  EXPECT_TRUE(has(text, "s1 [label=\"back\\\\slash\\nnew line\", shape=doublecircle];"));
  // The name's line break does not escape the comment line.
  EXPECT_TRUE(has(text, "// 'odd \"name\" second line': 2 states"));
  if (!have_dot()) GTEST_SKIP() << "graphviz dot not installed";
  EXPECT_TRUE(dot_accepts(text, "escapes"));
  EXPECT_TRUE(dot_accepts(to_dot(example_plant("three-state-machine.yaml")), "machine"));
  EXPECT_TRUE(dot_accepts(
      to_dot(build_plant(read_model(test_data_dir("yaml") / "two-component.yaml"))), "composed"));
  EXPECT_FALSE(dot_accepts("digraph { a -> }", "broken"));  // the check itself can fail
}

TEST(Dot, EmptyAutomaton) {
  automaton g;
  const std::string text = to_dot(g);
  EXPECT_FALSE(has(text, "__start"));
  if (have_dot()) {
    EXPECT_TRUE(dot_accepts(text, "empty"));
  }
}
