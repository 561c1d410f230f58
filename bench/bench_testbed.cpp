// The physical test bed (bench/README.md, "test bed"): the DCM's round trip over loopback TCP
// against the same session in process, and Enki missions of the shipped arena under the open
// plant through each link. Run from the repository root (it reads examples/robot/).
//
// One iteration is two event round trips (find_enemy, avoid_enemy) or one mission; Time is per
// iteration. Counters: items_per_second = round trips per second; steps = control steps per
// mission; steps_per_second = control steps per second of wall time.
#include <benchmark/benchmark.h>

#include <memory>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/io/model_file.hpp"
#include "musel/robot/enki/runner.hpp"

namespace {

using namespace musel;

automaton plant() {
  automaton g = build_plant(read_model("examples/robot/plant.yaml"));
  apply_costs(g, read_costs_csv("examples/robot/costs.csv"));
  return g;
}

dcm_server_config open_plant() {
  return dcm_server_config{.plant = plant(), .decide = decide_mode::sample};
}

// Alternates find_enemy and avoid_enemy, two accepted events with a decision after the first.
void round_trips(benchmark::State& state, dcm_link& link) {
  link.reset(1);
  link.report("start_mission");
  for (auto _ : state) {
    benchmark::DoNotOptimize(link.report("find_enemy"));
    benchmark::DoNotOptimize(link.report("avoid_enemy"));
  }
  state.SetItemsProcessed(2 * state.iterations());
}

void BM_dcm_round_trip_tcp(benchmark::State& state) {
  dcm_server server(open_plant());
  server.start();
  tcp_link link("127.0.0.1", server.port());
  round_trips(state, link);
  link.close();
  server.stop();
}
BENCHMARK(BM_dcm_round_trip_tcp)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_dcm_round_trip_in_process(benchmark::State& state) {
  dcm d(open_plant());
  session_link link(d);
  round_trips(state, link);
}
BENCHMARK(BM_dcm_round_trip_in_process)->Unit(benchmark::kMicrosecond);

// Missions 0, 1, 2, ... of seed 2005 (the identification's), one per iteration.
void missions(benchmark::State& state, dcm_link& link) {
  const arena_runner runner(read_arena_scenario("examples/robot/arena.yaml"));
  std::size_t index = 0, steps = 0;
  for (auto _ : state) {
    const arena_mission m = runner.run_mission(link, index++, 2005);
    steps += m.control_steps;
  }
  state.counters["steps"] = static_cast<double>(steps) / static_cast<double>(state.iterations());
  state.counters["steps_per_second"] =
      benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}

void BM_enki_mission_tcp(benchmark::State& state) {
  dcm_server server(open_plant());
  server.start();
  tcp_link link("127.0.0.1", server.port());
  missions(state, link);
  link.close();
  server.stop();
}
BENCHMARK(BM_enki_mission_tcp)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(200);

void BM_enki_mission_in_process(benchmark::State& state) {
  dcm d(open_plant());
  session_link link(d);
  missions(state, link);
}
BENCHMARK(BM_enki_mission_in_process)->Unit(benchmark::kMillisecond)->Iterations(200);

}  // namespace

BENCHMARK_MAIN();
