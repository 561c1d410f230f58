// Synchronous composition on products of 10^6 to 10^7 states.
//
//   bench_compose                      Google Benchmark run (time, states/s, transitions/s)
//   bench_compose --peak <case> <n>    one composition in a fresh process; prints the peak
//                                      resident set (VmHWM) and the resident set before it
//   bench_compose --write <case> <n> <dir>
//                                      writes the case's parts as <dir>/part1.yaml, ... so
//                                      that `musel compose` can be timed on the same product
//
// The benchmark itself starts the --peak child for each case (a fresh process, so the peak
// belongs to that one composition and not to earlier, larger cases) and reports its figures
// as the counters peak_B_per_tr (the growth of VmHWM over the resident set before composing,
// per result transition) and rss_MB. states_per_s is by the wall clock, states_per_cpu_s by
// the process's CPU time (the composition is single-threaded).
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "musel/compose/compose.hpp"
#include "musel/io/model_file.hpp"

extern char** environ;

namespace {

using namespace musel;

// A deterministic automaton in which every state is reachable: state i > 0 first gets an edge
// from a random earlier state, then each state gets up to `degree` distinct events with random
// targets. Event names are prefix + index, so a second call with another prefix gives a
// renamed copy on its own table (same seed, same structure).
automaton random_automaton(std::uint64_t seed, std::size_t states, std::size_t events,
                           std::size_t degree, const std::vector<std::string>& names) {
  std::mt19937_64 rng(seed);
  auto table = std::make_shared<event_table>();
  // Controllability follows the name (last digit even), so that copies agree on shared names.
  for (std::size_t e = 0; e < events; ++e) table->add(names[e], (names[e].back() - '0') % 2 == 0);
  automaton_builder b(table);
  b.reserve(states, states * degree);
  for (std::size_t s = 0; s < states; ++s) b.add_state({}, s == 0 ? 0.5 : 0.0);
  std::vector<std::vector<unsigned char>> used(states, std::vector<unsigned char>(events, 0));
  std::vector<std::size_t> out(states, 0);
  auto uniform = [&](std::size_t n) {
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng);
  };
  for (std::size_t s = 1; s < states; ++s) {
    for (;;) {
      const std::size_t from = uniform(s);
      if (out[from] >= degree) continue;
      std::size_t e = uniform(events);
      while (used[from][e]) e = (e + 1) % events;
      used[from][e] = 1;
      ++out[from];
      b.add_transition(static_cast<state_id>(from), static_cast<event_id>(e),
                       static_cast<state_id>(s));
      break;
    }
  }
  for (std::size_t s = 0; s < states; ++s) {
    while (out[s] < degree) {
      std::size_t e = uniform(events);
      while (used[s][e]) e = (e + 1) % events;
      used[s][e] = 1;
      ++out[s];
      b.add_transition(static_cast<state_id>(s), static_cast<event_id>(e),
                       static_cast<state_id>(uniform(states)));
    }
  }
  b.set_initial(0);
  return std::move(b).build();
}

std::vector<std::string> event_names(const std::string& prefix, std::size_t n) {
  std::vector<std::string> v;
  for (std::size_t e = 0; e < n; ++e) v.push_back(fmt::format("{}{}", prefix, e));
  return v;
}

// The inputs of one case.
struct inputs {
  std::vector<automaton> parts;
  std::vector<const automaton*> ptrs() const {
    std::vector<const automaton*> v;
    for (const auto& g : parts) v.push_back(&g);
    return v;
  }
};

// "three": three random automata of `n` states over one table, each with 4 private events and
// one event shared with each of the other two (out-degree 3 of 6 events).
// "self": a random n-state automaton with 10 events (out-degree 5) and a copy of it whose
// events are renamed, on its own table: all events interleave, so the product has n^2 states
// and 10 n^2 transitions (the AGV-like case).
inputs make_case(const std::string& which, std::size_t n) {
  inputs in;
  if (which == "three") {
    auto shared = [](int a, int b) { return fmt::format("s{}{}", std::min(a, b), std::max(a, b)); };
    for (int i = 0; i < 3; ++i) {
      std::vector<std::string> names = event_names(fmt::format("p{}_", i), 4);
      names.push_back(shared(i, (i + 1) % 3));
      names.push_back(shared(i, (i + 2) % 3));
      in.parts.push_back(random_automaton(100 + static_cast<std::uint64_t>(i), n, 6, 3, names));
    }
  } else if (which == "self") {
    in.parts.push_back(random_automaton(7, n, 10, 5, event_names("a", 10)));
    in.parts.push_back(random_automaton(7, n, 10, 5, event_names("b", 10)));
  } else {
    throw std::invalid_argument("unknown case " + which);
  }
  return in;
}

std::size_t status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) return std::stoul(line.substr(std::strlen(key)));
  return 0;
}

double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// MUSEL_BENCH_COMPOSE_INDEX=hash measures the hash table where the dense index would be used.
compose_options quiet() {
  compose_options o;
  o.name_states = false;
  if (const char* index = std::getenv("MUSEL_BENCH_COMPOSE_INDEX");
      index && std::string(index) == "hash")
    o.index = compose_index::hash;
  return o;
}

int peak_main(const std::string& which, std::size_t n) {
  inputs in = make_case(which, n);
  const std::size_t before = status_kb("VmRSS:");
  composition c = compose(in.ptrs(), quiet());
  const std::size_t peak = status_kb("VmHWM:");
  std::printf("%zu %zu %zu %zu\n", before, peak, c.plant.num_states(), c.plant.num_transitions());
  return 0;
}

int write_main(const std::string& which, std::size_t n, const std::string& dir) {
  inputs in = make_case(which, n);
  for (std::size_t i = 0; i < in.parts.size(); ++i) {
    const std::string file = fmt::format("{}/part{}.yaml", dir, i + 1);
    write_automaton(in.parts[i], file);
    std::printf("%s: %zu states, %zu transitions\n", file.c_str(), in.parts[i].num_states(),
                in.parts[i].num_transitions());
  }
  return 0;
}

struct peak_figures {
  double before_kb = 0, peak_kb = 0, states = 0, transitions = 0;
};

peak_figures run_peak_child(const std::string& which, std::size_t n) {
  int fd[2];
  if (pipe(fd) != 0) throw std::runtime_error("pipe failed");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, fd[0]);
  std::string size = std::to_string(n);
  std::string self = "/proc/self/exe", flag = "--peak";
  char* argv[] = {self.data(), flag.data(), const_cast<char*>(which.c_str()), size.data(), nullptr};
  pid_t pid = 0;
  if (posix_spawn(&pid, "/proc/self/exe", &actions, nullptr, argv, environ) != 0)
    throw std::runtime_error("posix_spawn failed");
  posix_spawn_file_actions_destroy(&actions);
  close(fd[1]);
  std::string text;
  char buf[256];
  for (ssize_t k; (k = read(fd[0], buf, sizeof buf)) > 0;)
    text.append(buf, static_cast<std::size_t>(k));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  peak_figures p;
  if (std::sscanf(text.c_str(), "%lf %lf %lf %lf", &p.before_kb, &p.peak_kb, &p.states,
                  &p.transitions) != 4)
    throw std::runtime_error("peak child printed no figures");
  return p;
}

void bench(benchmark::State& state, const std::string& which) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const peak_figures peak = run_peak_child(which, n);
  inputs in = make_case(which, n);
  const auto parts = in.ptrs();
  std::size_t states = 0, transitions = 0;
  double cpu_seconds = 0;
  for (auto _ : state) {
    const double cpu_start = process_cpu_seconds();
    composition c = compose(parts, quiet());
    cpu_seconds += process_cpu_seconds() - cpu_start;
    states = c.plant.num_states();
    transitions = c.plant.num_transitions();
    benchmark::DoNotOptimize(c.origin.data());
    state.PauseTiming();
    c = composition{};  // freeing is not part of the composition
    state.ResumeTiming();
  }
  state.counters["states"] = static_cast<double>(states);
  state.counters["transitions"] = static_cast<double>(transitions);
  state.counters["states_per_s"] = benchmark::Counter(
      static_cast<double>(states), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["trans_per_s"] = benchmark::Counter(static_cast<double>(transitions),
                                                     benchmark::Counter::kIsIterationInvariantRate);
  // On a shared machine the wall clock also counts time spent waiting for a core; the
  // process's CPU time does not.
  state.counters["states_per_cpu_s"] =
      static_cast<double>(states) * static_cast<double>(state.iterations()) / cpu_seconds;
  state.counters["peak_B_per_tr"] = (peak.peak_kb - peak.before_kb) * 1024.0 / peak.transitions;
  state.counters["rss_MB"] = peak.peak_kb / 1024.0;
}

}  // namespace

BENCHMARK_CAPTURE(bench, three, std::string("three"))
    ->Arg(100)
    ->Arg(139)
    ->Arg(200)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK_CAPTURE(bench, self, std::string("self"))
    ->Arg(1000)
    ->Arg(2000)
    ->Arg(3066)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

int main(int argc, char** argv) {
  if (argc == 4 && std::strcmp(argv[1], "--peak") == 0)
    return peak_main(argv[2], std::stoul(argv[3]));
  if (argc == 5 && std::strcmp(argv[1], "--write") == 0)
    return write_main(argv[2], std::stoul(argv[3]), argv[4]);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
