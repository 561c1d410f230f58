// The libFAUDES corpus (shared/corpus/faudes): every .gen file read by musel must give the
// figures libFAUDES computes for it (expected.json), and the composition and synthesis cases
// must give libFAUDES's results. One test per file and per case.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "musel/compose/compose.hpp"
#include "musel/compose/reachability.hpp"
#include "musel/error.hpp"
#include "musel/io/gen.hpp"
#include "musel/supcon/supcon.hpp"

#include "support/fixtures.hpp"

using namespace musel;
using namespace musel::fixtures;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path corpus = shared_dir() / "corpus" / "faudes";

const json& expected() {
  static const json j = [] {
    std::ifstream in(corpus / "expected.json");
    if (!in) throw std::runtime_error("cannot open " + (corpus / "expected.json").string());
    return json::parse(in);
  }();
  return j;
}

// Without the corpus (a checkout without ../shared) the parameterised tests have no
// parameters (GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST below) and the FaudesCorpus tests
// skip, naming where they looked, or fail where CI or MUSEL_REQUIRE_SHARED is set
// (shared_dir_or_skip). The parameters are listed when test discovery runs the binary, so
// listing them never throws: a corpus that cannot be read gives no parameters, and
// FaudesCorpus.IsThere and EveryFileHasExpectedFigures fail on it.
bool corpus_present() {
  std::error_code ec;
  return fs::is_directory(corpus / "gen", ec) && fs::exists(corpus / "expected.json", ec);
}

std::vector<std::string> gen_files() {
  std::vector<std::string> names;
  if (!corpus_present()) return names;
  std::error_code ec;
  for (fs::directory_iterator it(corpus / "gen", ec), end; !ec && it != end; it.increment(ec))
    if (it->path().extension() == ".gen") names.push_back(it->path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<std::string> case_names() {
  std::vector<std::string> names;
  if (!corpus_present()) return names;
  try {
    for (const auto& c : expected().at("cases")) names.push_back(c.at("name"));
  } catch (const std::exception&) {
    return {};
  }
  return names;
}

// The tests of the corpus need shared/corpus/faudes: without it they skip (or fail, under CI).
template <class Base>
class corpus_test : public Base {
 protected:
  void SetUp() override { shared_dir_or_skip("corpus/faudes"); }
};

const json& find_case(const std::string& name) {
  for (const auto& c : expected()["cases"])
    if (c["name"] == name) return c;
  throw std::runtime_error("no case " + name);
}

// "syn_5_planta.gen" gives Syn5PlantaGen.
std::string test_name(const testing::TestParamInfo<std::string>& info) {
  return param_name(info.param);
}

automaton read(const std::string& file) {
  return read_gen((corpus / "gen" / file).string());
}

// A state as expected.json writes it: its name, or #k (libFAUDES index k) when it has none.
// musel's unnamed automata keep libFAUDES's index order, so state s is #(s+1).
std::string shown(const automaton& g, state_id s) {
  return g.has_state_names() ? g.state_name(s) : "#" + std::to_string(s + 1);
}

std::vector<std::string> controllable_names(const automaton& g) {
  std::vector<std::string> out;
  for (event_id e : g.alphabet())
    if (g.events().controllable(e)) out.push_back(g.events().name(e));
  std::sort(out.begin(), out.end());
  return out;
}

std::set<std::string> alphabet_names(const automaton& g) {
  std::set<std::string> out;
  for (event_id e : g.alphabet()) out.insert(g.events().name(e));
  return out;
}

void expect_figures(const automaton& g, const json& fig, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(g.num_states(), fig["states"].get<std::size_t>());
  EXPECT_EQ(g.num_transitions(), fig["transitions"].get<std::size_t>());
  if (fig.contains("events")) {
    EXPECT_EQ(g.alphabet().size(), fig["events"].get<std::size_t>());
  }
  if (fig.contains("initial")) {
    EXPECT_EQ(g.initial() == no_state ? 0u : 1u, fig["initial"].get<std::size_t>());
  }
  if (fig.contains("marked")) {
    EXPECT_EQ(g.num_marked(), fig["marked"].get<std::size_t>());
  }
  if (fig.contains("deterministic")) {
    EXPECT_TRUE(fig["deterministic"].get<bool>());
  }
}

std::array<std::string, 3> triple(const json& t) {
  return {t[0].get<std::string>(), t[1].get<std::string>(), t[2].get<std::string>()};
}

// Whether the detail lists a state with two successors under one event.
bool detail_nondeterministic(const json& detail) {
  std::set<std::pair<std::string, std::string>> seen;
  std::set<std::array<std::string, 3>> distinct;
  for (const auto& t : detail["transitions"]) distinct.insert(triple(t));
  for (const auto& t : distinct)
    if (!seen.insert({t[0], t[1]}).second) return true;
  return false;
}

// The structure of an automaton by names, for comparing a round trip.
struct structure {
  std::string name;
  std::vector<std::string> states;
  std::vector<std::array<std::string, 3>> transitions;
  std::string initial;
  std::vector<std::string> marked;
  std::set<std::string> alphabet;
  std::vector<std::string> controllable;
  bool named;
  friend bool operator==(const structure&, const structure&) = default;
};

structure structure_of(const automaton& g) {
  structure s;
  s.name = g.name();
  s.named = g.has_state_names();
  for (state_id q = 0; q < g.num_states(); ++q) {
    s.states.push_back(g.state_name(q));
    if (g.marked(q)) s.marked.push_back(g.state_name(q));
    for (const auto& t : g.out(q))
      s.transitions.push_back({g.state_name(q), g.events().name(t.event), g.state_name(t.target)});
  }
  s.initial = g.initial() == no_state ? "" : g.state_name(g.initial());
  s.alphabet = alphabet_names(g);
  s.controllable = controllable_names(g);
  return s;
}

// ---------------------------------------------------------------------------------------
// Files

class FaudesCorpus : public corpus_test<testing::Test> {};
class FaudesFile : public corpus_test<testing::TestWithParam<std::string>> {};

TEST_F(FaudesCorpus, IsThere) {
  EXPECT_TRUE(fs::is_directory(corpus / "gen")) << corpus << " has no gen/ folder";
  EXPECT_TRUE(fs::exists(corpus / "expected.json")) << corpus << " has no expected.json";
  EXPECT_FALSE(gen_files().empty()) << "no .gen files in " << corpus / "gen";
  EXPECT_FALSE(case_names().empty()) << (corpus / "expected.json") << " lists no cases "
                                     << "(or cannot be read)";
}

TEST_F(FaudesCorpus, EveryFileHasExpectedFigures) {
  const auto files = gen_files();
  ASSERT_EQ(files.size(), 40u);
  for (const auto& f : files) EXPECT_TRUE(expected()["files"].contains(f)) << f;
  EXPECT_EQ(expected()["files"].size(), files.size());
}

TEST_P(FaudesFile, MatchesLibfaudes) {
  const std::string file = GetParam();
  const json& x = expected()["files"][file];
  const bool several_initial = x["initial"].get<int>() > 1;
  const bool nondeterministic_transitions =
      x.contains("detail") ? detail_nondeterministic(x["detail"])
                           : !x["deterministic"].get<bool>() && !several_initial;

  if (several_initial || nondeterministic_transitions) {
    // musel's automata are deterministic with at most one initial state: the reader must
    // refuse, naming every cause.
    try {
      (void)read(file);
      FAIL() << "expected a parse_error";
    } catch (const parse_error& e) {
      const std::string what = e.what();
      if (nondeterministic_transitions) {
        EXPECT_NE(what.find("nondeterministic: state '"), std::string::npos) << what;
        EXPECT_NE(what.find("musel needs deterministic automata"), std::string::npos) << what;
      }
      if (several_initial) {
        EXPECT_NE(what.find(std::to_string(x["initial"].get<int>()) + " initial states"),
                  std::string::npos)
            << what;
      }
      for (const auto& d : e.diagnostics()) {
        EXPECT_NE(d.file.find(file), std::string::npos);
        EXPECT_GT(d.line, 0);
        EXPECT_GT(d.column, 0);
      }
    }
    return;
  }

  const automaton g = read(file);
  EXPECT_EQ(g.num_states(), x["states"].get<std::size_t>());
  EXPECT_EQ(g.num_transitions(), x["transitions"].get<std::size_t>());
  EXPECT_EQ(g.alphabet().size(), x["events"].get<std::size_t>());
  EXPECT_EQ(controllable_names(g), x["controllable"].get<std::vector<std::string>>());
  EXPECT_EQ(g.initial() == no_state ? 0 : 1, x["initial"].get<int>());
  EXPECT_EQ(g.num_marked(), x["marked"].get<std::size_t>());
  for (state_id s = 0; s < g.num_states(); ++s) EXPECT_EQ(g.chi(s), 0.0);

  const automaton acc = accessible(g).result;
  EXPECT_EQ(acc.num_states(), x["accessible"]["states"].get<std::size_t>());
  EXPECT_EQ(acc.num_transitions(), x["accessible"]["transitions"].get<std::size_t>());
  const automaton tr = trim(g).result;
  EXPECT_EQ(tr.num_states(), x["trim"]["states"].get<std::size_t>());
  EXPECT_EQ(tr.num_transitions(), x["trim"]["transitions"].get<std::size_t>());

  if (x.contains("detail")) {
    const json& d = x["detail"];
    std::vector<std::string> initial, marked;
    std::vector<std::array<std::string, 3>> transitions;
    if (g.initial() != no_state) initial.push_back(shown(g, g.initial()));
    for (state_id s = 0; s < g.num_states(); ++s) {
      if (g.marked(s)) marked.push_back(shown(g, s));
      for (const auto& t : g.out(s))
        transitions.push_back({shown(g, s), g.events().name(t.event), shown(g, t.target)});
    }
    std::sort(marked.begin(), marked.end());
    std::sort(transitions.begin(), transitions.end());
    EXPECT_EQ(initial, d["initial"].get<std::vector<std::string>>());
    EXPECT_EQ(marked, d["marked"].get<std::vector<std::string>>());
    std::vector<std::array<std::string, 3>> want;
    for (const auto& t : d["transitions"]) want.push_back(triple(t));
    EXPECT_EQ(transitions, want);
  }

  // What musel writes, it (and libFAUDES) reads back as the same generator.
  const automaton back = parse_gen(to_gen(g), file + " (written back)");
  EXPECT_TRUE(structure_of(back) == structure_of(g));
}

INSTANTIATE_TEST_SUITE_P(Corpus, FaudesFile, testing::ValuesIn(gen_files()), test_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(FaudesFile);

// ---------------------------------------------------------------------------------------
// Cases

// g over a new event table: its events with the controllable set `controllable`, plus the
// events `extra`, self-looped at every state (libFAUDES's InvProject).
automaton extended(const automaton& g, const std::set<std::string>& extra,
                   const std::set<std::string>& controllable) {
  auto table = std::make_shared<event_table>();
  std::vector<event_id> map(g.events().size());
  for (event_id e = 0; e < g.events().size(); ++e)
    map[e] = table->add(g.events().name(e), controllable.count(g.events().name(e)) > 0);
  std::vector<event_id> loops;
  for (const auto& name : extra) loops.push_back(table->add(name, controllable.count(name) > 0));
  automaton_builder b(table, g.name());
  for (state_id s = 0; s < g.num_states(); ++s) {
    b.add_state(g.has_state_names() ? g.state_name(s) : std::string());
    b.set_marked(s, g.marked(s));
  }
  for (event_id e : g.alphabet()) b.add_to_alphabet(map[e]);
  for (state_id s = 0; s < g.num_states(); ++s) {
    for (const auto& t : g.out(s)) b.add_transition(s, map[t.event], t.target);
    for (event_id e : loops) b.add_transition(s, e, s);
  }
  if (g.initial() != no_state) b.set_initial(g.initial());
  return std::move(b).build();
}

// Folds files with musel's composition (one file is used as it is). With `harmonise`, an event
// is made controllable in every part when one file gives it +C+: a .gen file without +C+ says
// nothing about controllability, but reads as uncontrollable, and compose refuses parts that
// disagree. libFAUDES's Parallel ignores controllability altogether.
automaton fold(const json& files, bool harmonise = false) {
  std::vector<automaton> parts;
  for (const auto& f : files) parts.push_back(read(f.get<std::string>()));
  if (parts.size() == 1) return std::move(parts.front());
  if (harmonise) {
    std::set<std::string> controllable;
    for (const auto& p : parts)
      for (const auto& name : controllable_names(p)) controllable.insert(name);
    for (auto& p : parts) p = extended(p, {}, controllable);
  }
  std::vector<const automaton*> ptrs;
  for (const auto& p : parts) ptrs.push_back(&p);
  return compose(std::span<const automaton* const>(ptrs)).plant;
}

std::set<std::string> difference(const std::set<std::string>& a, const std::set<std::string>& b) {
  std::set<std::string> out;
  std::set_difference(a.begin(), a.end(), b.begin(), b.end(), std::inserter(out, out.end()));
  return out;
}

bool parses(const json& files) {
  for (const auto& f : files) {
    try {
      (void)read(f.get<std::string>());
    } catch (const parse_error&) {
      return false;
    }
  }
  return true;
}

class FaudesCase : public corpus_test<testing::TestWithParam<std::string>> {};

TEST_P(FaudesCase, MatchesLibfaudes) {
  const json& c = find_case(GetParam());
  const std::string op = c["op"];

  if (op == "parallel") {
    if (!parses(c["inputs"])) {
      // The inputs are nondeterministic or have several initial states: musel cannot hold
      // them, so the case checks that the reader refuses every such input.
      for (const auto& f : c["inputs"]) {
        const json& x = expected()["files"][f.get<std::string>()];
        if (x["deterministic"].get<bool>()) continue;
        EXPECT_THROW((void)read(f.get<std::string>()), parse_error) << f;
      }
      EXPECT_FALSE(c["result"]["deterministic"].get<bool>());
      return;
    }
    expect_figures(fold(c["inputs"], true), c["result"], "parallel result");
    return;
  }

  ASSERT_EQ(op, "supcon");
  automaton plant = fold(c["plant"]);
  const automaton spec = fold(c["spec"]);
  expect_figures(plant, c["plant_composed"], "plant composed");
  expect_figures(spec, c["spec_composed"], "spec composed");

  const auto want_controllable = c["controllable"].get<std::vector<std::string>>();
  const std::set<std::string> controllable(want_controllable.begin(), want_controllable.end());
  const std::set<std::string> spec_only = difference(alphabet_names(spec), alphabet_names(plant));
  const std::set<std::string> plant_only = difference(alphabet_names(plant), alphabet_names(spec));

  if (c.contains("error")) {
    // libFAUDES refuses different alphabets. musel self-loops in the spec the plant events it
    // does not mention, so a spec over a sub-alphabet is accepted; a spec event the plant
    // does not have is a model_error.
    if (!spec_only.empty()) {
      EXPECT_THROW((void)supcon(plant, spec), model_error);
      return;
    }
    const supcon_result plain = supcon(plant, spec);
    // The same as self-looping by hand (InvProject of the spec).
    const automaton spec_loops = extended(spec, plant_only, {});
    const supcon_result by_hand = supcon(plant, spec_loops);
    EXPECT_EQ(plain.supervisor.num_states(), by_hand.supervisor.num_states());
    EXPECT_EQ(plain.supervisor.num_transitions(), by_hand.supervisor.num_transitions());
    // With the controllable events of the InvProject variant of this case, libFAUDES's result.
    for (const auto& other : expected()["cases"]) {
      if (other["op"] != "supcon" || !other.value("invproject", false) ||
          other["plant"] != c["plant"] || other["spec"] != c["spec"])
        continue;
      const auto names = other["controllable"].get<std::vector<std::string>>();
      const automaton p = extended(plant, {}, std::set<std::string>(names.begin(), names.end()));
      expect_figures(supcon(p, spec).supervisor, other["result"], other["name"]);
    }
    return;
  }

  // The controllable events of the case (where the files carry no +C+, the tutorial's list),
  // and with invproject the plant extended by the events only the spec has. The spec needs
  // no InvProject: musel's supcon self-loops the events it does not mention.
  if (controllable_names(plant) != want_controllable || !spec_only.empty()) {
    ASSERT_TRUE(c["invproject"].get<bool>() || spec_only.empty());
    plant = extended(plant, spec_only, controllable);
  }
  EXPECT_EQ(controllable_names(plant), want_controllable);
  if (c["invproject"].get<bool>()) {
    expect_figures(plant, c["plant_invprojected"], "plant invprojected");
    expect_figures(extended(spec, difference(alphabet_names(plant), alphabet_names(spec)), {}),
                   c["spec_invprojected"], "spec invprojected");
  }
  const supcon_result r = supcon(plant, spec);
  expect_figures(r.supervisor, c["result"], "supervisor");
  // libFAUDES returns the supervisor trim; so must musel.
  EXPECT_EQ(trim(r.supervisor).result.num_states(), r.supervisor.num_states());
  EXPECT_EQ(r.plant_state.size(), r.supervisor.num_states());
  EXPECT_EQ(r.spec_state.size(), r.supervisor.num_states());
}

INSTANTIATE_TEST_SUITE_P(Corpus, FaudesCase, testing::ValuesIn(case_names()), test_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(FaudesCase);

}  // namespace
