// Sixteen robots' event round trips while an operator loads a 10⁶-state supervisor (a 26 MB
// policy JSON by name from --supervisors DIR) into a running DCM (bench/README.md, "load").
// One iteration is the whole run: the plant and policy made, the server started, the robots
// connected, half a second of idle round trips, the load, and the robots stopped. Counters
// (ms): the round trips that began and ended during the load (during_n, p50, p99, max), those
// before it (idle_p50, idle_p99), and the load's own time (load_s). The target: p99 < 5 ms.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <filesystem>

#include "support/fleet_load.hpp"

namespace {

using namespace musel::fixtures;

void BM_fleet_round_trip_during_load(benchmark::State& state) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("musel-bench-load-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (auto _ : state) {
    const fleet_load_result r = measure_fleet_during_load(
        static_cast<std::size_t>(state.range(0)), static_cast<std::size_t>(state.range(1)), dir);
    state.counters["during_n"] = static_cast<double>(r.during_ms.size());
    state.counters["p50"] = percentile(r.during_ms, 0.50);
    state.counters["p99"] = percentile(r.during_ms, 0.99);
    state.counters["max"] = r.during_ms.empty() ? 0.0 : r.during_ms.back();
    state.counters["idle_p50"] = percentile(r.idle_ms, 0.50);
    state.counters["idle_p99"] = percentile(r.idle_ms, 0.99);
    state.counters["load_s"] = r.load_seconds;
    state.counters["errors"] = static_cast<double>(r.errors);
    if (r.generation != 2) state.SkipWithError("the supervisor did not load");
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_fleet_round_trip_during_load)
    ->Args({1'000'000, 16})
    ->ArgNames({"states", "robots"})
    ->Iterations(1)
    ->Repetitions(3)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
