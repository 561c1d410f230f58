// The physical test bed (bench/README.md, "test bed"): the DCM's round trip over loopback TCP,
// plain and with TLS, against the same session in process, and Enki missions of the shipped
// arena under the open plant through each link. Run from the repository root (it reads
// examples/robot/). The TLS certificates are made at start in the system's temporary folder
// (tests/support/tls_certs.hpp).
//
// One iteration is two event round trips (find_enemy, avoid_enemy) or one mission; Time is per
// iteration. Counters: items_per_second = round trips per second; steps = control steps per
// mission; steps_per_second = control steps per second of wall time.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <filesystem>
#include <memory>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/io/model_file.hpp"
#include "musel/robot/enki/runner.hpp"
#include "support/tls_certs.hpp"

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

// A CA and a server certificate for 127.0.0.1, made once.
const musel::fixtures::test_pki& pki() {
  static const musel::fixtures::test_pki p = [] {
    const auto dir =
        std::filesystem::temp_directory_path() / ("musel-bench-tls-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return musel::fixtures::make_test_pki(dir);
  }();
  return p;
}

dcm_server_options tls_server() {
  dcm_server_options o;
  o.tls.cert_file = pki().server_cert;
  o.tls.key_file = pki().server_key;
  return o;
}

tcp_link_options tls_client() {
  tcp_link_options o;
  o.tls = tcp_link_tls{.ca_file = pki().ca};
  return o;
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

void BM_dcm_round_trip_tls(benchmark::State& state) {
  dcm_server server(open_plant(), tls_server());
  server.start();
  tcp_link link("127.0.0.1", server.port(), tls_client());
  round_trips(state, link);
  link.close();
  server.stop();
}
BENCHMARK(BM_dcm_round_trip_tls)->UseRealTime()->Unit(benchmark::kMicrosecond);

// Connecting: TCP, the TLS handshake (TLS 1.3, ECDSA P-256), the greeting.
void BM_dcm_connect(benchmark::State& state) {
  const bool tls = state.range(0) != 0;
  dcm_server server(open_plant(), tls ? tls_server() : dcm_server_options{});
  server.start();
  const tcp_link_options o = tls ? tls_client() : tcp_link_options{};
  for (auto _ : state) {
    tcp_link link("127.0.0.1", server.port(), o);
    benchmark::DoNotOptimize(link.session());
  }
  server.stop();
}
BENCHMARK(BM_dcm_connect)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("tls")
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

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

void BM_enki_mission_tls(benchmark::State& state) {
  dcm_server server(open_plant(), tls_server());
  server.start();
  tcp_link link("127.0.0.1", server.port(), tls_client());
  missions(state, link);
  link.close();
  server.stop();
}
BENCHMARK(BM_enki_mission_tls)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(200);

void BM_enki_mission_in_process(benchmark::State& state) {
  dcm d(open_plant());
  session_link link(d);
  missions(state, link);
}
BENCHMARK(BM_enki_mission_in_process)->Unit(benchmark::kMillisecond)->Iterations(200);

}  // namespace

BENCHMARK_MAIN();
