// The adaptive DCM (bench/README.md, "adaptation"): what counting costs a round trip, what
// the journal's fsync per mission costs, how long a redesign takes, and the round-trip
// latencies while redesigns run on the worker thread, for the robot model and a 10⁵-state
// plant. Run from the repository root (it reads examples/robot/).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/synth/synthesize.hpp"

namespace {

using namespace musel;
using clock_type = std::chrono::steady_clock;

automaton robot() {
  automaton g = build_plant(read_model("examples/robot/plant.yaml"));
  apply_costs(g, read_costs_csv("examples/robot/costs.csv"));
  return g;
}

std::filesystem::path fresh_dir(const char* name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("musel-bench-" + std::to_string(getpid()) + "-" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

// 0: not adaptive; 1: adaptive, nothing journaled; 2: adaptive, journaled with an fsync per
// mission (in a temporary folder).
dcm_server_config robot_config(int mode) {
  dcm_server_config c{.plant = robot(), .decide = decide_mode::sample};
  if (mode >= 1) {
    adaptation_options o;
    if (mode == 2) o.state_dir = fresh_dir("journal");
    c.adapt = o;
  }
  return c;
}

const char* mode_label(int mode) {
  return mode == 0   ? "fixed"
         : mode == 1 ? "adaptive"
         : mode == 2 ? "adaptive, journal fsync per mission"
                     : "fixed, --auth (a token in the hello)";
}

// Missions of 30 requests: reset, start_mission, then find_enemy / avoid_enemy 14 times.
void BM_round_trip_tcp(benchmark::State& state) {
  const int mode = static_cast<int>(state.range(0));
  dcm_server_options so;
  tcp_link_options lo;
  if (mode == 3) {
    so.auth = std::make_shared<const dcm_auth>(dcm_auth::parse(
        "musel-auth: 1\ntokens:\n  - {name: r, role: robot, token: bench-token-0123456789}\n",
        "bench"));
    lo.token = "bench-token-0123456789";
  }
  dcm_server server(robot_config(mode == 3 ? 0 : mode), so);
  server.start();
  tcp_link link("127.0.0.1", server.port(), lo);
  std::uint64_t seed = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(link.reset(++seed));
    benchmark::DoNotOptimize(link.report("start_mission"));
    for (int i = 0; i < 14; ++i) {
      benchmark::DoNotOptimize(link.report("find_enemy"));
      benchmark::DoNotOptimize(link.report("avoid_enemy"));
    }
  }
  state.SetItemsProcessed(30 * state.iterations());
  state.SetLabel(mode_label(mode));
  link.close();
  server.stop();
  if (mode == 2) std::filesystem::remove_all(fresh_dir("journal"));
}
BENCHMARK(BM_round_trip_tcp)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->ArgName("mode")
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

// A redesign of the robot model from its own costs (synchronous: timed end to end, learned
// costs, warm-started synthesis, compile, publish).
void BM_robot_redesign(benchmark::State& state) {
  dcm_server_config c = robot_config(1);
  c.initial_supervisor = synthesize(c.plant).policy;
  c.adapt->synchronous = true;
  dcm d(std::move(c));
  for (auto _ : state) d.redesign();
  const adaptation_status s = d.adaptation();
  state.counters["synthesis_us"] = s.redesigns.back().seconds * 1e6;
  state.counters["evaluations"] = static_cast<double>(s.redesigns.back().evaluations);
}
BENCHMARK(BM_robot_redesign)->Unit(benchmark::kMicrosecond);

// Round trips of a robot walking `g` (the DCM's decision where there is one, else the first
// uncontrollable event; a reset every 30 events) until `stop`; their latencies in µs.
std::vector<double> walk(tcp_link& link, const automaton& g, const std::atomic<bool>& stop) {
  std::vector<double> us;
  std::uint64_t seed = 0;
  while (!stop) {
    auto t0 = clock_type::now();
    dcm_reply r = link.reset(++seed);
    us.push_back(std::chrono::duration<double, std::micro>(clock_type::now() - t0).count());
    for (int i = 0; i < 29 && !stop; ++i) {
      std::string event;
      if (r.decision) {
        event = *r.decision;
      } else {
        for (const transition& t : g.out(static_cast<state_id>(r.plant_state)))
          if (!g.events().controllable(t.event)) {
            event = g.events().name(t.event);
            break;
          }
      }
      if (event.empty()) break;
      t0 = clock_type::now();
      r = link.report(event);
      us.push_back(std::chrono::duration<double, std::micro>(clock_type::now() - t0).count());
    }
  }
  return us;
}

void latency_counters(benchmark::State& state, std::vector<double> us, const char* prefix) {
  std::sort(us.begin(), us.end());
  auto at = [&](double q) { return us[static_cast<std::size_t>(q * (us.size() - 1))]; };
  const std::string p(prefix);
  state.counters[p + "_n"] = static_cast<double>(us.size());
  state.counters[p + "_p50_us"] = at(0.5);
  state.counters[p + "_p99_us"] = at(0.99);
  state.counters[p + "_max_us"] = us.back();
}

// Round trips with the worker idle, then while it redesigns: once for the 10⁵-state chain
// (the open plant, so the redesign is a full synthesis), back to back for a second on the robot.
void BM_round_trip_during_redesign(benchmark::State& state) {
  const bool big = state.range(0) != 0;
  dcm_server_config c;
  if (big) {
    c.plant = random_chain(100'000, 10, 0.90, 0.99, 0.5, 2024);
    for (state_id q = 0; q < c.plant.num_states(); ++q)  // as bench_synth: disabling pays
      c.plant.set_chi(q, 2 * c.plant.chi()[q] - 1);
  } else {
    c.plant = robot();
  }
  c.decide = decide_mode::sample;
  std::atomic<int> redesigns_running{0};
  adaptation_options o;
  o.before_redesign = [&] { ++redesigns_running; };
  c.adapt = o;
  const automaton g = c.plant;
  dcm_server server(std::move(c));
  server.start();
  for (auto _ : state) {
    tcp_link link("127.0.0.1", server.port());
    std::atomic<bool> stop{false};
    std::thread timer([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      stop = true;
    });
    latency_counters(state, walk(link, g, stop), "idle");
    timer.join();
    stop = false;
    const std::uint64_t before = server.model().generation();
    std::thread redesigner([&] {
      const auto until = clock_type::now() + std::chrono::seconds(1);
      do {
        const std::uint64_t gen = server.model().generation();
        server.model().redesign();
        while (server.model().generation() == gen)  // polled, not spun: two cores only
          std::this_thread::sleep_for(std::chrono::microseconds(200));
      } while (!big && clock_type::now() < until);
      stop = true;
    });
    latency_counters(state, walk(link, g, stop), "redesign");
    redesigner.join();
    state.counters["redesigns"] = static_cast<double>(server.model().generation() - before);
    state.counters["synthesis_s"] = server.model().adaptation().redesigns.back().seconds;
    link.close();
  }
  state.SetLabel(big ? "10^5-state chain, open plant -> optimum" : "robot, back to back");
  server.stop();
}
BENCHMARK(BM_round_trip_during_redesign)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("big")
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
