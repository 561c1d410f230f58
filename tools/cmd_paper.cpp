// musel paper: the paper's experiment end to end (docs/paper.md), over run_paper().
#include <fmt/format.h>
#include <unistd.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/error.hpp"
#include "musel/robot/report/paper.hpp"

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
  common_options common;
};

// A contender: every statistic (statistics_to_json), its size, and "cumulative", the name
// docs/paper.md gives cumulative_performance.
nlohmann::json supervisor_json(const paper_supervisor& s) {
  nlohmann::json j = statistics_to_json(s.stats);
  j["states"] = s.states;
  j["transitions"] = s.transitions;
  j["mu_initial"] = s.mu_initial;
  j["cumulative"] = s.stats.cumulative_performance();
  return j;
}

nlohmann::json optional_json(const std::optional<std::size_t>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

nlohmann::json paper_json(const paper_result& r, const paper_args& a) {
  nlohmann::json j;
  j["seed"] = r.seed;
  j["identify_seed"] = r.identify_seed;
  j["learning_seed"] = r.learning_seed;
  j["robot_dir"] = r.robot_dir.generic_string();
  j["out"] = a.out.generic_string();
  j["files"] = r.files;
  j["convention"] = "redistribute";
  j["plant"] = {{"states", r.plant_states},
                {"transitions", r.plant_transitions},
                {"events", r.plant_events},
                {"controllable_events", r.controllable_events}};
  const identification& id = r.id;
  j["identification"] = {
      {"missions", id.missions},
      {"events", id.events},
      {"theta", id.theta},
      {"visited", id.plant.num_states() - id.unvisited.size()},
      {"min_visits", id.min_visits()},
      {"worst_epsilon", id.min_visits() ? nlohmann::json(id.worst_epsilon()) : nlohmann::json()},
      {"unmodelled", id.unmodelled.size()},
      {"unobserved_transitions", id.unobserved}};
  auto iterations = [](const synthesis_result& s) {
    nlohmann::json v = nlohmann::json::array();
    for (const auto& it : s.iterations) v.push_back(it.mu_initial);
    return v;
  };
  j["table2"] = {{"paper", iterations(r.paper_rule)}, {"optimal", iterations(r.optimal_rule)}};
  nlohmann::json sups = nlohmann::json::object();
  for (const auto& s : r.supervisors) sups[s.key] = supervisor_json(s);
  j["supervisors"] = sups;
  const qlearning_result& q = r.learning;
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& c : q.curve)
    curve.push_back({{"missions", c.missions},
                     {"events", c.events},
                     {"exploration", c.exploration},
                     {"mu_greedy", c.mu_greedy},
                     {"mean_performance", c.mean_performance},
                     {"gap", c.gap}});
  j["q_learning"] = {{"missions", q.missions},
                     {"events", q.events},
                     {"table_size", q.table_size},
                     {"visited_entries", q.visited_entries},
                     {"updates", q.updates},
                     {"target", r.learning_options.target},
                     {"missions_to_target", optional_json(q.missions_to_target)},
                     {"missions_to_stay", optional_json(q.missions_to_stay)},
                     {"mu_initial", q.mu_initial},
                     {"mu_star", r.mu_star},
                     {"mu_star_single", r.mu_star_single},
                     {"gap", q.curve.back().gap},
                     {"seconds", q.seconds},
                     {"curve", curve}};
  nlohmann::json t4 = nlohmann::json::array();
  for (const auto& t : r.table4)
    t4.push_back(
        {{"item", t.item}, {"q_learning", t.q_learning}, {"mu_selection", t.mu_selection}});
  j["table4"] = t4;
  if (r.enki) {
    const paper_enki_result& e = *r.enki;
    const identification& eid = e.bed.id;
    nlohmann::json esups = nlohmann::json::object();
    for (const auto& s : e.supervisors) esups[s.key] = supervisor_json(s);
    nlohmann::json stages = nlohmann::json::array();
    for (const auto& st : e.bed.stages)
      stages.push_back({{"stage", st.stage},
                        {"seconds", st.run.seconds},
                        {"simulated_seconds", st.run.simulated_seconds},
                        {"control_steps", st.run.control_steps},
                        {"round_trips", st.run.requests},
                        {"dcm_errors", st.run.dcm_errors}});
    j["enki"] = {{"arena", e.arena.generic_string()},
                 {"robots", e.robots},
                 {"identify_seed", e.bed.identify_seed},
                 {"identification",
                  {{"missions", eid.missions},
                   {"events", eid.events},
                   {"visited", eid.plant.num_states() - eid.unvisited.size()},
                   {"min_visits", eid.min_visits()},
                   {"unmodelled", eid.unmodelled.size()}}},
                 {"mu_star", e.mu_star},
                 {"optimum_is_best", e.optimum_is_best},
                 {"supervisors", esups},
                 {"conclusions", e.conclusions},
                 {"stages", stages},
                 {"seconds", e.bed.seconds}};
  }
  j["optimum_is_best"] = r.optimum_is_best;
  j["conclusions"] = r.conclusions;
  j["warnings"] = r.warnings;
  nlohmann::json times = nlohmann::json::object();
  for (const auto& t : r.times) times[t.stage] = t.seconds;
  j["times"] = times;
  j["seconds"] = r.seconds;
  return j;
}

void run_paper_command(const paper_args& a) {
  if (a.threads == 0) throw usage_error("--threads must be at least 1");
  if (a.learn_missions == 0) throw usage_error("--learn-missions must be at least 1");
  const bool show = !a.common.quiet;
  const bool terminal = ::isatty(STDERR_FILENO) != 0;
  bool counter_open = false;  // a counter line waiting for its newline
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
  o.on_progress = [&](const paper_progress& p) {
    if (!show) return;
    if (p.total == 0) {
      if (counter_open) std::cerr << '\n';
      counter_open = false;
      std::cerr << "musel: paper: " << p.stage << '\n';
    } else if (terminal) {
      std::cerr << fmt::format("\rmusel: paper: {} {}/{}", p.stage, p.done, p.total);
      counter_open = p.done < p.total;
      if (!counter_open) std::cerr << '\n';
    } else if (p.total >= 100 && p.done % (p.total / 10) == 0) {
      // Into a log: a line every tenth of a long stage.
      std::cerr << fmt::format("musel: paper: {} {}/{}\n", p.stage, p.done, p.total);
    }
  };
  paper_result r = run_paper(o);
  if (counter_open) std::cerr << '\n';
  for (const auto& w : r.warnings) warn(a.common, w);
  if (a.common.json) {
    print_json(paper_json(r, a));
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
  cmd->add_option("--seed", a->seed,
                  "Seed of the evaluation missions (identification: +1, Q-learning: +2)")
      ->capture_default_str();
  cmd->add_option("--learn-missions", a->learn_missions, "Missions Q-learning learns from")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "Worker threads (results do not depend on it)")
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
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_paper_command(*a); });
}

}  // namespace musel::cli
