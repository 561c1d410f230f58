// The binary plant format (bench/README.md, "binary plants"): writing and reading
// random_chain(n) (10 successors, the measure benchmark's chain, costs and χ) as .mbp, for
// n = 10^6 and 10^7. BM_read is read_binary_plant (map, every CRC and value checked, copy into
// the automaton); BM_read_rows reads the first half of the rows (read_binary_plant_rows, what
// one of two ranks reads); BM_info reads the header and the event table only. The file is
// written once per n to $MUSEL_BENCH_DIR (default /tmp) and removed at exit; the page cache
// holds it, so these are reads from memory, not from the disk.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "musel/generate/generate.hpp"
#include "musel/io/binary_plant.hpp"

namespace {

using namespace musel;
namespace fs = std::filesystem;

fs::path file_for(std::size_t n) {
  const char* dir = std::getenv("MUSEL_BENCH_DIR");
  return fs::path(dir ? dir : "/tmp") / ("bench_binary_plant." + std::to_string(n) + ".mbp");
}

struct cached_file {
  std::size_t n = 0;
  fs::path path;
  ~cached_file() {
    if (!path.empty()) fs::remove(path);
  }
};

const fs::path& plant_file(std::size_t n) {
  static cached_file c;
  if (c.n != n) {
    if (!c.path.empty()) fs::remove(c.path);
    c.path = file_for(n);
    write_binary_plant(random_chain(n, 10, 0.90, 0.99, 0.0, 2024), c.path);
    c.n = n;
  }
  return c.path;
}

void BM_write(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const automaton g = random_chain(n, 10, 0.90, 0.99, 0.0, 2024);
  const fs::path f = file_for(n).string() + ".w";
  for (auto _ : state) write_binary_plant(g, f);
  state.counters["MB"] = static_cast<double>(fs::file_size(f)) / 1e6;
  fs::remove(f);
}

void BM_read(benchmark::State& state) {
  const fs::path& f = plant_file(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    automaton g = read_binary_plant(f);
    benchmark::DoNotOptimize(g.transitions().data());
  }
  state.counters["MB"] = static_cast<double>(fs::file_size(f)) / 1e6;
}

void BM_read_rows(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const fs::path& f = plant_file(n);
  for (auto _ : state) {
    binary_plant_rows r = read_binary_plant_rows(f, 0, n / 2);
    benchmark::DoNotOptimize(r.transitions.data());
  }
}

void BM_info(benchmark::State& state) {
  const fs::path& f = plant_file(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    binary_plant_info i = read_binary_plant_info(f);
    benchmark::DoNotOptimize(i.events.get());
  }
}

}  // namespace

BENCHMARK(BM_write)
    ->Arg(1'000'000)
    ->Arg(10'000'000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2)
    ->UseRealTime();
BENCHMARK(BM_read)
    ->Arg(1'000'000)
    ->Arg(10'000'000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(5)
    ->UseRealTime();
BENCHMARK(BM_read_rows)
    ->Arg(1'000'000)
    ->Arg(10'000'000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(5)
    ->UseRealTime();
BENCHMARK(BM_info)->Arg(10'000'000)->Unit(benchmark::kMicrosecond)->Iterations(20)->UseRealTime();
BENCHMARK_MAIN();
