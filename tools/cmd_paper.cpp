// musel paper: the paper's experiment end to end (docs/paper.md), over run_paper().
#include <fmt/format.h>
#include <unistd.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/error.hpp"
#include "musel/io/identification.hpp"
#include "musel/robot/report/paper.hpp"
#include "progress.hpp"

namespace musel::cli {

namespace {

struct paper_args {
  std::filesystem::path out = "out/paper";
  std::filesystem::path robot = "examples/robot";
  std::uint64_t seed = 2004;
  std::size_t learn_missions = paper_learning_defaults().missions;
  std::size_t threads = 2;
  bool no_figures = false;
  std::string engine = "simulator";
  std::optional<std::filesystem::path> arena;
  std::optional<std::filesystem::path> drift_scenario;
  std::optional<std::filesystem::path> arena_drift;
  bool no_adaptation = false;
  std::size_t stationary_missions = paper_options{}.adaptation_stationary_missions;
  std::optional<std::string> live;
  common_options common;
};

void run_paper_command(const paper_args& a) {
  const bool show = !a.common.quiet;
  paper_options o;
  o.robot_dir = a.robot;
  o.out = a.out;
  o.seed = a.seed;
  o.threads = a.threads;
  o.figures = !a.no_figures;
  o.learning.missions = a.learn_missions;
  try {
    o.engine = parse_paper_engine(a.engine);
  } catch (const model_error& e) {
    throw usage_error(fmt::format("--engine: {}", e.what()));
  }
  if (a.arena) {
    if (o.engine != paper_engine::enki) throw usage_error("--arena needs --engine enki");
    o.arena = *a.arena;
  }
  if (!std::filesystem::exists(a.robot / "plant.yaml"))
    throw usage_error(
        fmt::format("{}: no plant.yaml there (run from the repository root, or "
                    "pass --robot DIR)",
                    a.robot.generic_string()));
  if (a.live) {
    if (o.engine != paper_engine::enki) throw usage_error("--live needs --engine enki");
    // Port 0 (a free port, printed) is allowed, as for musel serve --http.
    const std::string& text = *a.live;
    http_view_options v = live_view_options(text, "--live HOST:PORT");
    try {
      http_view::check(v);
    } catch (const std::runtime_error&) {
      // musel paper has no --auth: the view is for this machine only.
      throw usage_error(fmt::format(
          "--live {}: the live view of musel paper listens on a loopback address only (it has "
          "no --auth); use --live 127.0.0.1:PORT, and from another machine ssh -L "
          "PORT:127.0.0.1:PORT (docs/live-view.md)",
          text));
    }
    o.live = std::move(v);
    // Always said, on stderr (with port 0 it is the only way to learn the port).
    o.on_live = [](const std::string& h, std::uint16_t p, std::size_t n) {
      std::cerr << fmt::format("musel: paper: live view on http://{}:{}/ (the test bed's DCM {})\n",
                               h, p, n);
    };
  }
  o.adaptation = !a.no_adaptation;
  o.adaptation_stationary_missions = a.stationary_missions;
  if (a.drift_scenario) {
    if (a.no_adaptation)
      throw usage_error("--drift-scenario and --no-adaptation exclude each other");
    o.drift_scenario = *a.drift_scenario;
  }
  if (a.arena_drift) {
    if (o.engine != paper_engine::enki) throw usage_error("--arena-drift needs --engine enki");
    if (a.no_adaptation) throw usage_error("--arena-drift and --no-adaptation exclude each other");
    o.arena_drift = *a.arena_drift;
  }
  if (o.adaptation && o.engine == paper_engine::enki) {
    const std::filesystem::path drift =
        a.arena_drift ? *a.arena_drift : a.robot / "arena-drift.yaml";
    if (!std::filesystem::exists(drift))
      throw usage_error(fmt::format(
          "{}: no such file: the adaptation experiment on physics needs an arena with a change "
          "(pass --arena-drift FILE, or --no-adaptation to leave the experiment out)",
          drift.generic_string()));
  }
  if (o.adaptation) {
    const std::filesystem::path drift =
        a.drift_scenario ? *a.drift_scenario : a.robot / "scenario-drift.yaml";
    if (!std::filesystem::exists(drift))
      throw usage_error(fmt::format(
          "{}: no such file: the adaptation experiment needs a scenario with a change (pass "
          "--drift-scenario FILE, or --no-adaptation to leave the experiment out)",
          drift.generic_string()));
  }
  // A line per stage always (a log shows where a run is); the counters of long stages only on
  // a terminal, redrawn in place and erased when the stage ends.
  terminal_progress counter("paper", show);
  o.on_progress = [&](const paper_progress& p) {
    if (!show) return;
    if (p.total == 0) {
      counter.clear();
      std::cerr << "musel: paper: " << p.stage << '\n';
    } else {
      counter.count(p.done, p.total, p.stage);
    }
  };
  paper_result r = run_paper(o);
  counter.clear();
  for (const auto& w : r.warnings) warn(a.common, w);
  if (a.common.json) {
    print_json(paper_to_json(r, a.out));
    return;
  }
  std::cout << paper_tables_text(r);
  std::cout << fmt::format("\nwrote {} files to {} (report.md there)\n", r.files.size(),
                           a.out.generic_string());
  std::cout << fmt::format("wall time {:.2f} s\n", r.seconds);
}

}  // namespace

void register_paper(CLI::App& app) {
  auto a = std::make_shared<paper_args>();
  CLI::App* cmd = app.add_subcommand(
      "paper", "Run the paper's experiment: identification, Tables II-IV, Figures 4-5, Q-learning");
  cmd->add_option("--robot", a->robot,
                  "Scenario folder with plant.yaml, scenario.yaml, spec-s1.yaml, spec-s2.yaml")
      ->capture_default_str();
  add_whole_option(*cmd, "--seed", a->seed,
                   "Seed of the evaluation missions (identification: +1, Q-learning: +2)", 0,
                   std::numeric_limits<std::uint64_t>::max())
      ->capture_default_str();
  add_whole_option(*cmd, "--learn-missions", a->learn_missions, "Missions Q-learning learns from",
                   1, 10000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--threads", a->threads, "Worker threads (results do not depend on it)", 1,
                   1024)
      ->capture_default_str();
  cmd->add_option("--out", a->out, "Folder for report.md, the CSVs and the figures")
      ->capture_default_str();
  cmd->add_flag("--no-figures", a->no_figures, "Do not run gnuplot (CSVs and scripts only)");
  cmd->add_option("--engine", a->engine,
                  "simulator, or enki: also run the experiment on physics (Enki robots, the DCM "
                  "over TCP) and report it beside")
      ->capture_default_str();
  cmd->add_option("--arena", a->arena,
                  "Arena scenario of the Enki test bed (default: ROBOT_DIR/arena.yaml)");
  cmd->add_option("--drift-scenario", a->drift_scenario,
                  "Scenario with a change for the adaptation experiment (default: "
                  "ROBOT_DIR/scenario-drift.yaml)");
  cmd->add_option("--arena-drift", a->arena_drift,
                  "Arena with a change for the adaptation experiment on physics (default: "
                  "ROBOT_DIR/arena-drift.yaml)");
  cmd->add_flag("--no-adaptation", a->no_adaptation, "Leave the adaptation experiment out");
  add_whole_option(*cmd, "--stationary-missions", a->stationary_missions,
                   "Missions of the adaptation experiment's stationary run (false redesigns; 0: "
                   "none)",
                   0, 10000000)
      ->capture_default_str();
  cmd->add_option("--live", a->live,
                  "With --engine enki: serve the live view (musel serve --http's page, with the "
                  "arena) of the test bed's DCMs on HOST:PORT (loopback only; port 0: a free "
                  "one, printed)");
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_paper_command(*a); });
}

}  // namespace musel::cli
