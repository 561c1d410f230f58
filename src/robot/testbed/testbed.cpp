// The physical test bed: Enki robots against the DCM over loopback TCP.
#include "musel/robot/testbed/testbed.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cctype>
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
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {

using detail::clock_type;
using detail::seconds_since;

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
  void pose(const dcm_pose& where) override { inner_.pose(where); }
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
      tcp_link tcp(o.host, o.port, o.link);
      counting_link link(tcp);
      while (!stop.load()) {
        const std::size_t k = next.fetch_add(1);
        if (k >= o.missions) break;
        const std::size_t index = o.first_mission + k;
        arena_run_options ro;
        ro.record_trajectory = o.trajectory_of && *o.trajectory_of == index;
        ro.report_pose = o.report_pose;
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

std::string arena_geometry_json(const arena_scenario& w) {
  using nlohmann::json;
  json obstacles = json::array();
  for (const arena_box& b : w.obstacles)
    obstacles.push_back({{"name", b.name},
                         {"x", b.center.x},
                         {"y", b.center.y},
                         {"width", b.width},
                         {"height", b.height},
                         {"angle", b.angle}});
  auto unit = [](const char* name, const arena_unit& u) {
    return json{{"name", name},
                {"kind", name},
                {"x", u.position.x},
                {"y", u.position.y},
                {"radius", u.radius}};
  };
  json j{{"name", w.name},
         {"length_unit", "cm"},
         {"width", w.width},
         {"height", w.height},
         {"base", {{"x", w.base.x}, {"y", w.base.y}, {"radius", w.base_radius}}},
         {"obstacles", std::move(obstacles)},
         {"units", json::array({unit("blue", w.blue), unit("pink", w.pink)})},
         {"enemy",
          {{"x", w.enemy.post.x},
           {"y", w.enemy.post.y},
           {"radius", w.enemy.radius},
           {"wander_radius", w.enemy.wander_radius}}},
         {"robot_radius", w.robot.radius}};
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

testbed_live::testbed_live(http_view_options options, const arena_scenario& world)
    : options_(std::move(options)) {
  options_.arena = arena_geometry_json(world);
  http_view::check(options_);
}

std::unique_ptr<http_view> testbed_live::attach(dcm& d) {
  auto view = std::make_unique<http_view>(d, options_);
  try {
    view->start();
  } catch (const std::runtime_error&) {
    // The port a previous DCM's view had was taken meanwhile: a free one rather than a
    // failed experiment (on_attach says which). The first bind's failure propagates.
    if (attached_ == 0) throw;
    http_view_options again = options_;
    again.port = 0;
    view = std::make_unique<http_view>(d, std::move(again));
    view->start();
  }
  options_.port = view->port();
  ++attached_;
  if (on_attach) on_attach(options_.host, options_.port, attached_);
  return view;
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

// The mission of `run` drawn in the snapshot: `chosen`, or the returned one with the most
// events (the first such; the first mission if none returned).
std::size_t snapshot_index(const fleet_run& run, std::optional<std::size_t> chosen) {
  if (chosen) return *chosen;
  std::size_t k = 0, most = 0;
  for (std::size_t i = 0; i < run.missions.size(); ++i) {
    const arena_mission& m = run.missions[i];
    if (m.outcome == mission_outcome::returned && m.events.size() > most) {
      most = m.events.size();
      k = i;
    }
  }
  return k;
}

// The file a contender's supervisor goes to: its name in lower case, '*' as "-star".
std::string supervisor_file_name(const std::string& name, const supervisor& s) {
  std::string stem;
  for (char c : name) {
    if (c == '*')
      stem += "-star";
    else if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')
      stem += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    else
      stem += '_';
  }
  return stem + (std::holds_alternative<automaton>(s) ? ".yaml" : ".json");
}

}  // namespace

// A folder for the supervisor files: the given one, or a fresh temporary one removed when
// the experiment ends.
class fleet_engine::folder {
 public:
  explicit folder(const std::filesystem::path& dir) {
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
  ~folder() {
    std::error_code ec;
    if (temporary_) std::filesystem::remove_all(path_, ec);
  }
  folder(const folder&) = delete;
  folder& operator=(const folder&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  bool temporary_ = false;
};

// Runs the snapshot mission of the optimum's evaluation again, with its trajectory: the same
// seed and index give the same mission, which is checked event for event.
fleet_engine::fleet_engine(arena_scenario world, automaton plant, fleet_engine_options options)
    : world_(std::move(world)),
      plant_(std::move(plant)),
      o_(std::move(options)),
      folder_(std::make_unique<folder>(o_.supervisor_dir)) {}

fleet_engine::~fleet_engine() = default;

fleet_run fleet_engine::stage(const std::string& stage, std::uint16_t port, std::size_t missions,
                              std::uint64_t seed, bool announce) {
  auto progress = [&](std::size_t done, std::size_t total) {
    if (o_.on_progress) o_.on_progress(testbed_progress{stage, done, total});
  };
  if (announce) progress(0, 0);
  fleet_options fo;
  fo.port = port;
  fo.missions = missions;
  fo.seed = seed;
  fo.robots = o_.robots;
  fo.report_pose = o_.live != nullptr;
  fo.on_progress = progress;
  return run_fleet(world_, fo);
}

identification fleet_engine::identify(std::size_t missions, std::uint64_t seed,
                                      const identify_options& options) {
  dcm_server_config c;
  c.plant = plant_;
  c.decide = decide_mode::uniform;
  c.live = o_.live != nullptr;
  dcm_server server(std::move(c));
  server.start();
  std::unique_ptr<http_view> view = o_.live ? o_.live->attach(server.model()) : nullptr;
  // The pipeline announces the identification; its missions' progress comes from here.
  fleet_run run = stage(fmt::format("enki identification: {} open-plant missions", missions),
                        server.port(), missions, seed, false);
  if (view) view->stop();
  server.stop();
  identify_traces_ = fleet_traces(run);
  identification id = musel::identify(plant_, identify_traces_, options);
  stages_.push_back(keep_figures("identification", std::move(run)));
  return id;
}

evaluation fleet_engine::evaluate(const std::vector<engine_contender>& contenders,
                                  const automaton& costed_plant,
                                  const evaluation_options& options) {
  if (o_.snapshot_of && o_.snapshot_mission && *o_.snapshot_mission >= options.missions)
    throw model_error(
        fmt::format("test bed: snapshot mission {} is not among the {} evaluation missions",
                    *o_.snapshot_mission, options.missions));
  dcm_server_config c;
  c.plant = costed_plant;
  c.decide = decide_mode::sample;
  c.live = o_.live != nullptr;
  dcm_server_options so;
  so.load.folder = folder_->path();                // the operator names the files it writes there
  so.idle_timeout = std::chrono::milliseconds(0);  // the operator's session waits between stages
  dcm_server server(std::move(c), std::move(so));
  server.start();
  std::unique_ptr<http_view> view = o_.live ? o_.live->attach(server.model()) : nullptr;
  tcp_link operator_link("127.0.0.1", server.port());
  evaluation ev;
  ev.missions = options.missions;
  ev.seed = options.seed;
  for (const engine_contender& e : contenders) {
    if (e.sup) {
      // Plug and play: the supervisor as a file a robot's DCM would load, named as in Table
      // III so that the DCM's greeting and stats say which one runs, loaded by the operator's
      // session into the running DCM.
      const std::filesystem::path file = folder_->path() / supervisor_file_name(e.name, *e.sup);
      if (const automaton* a = std::get_if<automaton>(&*e.sup)) {
        automaton named = *a;
        named.set_name(e.name);
        write_file_atomically(file, to_yaml(named));
      } else {
        write_file_atomically(file, state_feedback_json(plant_, std::get<state_feedback>(*e.sup)));
      }
      try {
        operator_link.load(file.filename().string());
      } catch (const model_error& x) {
        throw model_error(fmt::format("test bed: {}", x.what()));
      }
      supervisor_files_.push_back(file.string());
    }
    fleet_run run =
        stage(fmt::format("enki evaluation: {} over {} missions", e.name, options.missions),
              server.port(), options.missions, options.seed, true);
    mission_statistics row =
        summarize_missions(plant_, world_.events, fleet_named_missions(run), e.name);
    row.mu_initial = e.sup ? closed_loop_mu_initial(costed_plant, *e.sup, e.conv)
                           : measure(costed_plant).mu[costed_plant.initial()];
    ev.rows.push_back(std::move(row));
    ev.seconds += run.seconds;
    if (o_.snapshot_of && e.name == *o_.snapshot_of) {
      // The same seed and index give the same mission: run it again with its trajectory and
      // check that it repeats event for event.
      const std::size_t k = snapshot_index(run, o_.snapshot_mission);
      tcp_link link("127.0.0.1", server.port());
      arena_run_options ro;
      ro.record_trajectory = true;
      snapshot_ = arena_runner(world_).run_mission(link, k, options.seed, ro);
      if (snapshot_.events != run.missions[k].events)
        throw model_error(fmt::format(
            "test bed: evaluation mission {} under {} did not repeat when run again for the "
            "snapshot ({} events against {}): the missions are not deterministic",
            k, e.name, snapshot_.events.size(), run.missions[k].events.size()));
    }
    stages_.push_back(keep_figures(e.name, std::move(run)));
  }
  if (view) view->stop();
  server.stop();
  return ev;
}

}  // namespace musel
