// Model files at speed (issue 15, item 2): reading and writing the random chain
// (random_chain(n, 10), written by write_automaton) as JSON and YAML, MB/s of text, against
// the yaml-cpp reader the streaming readers replaced (tests/support/model_yaml_cpp.cpp).
//
//     bench_io                                  the Google Benchmark cases
//     bench_io --write-chain N FILE             writes the chain of N states (10 successors)
//     bench_io --read FILE                      reads FILE once (for /usr/bin/time -v)
//     bench_io --read-legacy FILE               the same with the yaml-cpp reader
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "musel/generate/generate.hpp"
#include "musel/io/file_policy.hpp"
#include "musel/io/model_file.hpp"
#include "support/model_yaml_cpp.hpp"

namespace fs = std::filesystem;
using namespace musel;

namespace {

fs::path chain_file(std::size_t n, const char* ext) {
  const fs::path file = fs::temp_directory_path() / fmt::format("musel-bench-chain-{}{}", n, ext);
  if (!fs::exists(file)) write_automaton(random_chain(n, 10, 0.90, 0.99, 0.0, 1), file);
  return file;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void read_case(benchmark::State& state, const char* ext) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const fs::path file = chain_file(n, ext);
  for (auto _ : state) {
    model m = read_model(file);
    benchmark::DoNotOptimize(m.components.front().num_transitions());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * fs::file_size(file)));
}

void BM_ReadJson(benchmark::State& state) {
  read_case(state, ".json");
}
void BM_ReadYaml(benchmark::State& state) {
  read_case(state, ".yaml");
}

void BM_ReadLegacyYamlCpp(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const fs::path file = chain_file(n, ".json");
  const std::string text = slurp(file);
  for (auto _ : state) {
    model m = parse_model_yaml_cpp(text, file.string());
    benchmark::DoNotOptimize(m.components.front().num_transitions());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * text.size()));
}

void write_case(benchmark::State& state, const char* ext) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const automaton g = random_chain(n, 10, 0.90, 0.99, 0.0, 1);
  const fs::path file = fs::temp_directory_path() / fmt::format("musel-bench-out{}", ext);
  for (auto _ : state) write_automaton(g, file);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * fs::file_size(file)));
  fs::remove(file);
}

void BM_WriteJson(benchmark::State& state) {
  write_case(state, ".json");
}
void BM_WriteYaml(benchmark::State& state) {
  write_case(state, ".yaml");
}

}  // namespace

BENCHMARK(BM_ReadJson)->Arg(10'000)->Arg(100'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadYaml)->Arg(10'000)->Arg(100'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadLegacyYamlCpp)->Arg(10'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WriteJson)->Arg(100'000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_WriteYaml)->Arg(100'000)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  if (argc == 4 && std::strcmp(argv[1], "--write-chain") == 0) {
    write_automaton(random_chain(std::stoul(argv[2]), 10, 0.90, 0.99, 0.0, 1), argv[3]);
    return 0;
  }
  if (argc == 3 &&
      (std::strcmp(argv[1], "--read") == 0 || std::strcmp(argv[1], "--read-legacy") == 0)) {
    set_max_input_size(std::uint64_t{1} << 40);  // the 10^6-state JSON chain is 1.1 GB
    const auto t0 = std::chrono::steady_clock::now();
    const model m = std::strcmp(argv[1], "--read") == 0
                        ? read_model(argv[2])
                        : parse_model_yaml_cpp(slurp(argv[2]), argv[2]);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const automaton& g = m.components.front();
    std::size_t names = 0;
    for (const std::string& n : g.state_names_view())
      names += sizeof n + (n.size() > 15 ? n.size() + 1 : 0);
    const double bytes = static_cast<double>(g.num_transitions() * (sizeof(transition) + 8) +
                                             g.num_states() * (8 + 8 + 1) + names);
    fmt::print(
        "{} states, {} transitions in {:.3f} s ({:.1f} MB/s); the automaton holds {:.1f} MB\n",
        g.num_states(), g.num_transitions(), s,
        static_cast<double>(fs::file_size(argv[2])) / s / 1e6, bytes / 1e6);
    return 0;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
