// The streaming model readers (JSON: musel's lexer, YAML: libyaml) and writers: the same
// automata as the yaml-cpp reader they replace on every model file of the repository, any key
// order, located errors on truncated and malformed input, aliases, and write -> read round
// trips through files larger than the reader's 1 MiB chunks.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"

#include "support/model_yaml_cpp.hpp"
#include "support/models.hpp"

namespace fs = std::filesystem;
using namespace musel;
using namespace musel::fixtures;

namespace {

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

void expect_same_model(const model& a, const model& b) {
  EXPECT_EQ(a.name, b.name);
  ASSERT_EQ(a.components.size(), b.components.size());
  for (std::size_t i = 0; i < a.components.size(); ++i)
    expect_same(a.components[i], b.components[i]);
  ASSERT_EQ(a.chi_overrides.size(), b.chi_overrides.size());
  for (std::size_t i = 0; i < a.chi_overrides.size(); ++i) {
    EXPECT_EQ(a.chi_overrides[i].pattern, b.chi_overrides[i].pattern);
    EXPECT_EQ(a.chi_overrides[i].chi, b.chi_overrides[i].chi);
    EXPECT_EQ(a.chi_overrides[i].where.line, b.chi_overrides[i].where.line);
  }
  ASSERT_EQ(a.costs.size(), b.costs.size());
  for (std::size_t i = 0; i < a.costs.size(); ++i) {
    EXPECT_EQ(a.costs[i].state, b.costs[i].state);
    EXPECT_EQ(a.costs[i].event, b.costs[i].event);
    EXPECT_EQ(a.costs[i].cost, b.costs[i].cost);
  }
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string yaml_error(const std::string& text) {
  return message_of<parse_error>([&] { parse_model_yaml(text, "m.yaml"); });
}
std::string json_error(const std::string& text) {
  return message_of<parse_error>([&] { parse_model_json(text, "m.json"); });
}

// Every musel model in examples/ and tests/data/.
std::vector<fs::path> model_files() {
  std::vector<fs::path> out;
  for (const fs::path& dir :
       {fs::path(MUSEL_SOURCE_DIR) / "examples", fs::path(MUSEL_SOURCE_DIR) / "tests" / "data"}) {
    for (const auto& f : fs::recursive_directory_iterator(dir)) {
      const std::string ext = f.path().extension().string();
      if (ext != ".yaml" && ext != ".yml" && ext != ".json") continue;
      const std::string text = slurp(f.path());
      if (text.starts_with("musel: 1") || text.find("\nmusel: 1") != std::string::npos ||
          text.find("\"musel\": 1") != std::string::npos)
        out.push_back(f.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The one-component model of the old to_json_model (a whole nlohmann document), for checking
// that the streaming writer gives the same bytes.
std::string reference_json(const automaton& g) {
  using json = nlohmann::ordered_json;
  const event_table& ev = g.events();
  json doc;
  doc["musel"] = 1;
  if (!g.name().empty()) doc["name"] = g.name();
  doc["events"] = json::array();
  for (event_id e = 0; e < ev.size(); ++e) {
    json item = {{"name", ev.name(e)}};
    if (ev.controllable(e)) item["controllable"] = true;
    doc["events"].push_back(std::move(item));
  }
  json a = json::object();
  if (!g.name().empty()) a["name"] = g.name();
  if (g.initial() != no_state) a["initial"] = g.state_name(g.initial());
  a["states"] = json::array();
  for (state_id s = 0; s < g.num_states(); ++s) {
    json st = {{"name", g.state_name(s)}};
    if (g.chi(s) != 0.0) st["chi"] = g.chi(s);
    if (g.marked(s) != (g.chi(s) != 0.0)) st["marked"] = g.marked(s);
    a["states"].push_back(std::move(st));
  }
  std::vector<unsigned char> used(ev.size(), 0);
  for (const transition& t : g.transitions()) used[t.event] = 1;
  json extra = json::array();
  for (event_id e : g.alphabet())
    if (!used[e]) extra.push_back(ev.name(e));
  if (!extra.empty()) a["alphabet"] = extra;
  a["transitions"] = json::array();
  for (state_id s = 0; s < g.num_states(); ++s) {
    for (const transition& t : g.out(s)) {
      json tr = {g.state_name(s), ev.name(t.event), g.state_name(t.target)};
      if (g.has_costs())
        tr.push_back(g.costs()[static_cast<std::size_t>(&t - g.transitions().data())]);
      a["transitions"].push_back(std::move(tr));
    }
  }
  doc["automata"] = json::array({std::move(a)});
  return doc.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

// Names that need quotes and escapes; with `utf8` false also one that is not UTF-8 (JSON
// only: libyaml reads UTF-8 text alone).
automaton awkward(bool utf8 = true) {
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a", true);
  const event_id q = events->add("quote\"d\\", false);
  const event_id u = events->add("caf\xc3\xa9\x01", false);
  events->add(utf8 ? "blocked" : "blocked\xff", false);  // not UTF-8: U+FFFD in JSON
  automaton_builder b(events, "odd \"name\"");
  const state_id s = b.add_state("yes", 0.25);
  const state_id t = b.add_state("tab\there|x", -1.0);
  const state_id v = b.add_state("1e5", 0.0);
  b.set_marked(v, true);
  b.add_transition(s, a, t, 0.125);
  b.add_transition(s, q, v, 1e-17);
  b.add_transition(t, u, s, 0.3333333333333333);
  b.add_to_alphabet(3);
  b.set_initial(s);
  return std::move(b).build();
}

}  // namespace

TEST(ModelReaders, EveryModelFileReadsAsWithYamlCpp) {
  const auto files = model_files();
  ASSERT_GE(files.size(), 10u);
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    const model legacy = parse_model_yaml_cpp(slurp(f), f.string());
    const model streamed = read_model(f);
    expect_same_model(legacy, streamed);
    // The same text from memory, and through the other syntax.
    if (f.extension() == ".json")
      expect_same_model(legacy, parse_model_json(slurp(f), f.string()));
    else
      expect_same_model(legacy, parse_model_yaml(slurp(f), f.string()));
    if (legacy.components.size() == 1 && legacy.chi_overrides.empty() && legacy.costs.empty()) {
      const automaton& g = legacy.components.front();
      expect_same(g, parse_model_json(to_json_model(g), "back.json").components.front());
      // The JSON musel writes is YAML to libyaml too.
      expect_same(g, parse_model_yaml(to_json_model(g), "back.yaml").components.front());
      expect_same(g, parse_model_yaml(to_yaml(g), "back.yaml").components.front());
    }
  }
}

TEST(ModelReaders, JsonWriterIsByteIdenticalToTheDocumentDump) {
  EXPECT_EQ(to_json_model(awkward(false)), reference_json(awkward(false)));
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const automaton g = random_chain(300, 4, 0.5, 0.99, 0.5, seed);
    EXPECT_EQ(to_json_model(g), reference_json(g));
  }
  const automaton robot = robot_plant();
  EXPECT_EQ(to_json_model(robot), reference_json(robot));
  auto events = std::make_shared<event_table>();
  automaton_builder empty(events, "");
  EXPECT_EQ(to_json_model(std::move(empty).build()),
            reference_json(automaton_builder(events, "").build()));
}

TEST(ModelReaders, AwkwardNamesRoundTripThroughBothSyntaxes) {
  const automaton g = awkward();
  expect_same(g, parse_model_yaml(to_yaml(g), "m.yaml").components.front());
  expect_same(g, parse_model_json(to_json_model(g), "m.json").components.front());
  // JSON replaces the byte that is not UTF-8, nothing else.
  const automaton b = awkward(false);
  const automaton j = parse_model_json(to_json_model(b), "m.json").components.front();
  EXPECT_EQ(j.events().name(3), "blocked\xef\xbf\xbd");
  EXPECT_EQ(j.state_names(), b.state_names());
  EXPECT_EQ(j.name(), b.name());
  // YAML text must be UTF-8 (libyaml checks), so such a name written as YAML is refused when
  // read back, with its location.
  EXPECT_NE(yaml_error(to_yaml(b)).find("m.yaml:"), std::string::npos);
}

TEST(ModelReaders, ChainRoundTripsThroughFilesLargerThanAChunk) {
  const automaton g = random_chain(6000, 10, 0.90, 0.99, 0.3, 7);
  const fs::path dir = fs::temp_directory_path() / "musel-readers-test";
  fs::create_directories(dir);
  for (const char* ext : {".json", ".yaml"}) {
    const fs::path file = dir / (std::string("chain") + ext);
    write_automaton(g, file);
    ASSERT_GT(fs::file_size(file), std::uintmax_t{1} << 21) << ext;  // two chunks at least
    const model m = read_model(file);
    ASSERT_EQ(m.components.size(), 1u);
    const automaton& back = m.components.front();
    // Unnamed states come back named by their index.
    ASSERT_EQ(back.num_states(), g.num_states());
    EXPECT_EQ(back.state_name(4321), "4321");
    EXPECT_TRUE(std::equal(g.transitions().begin(), g.transitions().end(),
                           back.transitions().begin(), back.transitions().end()));
    EXPECT_TRUE(
        std::equal(g.costs().begin(), g.costs().end(), back.costs().begin(), back.costs().end()));
    EXPECT_TRUE(std::equal(g.chi().begin(), g.chi().end(), back.chi().begin(), back.chi().end()));
    EXPECT_EQ(back.initial(), g.initial());
    // Written again, the same bytes.
    std::ostringstream again;
    if (std::string(ext) == ".json")
      write_json_model(again, back);
    else
      write_yaml(again, back);
    EXPECT_EQ(again.str(), slurp(file)) << ext;
  }
  fs::remove_all(dir);
}

TEST(ModelReaders, AnyKeyOrderGivesTheSameAutomaton) {
  const std::string usual = R"(musel: 1
name: m
events: [a, {name: b, controllable: true}]
automata:
  - name: g
    states: [s, {name: t, chi: 0.5}, u]
    initial: s
    alphabet: [b]
    transitions:
      - [s, a, t, 0.5]
      - [t, a, u, 0.25]
      - [u, a, s, 0.125]
)";
  const model expected = parse_model_yaml_cpp(usual, "m.yaml");
  expect_same_model(expected, parse_model_yaml(usual, "m.yaml"));
  // Automata before the events, transitions (unsorted) before the states, initial first.
  const std::string shuffled = R"(automata:
  - transitions:
      - [u, a, s, 0.125]
      - [s, a, t, 0.5]
      - [t, a, u, 0.25]
    initial: s
    alphabet: [b]
    name: g
    states: [s, {chi: 0.5, name: t}, u]
name: m
events: [a, {controllable: true, name: b}]
musel: 1
)";
  expect_same_model(expected, parse_model_yaml(shuffled, "m.yaml"));
  expect_same_model(expected, parse_model_yaml_cpp(shuffled, "m.yaml"));
  const std::string json = R"({"automata": [{"transitions": [["t", "a", "u", 0.25],
    ["u", "a", "s", 0.125], ["s", "a", "t", 0.5]], "states": ["s", {"name": "t", "chi": 0.5},
    "u"], "name": "g", "alphabet": ["b"], "initial": "s"}], "events": ["a",
    {"name": "b", "controllable": true}], "name": "m", "musel": 1})";
  expect_same_model(expected, parse_model_json(json, "m.json"));
  // Errors found late are still located, and reported in file order.
  EXPECT_EQ(yaml_error("automata:\n  - {name: g, initial: s, transitions: [[s, zzzz, s]], "
                       "states: [s]}\nevents: [a]\nmusel: 1\n"),
            "m.yaml:2:45: unknown event 'zzzz' (events are declared in the top-level 'events:' "
            "list)");
  EXPECT_EQ(yaml_error("musel: 1\nevents: [a]\nautomata:\n  - initial: s\n    transitions: [[s, "
                       "a, tt]]\n    states: [s, t]\n    name: g\n"),
            "m.yaml:5:26: unknown state 'tt' in automaton 'g' (did you mean 't'?)");
}

TEST(ModelReaders, RepeatedTransitionsAcrossRowsAreChecked) {
  // A source state listed again after another: the pending path, same checks.
  EXPECT_EQ(yaml_error("musel: 1\nevents: [a]\nautomata:\n  - name: g\n    initial: s\n    "
                       "states: [s, t]\n    transitions:\n      - [s, a, t]\n      - [t, a, s]\n"
                       "      - [s, a, s]\n"),
            "m.yaml:10:9: nondeterministic: state 's' has two transitions on event 'a' (to 't' "
            "at line 8 and to 's')");
  // The same transition twice counts once, with or without other rows between.
  const model m = parse_model_yaml(
      "musel: 1\nevents: [a]\nautomata:\n  - name: g\n    initial: "
      "s\n    states: [s, t]\n    transitions:\n      - [s, a, t]\n"
      "      - [t, a, s]\n      - [s, a, t]\n",
      "m.yaml");
  EXPECT_EQ(m.components.front().num_transitions(), 2u);
}

TEST(ModelReaders, JsonSyntaxErrorsAreLocated) {
  EXPECT_EQ(json_error("{\"musel\": 1,\n \"events\": [\"a\",],\n}"),
            "m.json:2:17: malformed JSON: expected a value, got ']'");
  EXPECT_EQ(json_error("{\"musel\" 1}"), "m.json:1:10: malformed JSON: expected ':' after the key");
  EXPECT_EQ(json_error("{\"musel\": 1, \"events\": [\"a\\q\"]}"),
            "m.json:1:27: malformed JSON: invalid escape \\'q' in a string");
  EXPECT_EQ(json_error("{\"musel\": 1, \"name\": \"a\nb\"}"),
            "m.json:1:24: malformed JSON: a string ends at the end of the line (a newline in a "
            "string is written \\n)");
  EXPECT_EQ(json_error("{\"musel\": 01}"), "m.json:1:11: malformed JSON: malformed number '01'");
  EXPECT_EQ(json_error("{\"musel\": NaN}"),
            "m.json:1:11: malformed JSON: expected a value, got 'N'");
  EXPECT_EQ(json_error("{\"musel\": 1} x"),
            "m.json:1:14: malformed JSON: unexpected text after the end of the JSON document");
  EXPECT_EQ(json_error("{\"musel\": 1, \"events\": [\n  [\"a\""),
            "m.json:2:7: malformed JSON: unexpected end of the input: the array opened at line 2, "
            "column 3 is not closed");
  EXPECT_EQ(json_error("{\"musel\": 1, \"musel\": 1, \"events\": [], \"automata\": [{\"states\": "
                       "[]}]}"),
            "m.json:1:14: duplicate key 'musel' (first given at line 1)");
  EXPECT_EQ(json_error("{\"musel\": 1, \"events\": [{\"name\": \"a\", \"controllable\": 1}], "
                       "\"automata\": [{\"states\": []}]}"),
            "m.json:1:55: expected true or false for 'controllable', got '1'");
  EXPECT_EQ(json_error("{\"musel\": 1, \"events\": [], \"automata\": [{\"initial\": \"s\", "
                       "\"states\": [{\"name\": \"s\", \"chi\": \"0.5\"}]}]}"),
            "m.json:1:90: expected a number for chi, got the string '0.5'");
  EXPECT_EQ(json_error("  \n "),
            "m.json:1:1: empty model: expected a map with the keys musel, name, events and "
            "automata");
  EXPECT_EQ(json_error("[1]"),
            "m.json:1:1: a model file is a map with the keys musel, name, events and automata; "
            "got a list");
  // Escapes decode to UTF-8, surrogate pairs included.
  const model m = parse_model_json(
      "{\"musel\": 1, \"events\": [\"\\u00e9\\ud83d\\ude00\\/\"], \"automata\": [{\"initial\": "
      "\"s\", \"states\": [\"s\"]}]}",
      "m.json");
  EXPECT_EQ(m.events->name(0), "\xc3\xa9\xf0\x9f\x98\x80/");
  EXPECT_NE(json_error("{\"musel\": 1, \"name\": \"\\ud83d\"}"), "(no error)");
}

TEST(ModelReaders, DeepNestingIsRefusedWithALocatedError) {
  EXPECT_EQ(json_error("{\"musel\": 1, \"events\": " + std::string(20000, '[')),
            "m.json:1:10023: malformed JSON: nesting deeper than 10000 levels");
  const std::string yaml = yaml_error("musel: 1\nevents: " + std::string(20000, '['));
  EXPECT_NE(yaml.find("m.yaml:2:"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("nesting deeper than 10000 levels"), std::string::npos) << yaml;
}

TEST(ModelReaders, TruncatedTextIsALocatedErrorAtEveryCut) {
  const automaton g = random_chain(20, 3, 0.5, 0.9, 0.5, 3);
  const std::string json = to_json_model(g);
  std::size_t cuts = 0;
  for (std::size_t cut = 0; cut + 2 < json.size(); cut += 7, ++cuts) {
    try {
      parse_model_json(json.substr(0, cut), "m.json");
      FAIL() << "a JSON text cut at " << cut << " was read";
    } catch (const parse_error& e) {
      ASSERT_FALSE(e.diagnostics().empty());
      EXPECT_GE(e.diagnostics().front().line, 1) << cut;
    }
  }
  EXPECT_GT(cuts, 100u);
  // YAML: a cut at a line end can leave a smaller valid model; any other answer is a located
  // error.
  const std::string yaml = to_yaml(g);
  std::size_t errors = 0;
  for (std::size_t cut = 0; cut < yaml.size(); cut += 5) {
    try {
      parse_model_yaml(yaml.substr(0, cut), "m.yaml");
    } catch (const parse_error& e) {
      ++errors;
      ASSERT_FALSE(e.diagnostics().empty());
      EXPECT_GE(e.diagnostics().front().line, 1) << cut;
    }
  }
  EXPECT_GT(errors, 50u);
}

TEST(ModelReaders, AliasesAreReplayedCyclesAndBombsRefused) {
  // An anchored states list and an anchored name, used again.
  const model m = parse_model_yaml(R"(musel: 1
events: [a, b]
automata:
  - name: p
    initial: &s0 s
    states: &st [s, {name: t, chi: 0.5}]
    transitions: [[*s0, a, t]]
  - name: q
    initial: *s0
    states: *st
    transitions: [[t, b, *s0]]
)",
                                   "m.yaml");
  ASSERT_EQ(m.components.size(), 2u);
  EXPECT_EQ(m.components[1].state_names(), (std::vector<std::string>{"s", "t"}));
  EXPECT_EQ(m.components[1].chi(1), 0.5);
  EXPECT_EQ(m.components[1].initial(), 0u);
  EXPECT_EQ(yaml_error("musel: 1\nevents: &e [*e]\nautomata: [{states: []}]\n"),
            "m.yaml:2:13: alias *e refers to a node that contains it (cyclic aliases are not "
            "supported)");
  EXPECT_EQ(yaml_error("musel: 1\nevents: *nothing\n"),
            "m.yaml:2:9: malformed YAML: alias *'nothing' refers to no anchor");
  std::string bomb = "musel: 1\nchi: &x0 [a, a, a, a, a, a, a, a, a, a]\n";
  for (int i = 1; i < 9; ++i) {
    bomb += "name: &x" + std::to_string(i) + " [";
    for (int j = 0; j < 10; ++j) bomb += (j ? ", *x" : "*x") + std::to_string(i - 1);
    bomb += "]\n";
  }
  const std::string message = yaml_error(bomb + "events: *x8\n");
  EXPECT_NE(message.find("aliases expand to more than 1000000 nodes"), std::string::npos)
      << message;
}

TEST(ModelReaders, StreamedFileWriteLeavesNothingOnError) {
  const fs::path dir = fs::temp_directory_path() / "musel-readers-write";
  fs::create_directories(dir);
  const fs::path file = dir / "m.yaml";
  write_file_atomically(file, std::string("old\n"));
  EXPECT_THROW(write_file_atomically(file,
                                     [](std::ostream& out) {
                                       out << std::string(3 << 20, 'x');
                                       throw std::runtime_error("stop");
                                     }),
               std::runtime_error);
  EXPECT_EQ(slurp(file), "old\n");
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1u);
  // An automaton that cannot be written: the file keeps its old text.
  auto events = std::make_shared<event_table>();
  automaton_builder b(events, "g");
  b.add_state("s");
  EXPECT_THROW(write_automaton(std::move(b).build(), file), model_error);
  EXPECT_EQ(slurp(file), "old\n");
  fs::remove_all(dir);
}

TEST(ModelReaders, IndexNamesMixedWithOtherNames) {
  // States named by their indices first (no name table), then other names: the table is
  // built on the way; and names that are indices out of place.
  for (const char* states :
       {"[\"0\", \"1\", a, \"2\", \"07\"]", "[\"1\", \"0\", \"2\", a, \"07\"]"}) {
    const std::string text = std::string(
                                 "musel: 1\nevents: [e, f]\nautomata:\n  - name: g\n    "
                                 "initial: \"0\"\n    states: ") +
                             states +
                             "\n    transitions:\n      - [\"0\", e, a]\n      - [a, f, \"2\"]\n"
                             "      - [\"2\", e, \"07\"]\n      - [\"07\", f, \"1\"]\n";
    SCOPED_TRACE(states);
    expect_same_model(parse_model_yaml_cpp(text, "m.yaml"), parse_model_yaml(text, "m.yaml"));
  }
  EXPECT_EQ(yaml_error("musel: 1\nevents: [e]\nautomata:\n  - {name: g, initial: \"0\", states: "
                       "[\"0\", \"1\"], transitions: [[\"0\", e, \"2\"]]}\n"),
            "m.yaml:4:72: unknown state '2' in automaton 'g' (did you mean '0'?)");
}
