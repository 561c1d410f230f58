// The physical test bed: Enki robots against the DCM over loopback TCP.
#include "musel/testbed/testbed.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/measure/measure.hpp"

namespace musel {

namespace {

using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

// Forwards to a link and counts the round trips.
class counting_link final : public dcm_link {
 public:
  explicit counting_link(dcm_link& inner) : inner_(inner) {}
  dcm_reply reset(std::uint64_t seed) override {
    ++requests;
    return inner_.reset(seed);
  }
  dcm_reply report(std::string_view event, std::span<const std::string> offered) override {
    ++requests;
    return inner_.report(event, offered);
  }
  dcm_reply decide(std::span<const std::string> offered) override {
    ++requests;
    return inner_.decide(offered);
  }
  std::uint64_t requests = 0;

 private:
  dcm_link& inner_;
};

}  // namespace

fleet_run run_fleet(const arena_scenario& world, const fleet_options& o) {
  const auto t0 = clock_type::now();
  const arena_runner runner(world);
  fleet_run r;
  r.missions.resize(o.missions);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::size_t done = 0;
  std::exception_ptr failure;

  // One robot: one TCP session, missions taken from the shared counter. Each mission resets
  // the DCM with its own seed, so which robot runs it does not matter.
  auto robot = [&] {
    try {
      tcp_link tcp(o.host, o.port);
      counting_link link(tcp);
      while (!stop.load()) {
        const std::size_t k = next.fetch_add(1);
        if (k >= o.missions) break;
        const std::size_t index = o.first_mission + k;
        arena_run_options ro;
        ro.record_trajectory = o.trajectory_of && *o.trajectory_of == index;
        arena_mission m = runner.run_mission(link, index, o.seed, ro);
        if (m.dcm_lost)
          throw dcm_unavailable(
              fmt::format("the DCM at {}:{} went away during mission {} ({} events into it)",
                          o.host, o.port, index, m.events.size()));
        r.missions[k] = std::move(m);
        std::lock_guard<std::mutex> lock(mutex);
        r.requests += link.requests;
        link.requests = 0;
        ++done;
        if (o.on_progress) o.on_progress(done, o.missions);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      stop = true;
    }
  };
  const std::size_t robots = std::max<std::size_t>(1, std::min(o.robots, o.missions));
  std::vector<std::thread> others;
  for (std::size_t i = 1; i < robots; ++i) others.emplace_back(robot);
  robot();
  for (std::thread& t : others) t.join();
  if (failure) std::rethrow_exception(failure);

  for (const arena_mission& m : r.missions) {
    r.simulated_seconds += m.duration;
    r.control_steps += m.control_steps;
    r.dcm_errors += m.dcm_errors;
  }
  r.seconds = seconds_since(t0);
  return r;
}

robot_run run_robot(const arena_runner& runner,
                    const std::function<std::unique_ptr<dcm_link>()>& connect,
                    const robot_options& o) {
  auto notice = [&](const std::string& line) {
    if (o.on_notice) o.on_notice(line);
  };
  robot_run r;
  std::unique_ptr<dcm_link> link = connect();
  for (std::size_t i = o.first_mission; i < o.first_mission + o.missions; ++i) {
    arena_run_options ro;
    ro.real_time = o.real_time;
    ro.record_trajectory = o.trajectory_of && *o.trajectory_of == i;
    ro.on_event = o.on_event;
    r.missions.push_back(runner.run_mission(*link, i, o.seed, ro));
    const arena_mission& m = r.missions.back();
    if (o.on_mission) o.on_mission(m);
    if (!m.dcm_lost) continue;
    ++r.dcm_losses;
    notice(fmt::format(
        "the DCM went away during mission {} after {} events ({}): motors stopped, the trace so "
        "far is kept",
        i, m.events.size(), m.dcm_message));
    link.reset();
    for (std::size_t attempt = 1; attempt <= o.reconnect && !link; ++attempt) {
      std::this_thread::sleep_for(o.reconnect_delay * static_cast<long long>(attempt));
      try {
        link = connect();
        ++r.reconnects;
        notice(fmt::format("reconnected (attempt {} of {})", attempt, o.reconnect));
      } catch (const dcm_unavailable& e) {
        notice(
            fmt::format("reconnect attempt {} of {} failed: {}", attempt, o.reconnect, e.what()));
      }
    }
    if (!link) {
      r.dcm_gone = true;
      break;
    }
  }
  return r;
}

std::vector<mission_trace> fleet_traces(const fleet_run& r) {
  std::vector<mission_trace> out;
  out.reserve(r.missions.size());
  for (const arena_mission& m : r.missions) {
    mission_trace t;
    t.events = m.events;
    t.line = static_cast<int>(out.size() + 1);
    out.push_back(std::move(t));
  }
  return out;
}

std::vector<named_mission> fleet_named_missions(const fleet_run& r) {
  std::vector<named_mission> out;
  out.reserve(r.missions.size());
  for (const arena_mission& m : r.missions)
    out.push_back(named_mission{m.events, m.outcome, m.duration, m.waits});
  return out;
}

namespace {

// The figures of a stage without its missions (they are summarised already).
testbed_stage keep_figures(std::string stage, fleet_run run) {
  run.missions.clear();
  run.missions.shrink_to_fit();
  return testbed_stage{std::move(stage), std::move(run)};
}

// A folder for the supervisor files: the given one, or a fresh temporary one removed when
// the experiment ends.
class supervisor_folder {
 public:
  explicit supervisor_folder(const std::filesystem::path& dir) {
    if (!dir.empty()) {
      path_ = dir;
    } else {
      std::random_device rd;
      path_ = std::filesystem::temp_directory_path() /
              fmt::format("musel-testbed-{:016x}", (static_cast<std::uint64_t>(rd()) << 32) ^ rd());
      temporary_ = true;
    }
    std::filesystem::create_directories(path_);
  }
  ~supervisor_folder() {
    std::error_code ec;
    if (temporary_) std::filesystem::remove_all(path_, ec);
  }
  supervisor_folder(const supervisor_folder&) = delete;
  supervisor_folder& operator=(const supervisor_folder&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  bool temporary_ = false;
};

// Runs the snapshot mission of the optimum's evaluation again, with its trajectory: the same
// seed and index give the same mission, which is checked event for event.
arena_mission replay_for_snapshot(const arena_scenario& world, std::uint16_t port,
                                  const fleet_run& run, const testbed_options& o) {
  std::size_t k = 0;
  if (o.snapshot_mission) {
    k = *o.snapshot_mission;
  } else {
    std::size_t most = 0;
    for (std::size_t i = 0; i < run.missions.size(); ++i) {
      const arena_mission& m = run.missions[i];
      if (m.outcome == mission_outcome::returned && m.events.size() > most) {
        most = m.events.size();
        k = i;
      }
    }
  }
  tcp_link link("127.0.0.1", port);
  arena_run_options ro;
  ro.record_trajectory = true;
  arena_mission m = arena_runner(world).run_mission(link, k, o.seed, ro);
  if (m.events != run.missions[k].events)
    throw model_error(fmt::format(
        "test bed: evaluation mission {} under the optimum did not repeat when run again for "
        "the snapshot ({} events against {}): the missions are not deterministic",
        k, m.events.size(), run.missions[k].events.size()));
  return m;
}

}  // namespace

testbed_result run_testbed(const arena_scenario& world, const automaton& plant, const automaton& s1,
                           const automaton& s2, const testbed_options& o) {
  const auto t_all = clock_type::now();
  if (o.identify_missions == 0 || o.evaluate_missions == 0)
    throw model_error("test bed: the identification and the evaluation need at least one mission");
  if (o.snapshot_mission && *o.snapshot_mission >= o.evaluate_missions)
    throw model_error(
        fmt::format("test bed: snapshot mission {} is not among the {} evaluation missions",
                    *o.snapshot_mission, o.evaluate_missions));
  auto progress = [&](const std::string& stage, std::size_t done = 0, std::size_t total = 0) {
    if (o.on_progress) o.on_progress(testbed_progress{stage, done, total});
  };
  // One batch of missions against the DCM at `port`, its progress reported as `stage`.
  auto fleet_stage = [&](const std::string& stage, std::uint16_t port, std::size_t missions,
                         std::uint64_t seed) {
    progress(stage);
    fleet_options fo;
    fo.port = port;
    fo.missions = missions;
    fo.seed = seed;
    fo.robots = o.robots;
    fo.on_progress = [&](std::size_t d, std::size_t t) { progress(stage, d, t); };
    return run_fleet(world, fo);
  };
  testbed_result r;
  r.seed = o.seed;
  r.identify_seed = o.seed + 1;

  // 1. Identification: the open plant, decisions drawn uniformly by the DCM.
  {
    dcm_server_config c;
    c.plant = plant;
    c.decide = decide_mode::uniform;
    dcm_server server(std::move(c));
    server.start();
    fleet_run run =
        fleet_stage(fmt::format("enki identification: {} open-plant missions", o.identify_missions),
                    server.port(), o.identify_missions, r.identify_seed);
    server.stop();
    r.identify_traces = fleet_traces(run);
    identify_options io;
    io.theta = o.theta;
    r.id = identify(plant, r.identify_traces, io);
    r.stages.push_back(keep_figures("identification", std::move(run)));
  }
  const automaton& costed = r.id.plant;

  // 2. Synthesis on the identified costs.
  progress("enki synthesis: the paper's rule and the exact optimum");
  {
    synthesis_options so;
    so.rule = synthesis_rule::paper;
    r.paper_rule = synthesize(costed, so);
    so.rule = synthesis_rule::optimal;
    r.optimal_rule = synthesize(costed, so);
  }

  // 3. The supervisors as files a robot's DCM would load.
  supervisor_folder folder(o.supervisor_dir);
  struct entry {
    std::string name;
    std::string file;  // empty: the open plant the DCM starts with
    std::optional<supervisor> sup;
  };
  std::vector<entry> contenders = {{"G", "", std::nullopt},
                                   {"S1", "s1.yaml", supervisor{s1}},
                                   {"S2", "s2.yaml", supervisor{s2}},
                                   {"S*", "s-star.json", supervisor{r.paper_rule.policy}},
                                   {"optimal", "optimal.json", supervisor{r.optimal_rule.policy}}};
  // Named as in Table III, so that the DCM's greeting and stats say which one runs.
  auto write_named = [&](const automaton& a, const std::string& name, const std::string& file) {
    automaton named = a;
    named.set_name(name);
    write_file_atomically(folder.path() / file, to_yaml(named));
  };
  write_named(s1, "S1", "s1.yaml");
  write_named(s2, "S2", "s2.yaml");
  write_file_atomically(folder.path() / "s-star.json",
                        state_feedback_json(plant, r.paper_rule.policy));
  write_file_atomically(folder.path() / "optimal.json",
                        state_feedback_json(plant, r.optimal_rule.policy));

  // 4. Evaluation: one DCM with the identified costs; each supervisor is plugged in over the
  // protocol (a "load" request), and the robots' next resets take it.
  dcm_server_config c;
  c.plant = costed;
  c.decide = decide_mode::sample;
  dcm_server server(std::move(c));
  server.start();
  tcp_link operator_link("127.0.0.1", server.port());
  r.ev.missions = o.evaluate_missions;
  r.ev.seed = o.seed;
  for (const entry& e : contenders) {
    if (!e.file.empty()) {
      const std::filesystem::path file = folder.path() / e.file;
      // Plug and play: the operator's session asks the running DCM to load the file.
      const nlohmann::json reply = nlohmann::json::parse(
          operator_link.request(
              nlohmann::json{{"type", "load"}, {"supervisor", file.string()}}.dump()),
          nullptr, false);
      if (reply.is_discarded() || !reply.is_object() || reply.value("type", "") == "error")
        throw model_error(fmt::format("test bed: the DCM did not load {}: {}", file.string(),
                                      reply.is_object() ? reply.value("message", "no message")
                                                        : std::string("no valid reply")));
      r.supervisor_files.push_back(file.string());
    }
    fleet_run run = fleet_stage(
        fmt::format("enki evaluation: {} over {} missions", e.name, o.evaluate_missions),
        server.port(), o.evaluate_missions, o.seed);
    mission_statistics row =
        summarize_missions(plant, world.events, fleet_named_missions(run), e.name);
    row.mu_initial = e.sup ? closed_loop_mu_initial(costed, *e.sup, convention::redistribute)
                           : measure(costed).mu[costed.initial()];
    r.ev.rows.push_back(std::move(row));
    r.ev.seconds += run.seconds;
    if (e.name == "optimal") r.snapshot = replay_for_snapshot(world, server.port(), run, o);
    r.stages.push_back(keep_figures(e.name, std::move(run)));
  }
  server.stop();
  r.seconds = seconds_since(t_all);
  return r;
}

}  // namespace musel
