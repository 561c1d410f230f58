// The adaptive DCM's journal (bench/README.md, "journal"): missions of 30 events of 4 bytes
// each, appended and synced (fdatasync) once per mission, as `musel serve --adapt` journals
// them. Arguments: layout (0: one record per event, 13 bytes each on disk; 1: one record
// per mission, 128 bytes) and sync (1: fdatasync per mission; 0: write only, to show what
// the fdatasync costs).
//
// The journal is written under $MUSEL_JOURNAL_BENCH_DIR (default: the system's temporary
// folder), so the filesystem measured can be chosen; the folder is removed afterwards.
//
// Counters: events_per_s and missions_per_s by the wall clock (the time is mostly waiting
// for the disk, so CPU time says little); sync_us_p50 and sync_us_p99, the median and 99th
// percentile of one sync() call in microseconds.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "musel/dcm/journal.hpp"

namespace {

constexpr int events_per_mission = 30;

std::filesystem::path bench_dir() {
  const char* root = std::getenv("MUSEL_JOURNAL_BENCH_DIR");
  const std::filesystem::path base =
      root && *root ? std::filesystem::path(root) : std::filesystem::temp_directory_path();
  return base / ("musel-journal-bench-" + std::to_string(::getpid()));
}

void BM_journal_missions(benchmark::State& state) {
  const bool per_mission = state.range(0) == 1;
  const bool sync = state.range(1) == 1;
  const std::filesystem::path dir = bench_dir();
  std::filesystem::remove_all(dir);
  {
    const nlohmann::json identity = {{"benchmark", "journal"}, {"states", 42}};
    musel::journal j(dir, identity, [](std::uint8_t, std::span<const std::byte>) {}, {},
                     {.sync = sync});
    std::array<std::byte, 4 * events_per_mission> mission{};
    std::uint32_t event = 0;
    std::vector<double> sync_us;
    sync_us.reserve(1 << 20);
    for (auto _ : state) {
      for (int e = 0; e < events_per_mission; ++e, ++event) {
        // An event as the DCM would count it: a state and an event index, 2 bytes each.
        for (int b = 0; b < 4; ++b) mission[4 * e + b] = static_cast<std::byte>(event >> (8 * b));
        if (!per_mission) j.append(1, std::span<const std::byte>(mission).subspan(4 * e, 4));
      }
      if (per_mission) j.append(1, mission);
      const auto start = std::chrono::steady_clock::now();
      const std::error_code ec = j.sync();
      sync_us.push_back(
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
              .count());
      if (ec) {
        state.SkipWithError(("sync: " + ec.message()).c_str());
        break;
      }
    }
    // The latency of one sync() (write + fdatasync): its median and 99th percentile say
    // more than the mean on a disk shared with others.
    if (!sync_us.empty()) {
      std::sort(sync_us.begin(), sync_us.end());
      state.counters["sync_us_p50"] = sync_us[sync_us.size() / 2];
      state.counters["sync_us_p99"] = sync_us[sync_us.size() * 99 / 100];
    }
    state.counters["events_per_s"] = benchmark::Counter(
        static_cast<double>(state.iterations()) * events_per_mission, benchmark::Counter::kIsRate);
    state.counters["missions_per_s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
    state.counters["file_MB"] = static_cast<double>(j.bytes()) / 1e6;
  }
  std::filesystem::remove_all(dir);
}

// With fdatasync: two seconds each. Without: a fixed 10^4 missions (3.9 MB or 1.3 MB of file),
// so that its writeback (megabytes a second) does not slow the fdatasync of a following run.
BENCHMARK(BM_journal_missions)
    ->ArgNames({"per_mission", "sync"})
    ->Args({0, 1})
    ->Args({1, 1})
    ->MinTime(2.0)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_journal_missions)
    ->ArgNames({"per_mission", "sync"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Iterations(10000)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
