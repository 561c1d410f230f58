// `musel paper` (docs/paper.md): same seed same report, different seeds same conclusions, the
// files and the JSON contract.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>

#include "musel/error.hpp"
#include "musel/io/traces.hpp"
#include "musel/robot/report/paper.hpp"
#include "robot/report/gnuplot.hpp"

#include "support/fixtures.hpp"

using namespace musel;
using namespace musel::fixtures;
namespace fs = std::filesystem;

namespace {

// The report without its wall-clock lines (docs/paper.md: every timing is on a line that says
// "wall time").
std::string without_timings(const std::string& text) {
  std::istringstream in(text);
  std::string line, out;
  while (std::getline(in, line))
    if (line.find("wall time") == std::string::npos) out += line + '\n';
  return out;
}

paper_options options_for(std::uint64_t seed, const fs::path& out = {}) {
  paper_options o;
  o.robot_dir = robot_dir();
  o.out = out;
  o.seed = seed;
  return o;
}

// ctest runs every test in its own process, possibly at the same time: each test writes to a
// folder of its own.
const paper_result& default_run() {
  static const paper_result r = [] {
    paper_options o = options_for(2004);
    o.figures = false;
    return run_paper(o);
  }();
  return r;
}

}  // namespace

TEST(Paper, TheSameSeedGivesTheSameReportAndFiles) {
  const fs::path dir_a = scratch_dir("same-a");
  const paper_result a = run_paper(options_for(2004, dir_a));
  const fs::path dir_b = scratch_dir("same-b");
  paper_options ob = options_for(2004, dir_b);
  ob.threads = 1;  // the results do not depend on the threads
  const paper_result b = run_paper(ob);
  EXPECT_EQ(a.files, b.files);
  for (const auto& f : a.files) {
    if (f.size() > 4 && f.substr(f.size() - 4) == ".png") continue;
    if (f == "report.md" || f == "table4.csv") {
      EXPECT_EQ(without_timings(read_file(dir_a / f)), without_timings(read_file(dir_b / f))) << f;
    } else {
      EXPECT_EQ(read_file(dir_a / f), read_file(dir_b / f)) << f;
    }
  }
  // The timings really are confined to those lines.
  EXPECT_NE(read_file(dir_a / "report.md").find("wall time in all"), std::string::npos);
  EXPECT_EQ(without_timings(paper_tables_text(a)), without_timings(paper_tables_text(b)));
  EXPECT_EQ(read_file(dir_a / "report.md"), a.report);
}

TEST(Paper, ARunRemovesWhatThePreviousRunWroteAndNothingElse) {
  // The previous run's manifest lists an Enki file this run does not write, a file outside
  // the folder and a folder; a file of the user's is not in it.
  const fs::path dir = scratch_dir() / "out";
  fs::create_directories(dir / "enki-supervisors");
  for (const char* f : {"enki-table3.csv", "enki-supervisors/S1.json", "mine.txt"})
    std::ofstream(dir / f) << "old\n";
  std::ofstream(dir.parent_path() / "outside.txt") << "keep\n";
  std::ofstream(dir / "manifest.txt")
      << "# an older run\nreport.md\nenki-table3.csv\nenki-supervisors/S1.json\n../outside.txt\n"
         "enki-supervisors\n";
  paper_options o = options_for(2004, dir);
  o.adaptation = false;
  const paper_result r = run_paper(o);
  EXPECT_FALSE(fs::exists(dir / "enki-table3.csv"));
  EXPECT_FALSE(fs::exists(dir / "enki-supervisors"));  // left empty: removed
  EXPECT_TRUE(fs::exists(dir / "mine.txt"));
  EXPECT_TRUE(fs::exists(dir.parent_path() / "outside.txt"));
  const std::string manifest = read_file(dir / "manifest.txt");
  EXPECT_NE(manifest.find("\nreport.md\n"), std::string::npos);
  EXPECT_NE(manifest.find("\ntable2.csv\n"), std::string::npos);
  EXPECT_EQ(manifest.find("enki-"), std::string::npos);
  EXPECT_NE(std::find(r.files.begin(), r.files.end(), "manifest.txt"), r.files.end());
}

TEST(Paper, WritesEveryFileAndTheReportLinksThem) {
  const fs::path dir = scratch_dir();
  const paper_result r = run_paper(options_for(2004, dir));
  for (const char* f :
       {"report.md", "table2.csv", "table3.csv", "table4.csv", "cumulative.csv", "qlearning.csv",
        "identification.csv", "costs.csv", "cumulative.gp", "qlearning.gp", "identification.gp"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  if (detail::find_program("gnuplot")) {
    for (const char* f : {"cumulative.png", "qlearning.png", "identification.png"}) {
      EXPECT_TRUE(fs::exists(dir / f)) << f;
      EXPECT_EQ(read_file(dir / f).substr(1, 3), "PNG") << f;
      EXPECT_NE(r.report.find(std::string("](") + f + ")"), std::string::npos) << f;
    }
    EXPECT_TRUE(r.warnings.empty());
  }
  for (const auto& e : fs::directory_iterator(dir))  // no temporary left behind
    EXPECT_NE(e.path().filename().string().front(), '.') << e.path();
  EXPECT_EQ(read_file(dir / "table2.csv").substr(0, 16), "k,paper,optimal\n");
  EXPECT_EQ(read_file(dir / "table3.csv").substr(0, 40),
            "item,G,S1,S2,S*,optimal,Q-learning\nstate");
  // Table II: both rules start from the plant and end at μ*; the report says why the
  // published column is on another scale (4.1663 / 0.8662), and shows no accuracy above 1.
  EXPECT_NE(r.report.find("This run's μ is about 4.8 times the published one because the model "
                          "differs, not the method"),
            std::string::npos);
  EXPECT_NE(r.report.find("fewest visits 1 (no Hoeffding accuracy at confidence 0.95: too few "
                          "visits, the bound at 1 is 1.3581)"),
            std::string::npos);
  ASSERT_FALSE(r.optimal_rule.iterations.empty());
  EXPECT_DOUBLE_EQ(r.paper_rule.iterations.front().mu_initial,
                   r.optimal_rule.iterations.front().mu_initial);
  EXPECT_DOUBLE_EQ(r.optimal_rule.iterations.back().mu_initial, r.mu_star);
  EXPECT_EQ(r.plant_states, 92u);
  EXPECT_EQ(r.plant_events, 21u);
  EXPECT_EQ(r.supervisors.size(), 6u);
  EXPECT_EQ(r.ev.rows.size(), 6u);
}

TEST(Paper, DifferentSeedsReachTheSameConclusions) {
  for (std::uint64_t seed : {7u, 31u}) {
    paper_options o = options_for(seed);
    o.figures = false;
    const paper_result r = run_paper(o);
    SCOPED_TRACE("seed " + std::to_string(seed));
    EXPECT_TRUE(r.optimum_is_best);
    double opt_mu = 0.0, opt_cum = 0.0, best_cum = -1e300, null_mu = 0.0;
    for (const auto& s : r.supervisors) {
      if (s.key == "optimal") opt_mu = s.mu_initial, opt_cum = s.stats.cumulative_performance();
      if (s.key == "null") null_mu = s.mu_initial;
      best_cum = std::max(best_cum, s.stats.cumulative_performance());
    }
    for (const auto& s : r.supervisors) {
      EXPECT_LE(s.mu_initial, opt_mu + 1e-9) << s.name;
      EXPECT_GE(s.mu_initial, null_mu - 1e-9) << s.name;  // every supervisor beats the open plant
    }
    // Over the missions the optimum beats the open plant and the hand-written supervisors; S*
    // and Q-learning's policy may tie or edge it in a few missions where they differ (the
    // allowance is 2% of the best).
    for (const auto& s : r.supervisors)
      if (s.key == "null" || s.key == "S1" || s.key == "S2") {
        EXPECT_GT(opt_cum, s.stats.cumulative_performance()) << s.name;
      }
    EXPECT_GE(opt_cum, 0.98 * best_cum);
    // Q-learning ends closer to μ* than it started and within 5%.
    EXPECT_LT(r.learning.curve.back().gap, r.learning.curve.front().gap);
    EXPECT_LT(r.learning.curve.back().gap, 0.05);
    EXPECT_TRUE(r.files.empty());
  }
}

TEST(Paper, WithoutGnuplotTheCsvsAreStillWritten) {
  const fs::path dir = scratch_dir();
  paper_options o = options_for(5, dir);
  o.gnuplot = "/nonexistent/gnuplot";
  o.identify_missions = 200;
  o.evaluate_missions = 50;
  o.learning.missions = 300;
  const paper_result r = run_paper(o);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings.front().find("was not found"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "cumulative.csv"));
  EXPECT_TRUE(fs::exists(dir / "cumulative.gp"));
  EXPECT_FALSE(fs::exists(dir / "cumulative.png"));
  EXPECT_NE(r.report.find("was not found"), std::string::npos);
  EXPECT_EQ(r.report.find("](cumulative.png)"), std::string::npos);
}

TEST(Paper, BadInputsAreReported) {
  paper_options o = options_for(1);
  o.robot_dir = robot_dir() / "missing";
  EXPECT_THROW(run_paper(o), parse_error);
  o = options_for(1);
  o.evaluate_missions = 0;
  EXPECT_THROW(run_paper(o), model_error);
  o = options_for(1);
  o.learning.learning_rate_exponent = 2.0;
  EXPECT_THROW(run_paper(o), model_error);
}

TEST(Paper, TheJsonOutputHasTheDocumentedKeys) {
  const fs::path cli = musel_binary();
  if (!fs::exists(cli)) GTEST_SKIP() << "the musel tool is not built (MUSEL_BUILD_TOOLS=OFF)";
  const fs::path dir = scratch_dir("out");
  const fs::path out = dir.parent_path() / "paper.json";
  const std::string cmd = cli.string() + " paper --json -q --no-figures --robot '" +
                          robot_dir().string() + "' --out '" + dir.string() + "' > '" +
                          out.string() + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const auto j = nlohmann::json::parse(read_file(out));
  EXPECT_EQ(j["plant"]["states"], 92);
  EXPECT_EQ(j["plant"]["events"], 21);
  EXPECT_TRUE(j["plant"]["transitions"].is_number_integer());
  for (const char* k : {"null", "S1", "S2", "S*", "optimal", "Q-learning"}) {
    ASSERT_TRUE(j["supervisors"].contains(k)) << k;
    for (const char* f : {"states", "mu_initial", "missions", "cumulative"})
      EXPECT_TRUE(j["supervisors"][k].contains(f)) << k << "." << f;
    EXPECT_EQ(j["supervisors"][k]["missions"], 400);
  }
  EXPECT_EQ(j["supervisors"]["S1"]["states"], 63);
  EXPECT_EQ(j["supervisors"]["S2"]["states"], 28);
  const paper_result& r = default_run();
  EXPECT_DOUBLE_EQ(j["supervisors"]["optimal"]["mu_initial"].get<double>(),
                   r.supervisors[4].mu_initial);
  EXPECT_NEAR(j["supervisors"]["optimal"]["mu_initial"].get<double>(), r.mu_star, 1e-9);
  EXPECT_EQ(j["table2"]["optimal"].size(), r.optimal_rule.iterations.size());
  EXPECT_EQ(j["q_learning"]["curve"].size(), r.learning.curve.size());
  EXPECT_TRUE(fs::exists(dir / "report.md"));
}

// The figures of `musel paper --json` without what depends on the machine (wall times, paths).
nlohmann::json figures_of(const paper_result& r) {
  nlohmann::json j = paper_to_json(r);
  for (const char* k : {"seconds", "times", "files", "out", "robot_dir"}) j.erase(k);
  j["q_learning"].erase("seconds");
  nlohmann::json table4 = nlohmann::json::array();
  for (std::size_t i = 0; i < r.table4.size(); ++i)
    if (!r.table4[i].timing) table4.push_back(j["table4"][i]);
  j["table4"] = table4;
  return j;
}

// Every figure of seed 2004, exactly, against tests/data/paper/seed-2004.json (made by this
// test with MUSEL_UPDATE_GOLDEN=1; its figures are those of the release before the layout of
// docs/architecture.md, on every key the two share).
TEST(Paper, TheFiguresOfSeed2004AreTheGoldenOnes) {
  const fs::path golden = fs::path(MUSEL_SOURCE_DIR) / "tests/data/paper/seed-2004.json";
  const nlohmann::json now = figures_of(default_run());
  if (std::getenv("MUSEL_UPDATE_GOLDEN")) {
    fs::create_directories(golden.parent_path());
    std::ofstream(golden) << now.dump(2) << '\n';
  }
  const nlohmann::json expected = nlohmann::json::parse(read_file(golden));
  const nlohmann::json patch = nlohmann::json::diff(expected, now);
  EXPECT_TRUE(patch.empty()) << "the figures differ from " << golden.string() << " (JSON patch "
                             << "from the golden to now): " << patch.dump().substr(0, 2000);
}

TEST(Paper, TheEnkiEngineAddsTheExperimentOnPhysicsAndReproduces) {
  // A small run on physics twice with one seed: the same Enki tables and files, every
  // decision through the DCM over loopback TCP; the report has the section and its files.
  auto small = [](const fs::path& out, std::size_t threads) {
    paper_options o = options_for(77, out);
    o.engine = paper_engine::enki;
    o.identify_missions = 120;
    o.evaluate_missions = 16;
    o.learning.missions = 400;
    o.threads = threads;
    // The adaptation experiment on physics, small: the arena changes after mission 300.
    o.enki_adaptation_missions = 330;
    o.enki_adaptation_identify_missions = 60;
    o.enki_adaptation_stationary_missions = 30;
    return run_paper(o);
  };
  const fs::path dir_a = scratch_dir("enki-a");
  const fs::path dir_b = scratch_dir("enki-b");
  const paper_result a = small(dir_a, 2);
  const paper_result b = small(dir_b, 1);
  ASSERT_TRUE(a.enki);
  ASSERT_TRUE(b.enki);
  ASSERT_EQ(a.enki->supervisors.size(), 5u);
  for (const char* f : {"enki-table3.csv", "enki-cumulative.csv", "enki-adaptation.csv",
                        "enki-costs.csv", "enki-identification.csv", "enki-traces.txt",
                        "enki-supervisors/s1.yaml", "enki-supervisors/s2.yaml",
                        "enki-supervisors/s-star.json", "enki-supervisors/optimal.json"}) {
    ASSERT_TRUE(fs::exists(dir_a / f)) << f;
    EXPECT_EQ(read_file(dir_a / f), read_file(dir_b / f)) << f;
    EXPECT_NE(std::find(a.files.begin(), a.files.end(), f), a.files.end()) << f;
  }
  EXPECT_NE(a.report.find("## On physics: the Enki test bed"), std::string::npos);
  EXPECT_NE(a.report.find("## Adaptation on physics: an arena that changes"), std::string::npos);
  ASSERT_TRUE(a.enki->adaptation.has_value());
  EXPECT_EQ(a.enki->adaptation->change_at, 300u);
  EXPECT_EQ(a.enki->adaptation->missions, 330u);
  EXPECT_EQ(a.enki->adaptation->contenders.size(), 4u);
  // The costs before the change are the test bed's own identification.
  EXPECT_EQ(a.enki->adaptation->before.missions, 120u);
  EXPECT_EQ(a.enki->adaptation->after.missions, 60u);
  // From the identification on (the paragraph before names the robots at once, 2 against 1).
  auto physics = [](const paper_result& r) {
    const std::string w = without_timings(r.report);
    const std::size_t from = w.find("**Identification.**", w.find("## On physics"));
    return w.substr(from, w.find("## Q-learning") - from);
  };
  EXPECT_EQ(physics(a), physics(b));
  if (detail::find_program("gnuplot")) {
    EXPECT_EQ(read_file(dir_a / "enki-arena.png").substr(1, 3), "PNG");
    EXPECT_NE(a.report.find("](enki-arena.png)"), std::string::npos);
    EXPECT_NE(a.report.find("](enki-cumulative.png)"), std::string::npos);
  }
  // The picture shows the optimum's longest returned mission, run again with its trajectory.
  EXPECT_EQ(a.enki->bed.snapshot.outcome, mission_outcome::returned);
  EXPECT_EQ(a.enki->bed.snapshot.index, b.enki->bed.snapshot.index);
  EXPECT_FALSE(a.enki->bed.snapshot.trajectory.empty());
  EXPECT_EQ(a.enki->bed.id.missions, 120u);
  EXPECT_TRUE(a.enki->optimum_is_best);
  // The traces file reads back as the identification's missions.
  EXPECT_EQ(read_traces(dir_a / "enki-traces.txt").size(), 120u);
}
