// musel robot: the robot process of the physical test bed (docs/testbed.md). The Enki arena
// and the continuous control module run here; every event and decision goes over TCP to a DES
// control module (musel serve). A thin layer over run_mission of musel/robot/enki/runner.hpp.
#include <fmt/format.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "common.hpp"
#include "musel/dcm/client.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/robot/enki/arena.hpp"
#include "musel/robot/enki/runner.hpp"
#include "musel/robot/report/snapshot.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/robot/testbed/testbed.hpp"

namespace musel::cli {

namespace {

struct robot_args {
  std::filesystem::path scenario_file;
  std::string connect;
  std::size_t missions = 1;
  std::size_t first_mission = 0;
  std::uint64_t seed = 1;
  bool realtime = false;
  std::optional<std::filesystem::path> trace;
  std::optional<std::filesystem::path> snapshot;
  std::optional<std::size_t> snapshot_mission;
  std::size_t reconnect = 0;
  double timeout = 10.0;
  std::optional<std::filesystem::path> token_file;
  tls_client_args tls;
  bool verbose = false;
  common_options common;
};

void run_robot(const robot_args& a) {
  const auto [host, port] = parse_address(a.connect, "--connect");
  const std::size_t snapshot_mission = a.snapshot_mission.value_or(a.first_mission);
  if (a.snapshot_mission && !a.snapshot)
    throw usage_error("--snapshot-mission needs --snapshot FILE.png");
  if (snapshot_mission < a.first_mission || snapshot_mission >= a.first_mission + a.missions)
    throw usage_error(fmt::format("--snapshot-mission {} is not among the missions {}..{}",
                                  snapshot_mission, a.first_mission,
                                  a.first_mission + a.missions - 1));
  check_output(a.trace, {a.scenario_file}, a.common);
  check_output(a.snapshot, {a.scenario_file}, a.common);
  const arena_scenario world = read_arena_scenario(a.scenario_file);
  const arena_runner runner(world);

  // The header names the missions asked for while the run goes, the ones that ran at its end.
  auto header = [&](const std::string& range) {
    return fmt::format("# musel robot: arena {}, seed {}, {}, DCM {}:{}\n",
                       a.scenario_file.generic_string(), a.seed, range, host, port);
  };
  trace_file_writer trace(a.trace, header(fmt::format("missions {}..{} asked for", a.first_mission,
                                                      a.first_mission + a.missions - 1)));
  std::optional<std::size_t> last_mission;
  nlohmann::json missions = nlohmann::json::array();
  std::size_t counts[4] = {0, 0, 0, 0};
  std::size_t errors = 0;

  robot_options ro;
  ro.missions = a.missions;
  ro.first_mission = a.first_mission;
  ro.seed = a.seed;
  ro.real_time = a.realtime;
  if (a.snapshot) ro.trajectory_of = snapshot_mission;
  ro.reconnect = a.reconnect;
  if (a.verbose)
    ro.on_event = [&](const arena_event& e) {
      std::cerr << fmt::format(
          "  mission {} [{:7.1f} s] {}{}{}\n", e.mission, e.time, e.name,
          e.reply && !e.reply->ok ? " (refused: " + e.reply->error + ")" : std::string(),
          e.reply && e.reply->decision ? " -> " + *e.reply->decision : std::string());
    };
  ro.on_notice = [&](const std::string& line) { std::cerr << "musel robot: " << line << '\n'; };
  ro.on_mission = [&](const arena_mission& m) {
    errors += m.dcm_errors;
    trace.add(mission_trace{m.events, 0},
              m.dcm_lost ? fmt::format("mission {} was cut short: the DCM was lost", m.index) : "");
    last_mission = m.index;
    if (!m.dcm_lost) ++counts[static_cast<std::size_t>(m.outcome)];
    if (!a.common.quiet && !a.common.json)
      std::cout << fmt::format(
          "mission {:>4}: {:<9} {:7.1f} s, {:>3} events, battery {:.2f}{}\n", m.index,
          m.dcm_lost ? "DCM lost" : to_string(m.outcome), m.duration, m.events.size(),
          m.final_battery,
          m.dcm_errors ? fmt::format(", {} refused by the DCM", m.dcm_errors) : std::string());
    missions.push_back(arena_mission_summary_json(m));
  };
  const std::string token = client_token(a.token_file);
  const std::optional<tcp_link_tls> tls = client_tls(a.tls);
  bool first = true;
  auto connect = [&]() -> std::unique_ptr<dcm_link> {
    tcp_link_options lo;
    lo.timeout = std::chrono::milliseconds(static_cast<long long>(a.timeout * 1000.0));
    lo.token = token;
    lo.tls = tls;
    std::unique_ptr<tcp_link> link;
    try {
      link = std::make_unique<tcp_link>(host, port, lo);
    } catch (const dcm_unavailable& e) {
      if (!first) throw;
      throw dcm_unavailable(fmt::format(
          "{} (is a DCM running there? start one with musel serve --model MODEL)", e.what()));
    }
    if (first && !a.common.quiet)
      std::cerr << fmt::format("musel robot: connected to the DCM at {}:{}, session {}\n", host,
                               port, link->session());
    first = false;
    return link;
  };
  const robot_run run = run_robot(runner, connect, ro);
  std::optional<arena_mission> snap;
  for (const arena_mission& m : run.missions)
    if (ro.trajectory_of && m.index == *ro.trajectory_of) snap = m;
  const std::size_t lost_dcm = run.dcm_losses, reconnects = run.reconnects;
  const bool gave_up = run.dcm_gone;
  trace.finish(header(last_mission
                          ? fmt::format("missions {}..{} ({} of the {} asked for)", a.first_mission,
                                        *last_mission, trace.missions(), a.missions)
                          : fmt::format("no mission ran of the {} asked for", a.missions)));
  if (snap && a.snapshot) write_snapshot_png(world, *snap, *a.snapshot);

  if (a.common.json) {
    nlohmann::json j;
    j["scenario"] = a.scenario_file.generic_string();
    j["dcm"] = fmt::format("{}:{}", host, port);
    j["seed"] = a.seed;
    j["missions"] = missions;
    j["returned"] = counts[static_cast<std::size_t>(mission_outcome::returned)];
    j["destroyed"] = counts[static_cast<std::size_t>(mission_outcome::destroyed)];
    j["stranded"] = counts[static_cast<std::size_t>(mission_outcome::stranded)];
    j["timeout"] = counts[static_cast<std::size_t>(mission_outcome::timeout)];
    j["dcm_lost"] = lost_dcm;
    j["reconnects"] = reconnects;
    j["dcm_errors"] = errors;
    j["trace"] = a.trace ? nlohmann::json(a.trace->string()) : nlohmann::json(nullptr);
    j["snapshot"] = a.snapshot ? nlohmann::json(a.snapshot->string()) : nlohmann::json(nullptr);
    print_json(j);
  }
  if (gave_up)
    throw dcm_unavailable(fmt::format("the DCM at {}:{} is gone; {} of {} missions ran", host, port,
                                      missions.size(), a.missions));
}

}  // namespace

void register_robot(CLI::App& app) {
  auto a = std::make_shared<robot_args>();
  CLI::App* cmd = app.add_subcommand(
      "robot", "The robot process: Enki arena missions, events and decisions over TCP with a DCM");
  cmd->add_option("--scenario", a->scenario_file, "Arena scenario (docs/arena-format.md)")
      ->required();
  cmd->add_option("--connect", a->connect, "HOST:PORT of the DCM (musel serve)")->required();
  add_whole_option(*cmd, "--missions", a->missions, "Number of missions", 1, 10000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--first-mission", a->first_mission,
                   "Index of the first mission (mission i draws its world from --seed and i)", 0,
                   1000000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--seed", a->seed, "Seed of the world's random streams", 0,
                   std::numeric_limits<std::uint64_t>::max())
      ->capture_default_str();
  cmd->add_flag("--realtime", a->realtime, "Run at the control rate (10 Hz) instead of flat out");
  cmd->add_option("--trace", a->trace,
                  "Write the event traces, one mission per line (the identification format)");
  cmd->add_option("--snapshot", a->snapshot, "Draw the arena and a mission's trajectory (PNG)");
  add_whole_option(*cmd, "--snapshot-mission", a->snapshot_mission,
                   "The mission --snapshot draws (default: the first)", 0, 1000000000 + 10000000);
  add_whole_option(*cmd, "--reconnect", a->reconnect,
                   "If the DCM goes away, try to reconnect this many times and go on", 0, 1000)
      ->capture_default_str();
  add_real_option(*cmd, "--timeout", a->timeout, "Seconds to wait for the DCM's answer",
                  {0.001, 86400.0})
      ->capture_default_str();
  cmd->add_option("--token-file", a->token_file,
                  "The token for a DCM started with --auth (default: $MUSEL_TOKEN)");
  add_tls_client_options(*cmd, a->tls);
  cmd->add_flag("-v,--verbose", a->verbose, "Print every event as it happens (stderr)");
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_robot(*a); });
}

}  // namespace musel::cli
