// Event costs: the state,event,cost CSV and apply_costs on single and composed plants.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "musel/io/model_file.hpp"

#include "support/models.hpp"

namespace fs = std::filesystem;
using namespace musel;
using namespace musel::fixtures;

namespace {

const fs::path data_dir = test_data_dir("yaml");

std::string csv_error_of(const std::string& text) {
  return message_of<parse_error>([&] { parse_costs_csv(text, "c.csv"); });
}

std::string apply_error_of(const std::string& text) {
  automaton g = example_plant("three-state-machine.yaml");
  return message_of<parse_error>([&] { apply_costs(g, parse_costs_csv(text, "c.csv")); });
}

}  // namespace

TEST(CostsCsv, HeaderCommentsBlanksQuotesAndLineEndings) {
  const std::string text =
      "\xEF\xBB\xBF"
      "State,Event,Cost\r\n"
      "# a comment\r\n"
      "\r\n"
      "   # an indented comment\n"
      "idle,a,0.5\n"
      "\"busy|x\",\"b, or c\",0.25\n"
      "  spaced  ,  f  ,  1e-2  \n"
      "\"say \"\"hi\"\"\",r,+0.125\n"
      "last,r,0";  // no final line break
  auto entries = parse_costs_csv(text, "c.csv");
  ASSERT_EQ(entries.size(), 5u);
  EXPECT_EQ(entries[0].state, "idle");
  EXPECT_EQ(entries[0].event, "a");
  EXPECT_EQ(entries[0].cost, 0.5);
  EXPECT_EQ(entries[0].where.str(), "c.csv:5:1: ");
  EXPECT_EQ(entries[1].state, "busy|x");
  EXPECT_EQ(entries[1].event, "b, or c");
  EXPECT_EQ(entries[1].cost, 0.25);
  EXPECT_EQ(entries[2].state, "spaced");
  EXPECT_EQ(entries[2].event, "f");
  EXPECT_EQ(entries[2].cost, 0.01);
  EXPECT_EQ(entries[2].where.column, 3);
  EXPECT_EQ(entries[3].state, "say \"hi\"");
  EXPECT_EQ(entries[3].cost, 0.125);
  EXPECT_EQ(entries[4].cost, 0.0);
}

TEST(CostsCsv, HeaderOnlyOnTheFirstRow) {
  EXPECT_EQ(csv_error_of("idle,a,0.5\nstate,event,cost\n"),
            "c.csv:2:13: cost 'cost' is not a number");
}

struct golden {
  const char* what;
  const char* text;
  const char* expected;
};

class CsvGolden : public ::testing::TestWithParam<golden> {};

TEST_P(CsvGolden, ExactMessage) {
  EXPECT_EQ(apply_error_of(GetParam().text), GetParam().expected) << GetParam().what;
}

const golden csv_cases[] = {
    {"too few fields", "state,event,cost\nidle,a\n",
     "c.csv:2:1: expected 3 fields (state,event,cost), got 2"},
    {"too many fields", "idle,a,0.5,extra\n",
     "c.csv:1:12: expected 3 fields (state,event,cost), got 4"},
    {"non-numeric cost", "idle,a,half\n", "c.csv:1:8: cost 'half' is not a number"},
    {"NaN cost", "idle,a,nan\n", "c.csv:1:8: cost 'nan' is not a number"},
    {"huge cost", "idle,a,1e999\n", "c.csv:1:8: cost '1e999' is out of range"},
    {"negative cost", "idle,a,-0.5\n",
     "c.csv:1:8: cost -0.5 is negative (event costs are in [0, 1))"},
    {"cost of one", "idle,a,1\n", "c.csv:1:8: cost 1 is not below 1 (event costs are in [0, 1))"},
    {"unterminated quote", "\"idle,a,0.5\n", "c.csv:1:1: unterminated quoted field"},
    {"text after a quote", "\"idle\"x,a,0.5\n",
     "c.csv:1:7: unexpected text after a quoted field (expected ',')"},
    {"stray quote", "id\"le,a,0.5\n",
     "c.csv:1:3: a quote inside an unquoted field (quote the whole field)"},
    {"empty state", ",a,0.5\n", "c.csv:1:1: empty state name"},
    {"unknown state", "idel,a,0.5\n", "c.csv:1:1: unknown state 'idel' (did you mean 'idle'?)"},
    {"unknown event", "idle,zz,0.5\n", "c.csv:1:1: unknown event 'zz' (did you mean 'a'?)"},
    {"unknown event far from any", "idle,launch,0.5\n", "c.csv:1:1: unknown event 'launch'"},
    {"cost on an undefined transition", "idle,b,0.5\n",
     "c.csv:1:1: state 'idle' has no transition on event 'b', so it can have no cost"},
    {"duplicate entry", "idle,a,0.5\nbusy,b,0.1\nidle,a,0.4\n",
     "c.csv:3:1: duplicate cost for state 'idle', event 'a' (first given at line 1)"},
    {"several errors at once", "idel,a,0.5\nidle,a,x\n", "c.csv:2:8: cost 'x' is not a number"},
};

INSTANTIATE_TEST_SUITE_P(Costs, CsvGolden, ::testing::ValuesIn(csv_cases));

TEST(CostsCsv, MissingRowsAreAnErrorNamingTheFirstAndTheCount) {
  automaton g = example_plant("three-state-machine.yaml");
  ASSERT_TRUE(g.has_costs());
  try {
    apply_costs(g, parse_costs_csv("idle,a,0.3\nbusy,f,0.2\n", "c.csv"));
    FAIL() << "missing rows were accepted";
  } catch (const parse_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "c.csv: no cost for state 'busy', event 'b' and 1 more: 2 of 4 transitions have no "
              "row (give each one a cost, or pass --missing-costs zero or uniform)");
  }
  EXPECT_EQ(cost_of(g, "idle", "a"), 0.5);  // nothing applied
  // An empty table names its source too.
  EXPECT_THROW(apply_costs(g, {}, missing_costs::error, "empty.csv"), parse_error);
}

TEST(CostsCsv, MissingRowsZeroOnRequestAndCounted) {
  automaton g = example_plant("three-state-machine.yaml");
  EXPECT_EQ(
      apply_costs(g, parse_costs_csv("idle,a,0.3\nbusy,f,0.2\n", "c.csv"), missing_costs::zero),
      2u);
  EXPECT_EQ(cost_of(g, "idle", "a"), 0.3);
  EXPECT_EQ(cost_of(g, "busy", "f"), 0.2);
  EXPECT_EQ(cost_of(g, "busy", "b"), 0.0);
  EXPECT_EQ(cost_of(g, "down", "r"), 0.0);
}

TEST(CostsCsv, MissingRowsUniformShareWhatIsLeftBelowOneMinusTheta) {
  automaton g = example_plant("three-state-machine.yaml");
  EXPECT_EQ(
      apply_costs(g, parse_costs_csv("idle,a,0.3\nbusy,f,0.2\n", "c.csv"), missing_costs::uniform),
      2u);
  EXPECT_EQ(cost_of(g, "idle", "a"), 0.3);
  EXPECT_DOUBLE_EQ(cost_of(g, "busy", "b"), 0.99 - 0.2);
  EXPECT_DOUBLE_EQ(cost_of(g, "down", "r"), 0.99);
  // Nothing left for them: an error, not a negative cost.
  EXPECT_THROW(apply_costs(g, parse_costs_csv("busy,f,0.995\n", "c.csv"), missing_costs::uniform),
               parse_error);
  // A complete table fills nothing.
  EXPECT_EQ(
      apply_costs(g, parse_costs_csv("idle,a,0.5\nbusy,b,0.4\nbusy,f,0.1\ndown,r,0.6\n", "c.csv")),
      0u);
}

TEST(CostsCsv, ApplyCollectsSeveralErrors) {
  automaton g = example_plant("three-state-machine.yaml");
  try {
    apply_costs(g, parse_costs_csv("idel,a,0.5\nidle,b,0.1\nidle,a,0.2\n", "c.csv"));
    FAIL();
  } catch (const parse_error& e) {
    ASSERT_EQ(e.diagnostics().size(), 2u);
    EXPECT_EQ(e.diagnostics()[0].line, 1);
    EXPECT_EQ(e.diagnostics()[1].line, 2);
  }
  // Nothing was applied: the model's costs are untouched.
  EXPECT_EQ(cost_of(g, "idle", "a"), 0.5);
}

TEST(CostsCsv, ApiEntriesWithoutLocation) {
  automaton g = example_plant("three-state-machine.yaml");
  try {
    apply_costs(g, {cost_entry{"idle", "a", 1.5, {}}});
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(std::string(e.what()), "cost 1.5 of state 'idle', event 'a' is outside [0, 1)");
  }
}

TEST(CostsCsv, CsvFileOnAComposedPlant) {
  automaton g = build_plant(read_model(data_dir / "two-component.yaml"));
  auto entries = read_costs_csv(data_dir / "two-component-costs.csv");
  ASSERT_EQ(entries.size(), 10u);
  EXPECT_EQ(entries[0].where.file, (data_dir / "two-component-costs.csv").string());
  EXPECT_EQ(entries[0].where.line, 3);
  apply_costs(g, entries);
  EXPECT_EQ(cost_of(g, "idle|empty", "start"), 0.5);
  EXPECT_EQ(cost_of(g, "working|empty", "finish"), 0.45);
  EXPECT_EQ(cost_of(g, "working|empty", "fail"), 0.05);
  EXPECT_EQ(cost_of(g, "down|full", "take"), 0.3);
  for (double c : g.costs()) EXPECT_GT(c, 0.0);
}

TEST(CostsCsv, MissingFileIsAParseError) {
  try {
    read_costs_csv(data_dir / "no-such-costs.csv");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().front().message,
              "cannot open the costs file: No such file or directory");
  }
}

TEST(CostsCsv, TooManyErrorsStop) {
  std::string text;
  for (int i = 0; i < 50; ++i) text += "idle,a,x\n";
  try {
    parse_costs_csv(text, "c.csv");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().size(), 21u);
  }
}
