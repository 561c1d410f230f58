// Robots' round trips while an operator loads a big supervisor (docs/protocol.md, "Load"):
// the measurement that tests/test_dcm_fleet_load.cpp checks with a margin and
// bench/bench_dcm_load.cpp records. A seeded random plant (random_chain: every state has the
// uncontrollable events e2 and e3), its permissive policy written to a supervisors folder,
// `robots` threads each with its own session doing event round trips 1 ms apart (robots
// between events, not spinning clients), and one operator session loading the policy by name.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel::fixtures {

struct fleet_load_result {
  std::vector<double> during_ms;  // round trips that began and ended while the load ran, sorted
  std::vector<double> idle_ms;    // those before the load began, sorted
  double load_seconds = 0.0;      // the operator's load request, sent to answered
  std::size_t supervisor_bytes = 0;
  std::uint64_t generation = 0;  // the DCM's after the load (2: it loaded)
  std::uint64_t errors = 0;      // refused round trips (none expected)
};

inline double percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(p * static_cast<double>(sorted.size() - 1) + 0.5);
  return sorted[std::min(k, sorted.size() - 1)];
}

// `link` is every session's link options (TLS, say); the server gets `server_tls`.
inline fleet_load_result measure_fleet_during_load(std::size_t states, std::size_t robots,
                                                   const std::filesystem::path& folder,
                                                   const dcm_tls_options& server_tls = {},
                                                   tcp_link_options link = {}) {
  using clock = std::chrono::steady_clock;
  dcm_server_config c;
  c.plant = random_chain(states, 4, 0.90, 0.99, 0.5, 11);
  c.decide = decide_mode::sample;
  {
    // The permissive policy as musel synthesize --json writes it, written here directly
    // (state_feedback_json builds an ordered_json object, whose inserts are linear: quadratic
    // for 10^6 states).
    const automaton& g = c.plant;
    std::string text = "{\"enabled\": {";
    for (state_id q = 0; q < g.num_states(); ++q) {
      text += q ? ",\n" : "\n";
      text += "  \"" + g.state_name(q) + "\": [";
      bool first = true;
      for (const transition& t : g.out(q))
        if (g.events().controllable(t.event)) {
          text += first ? "\"" : ", \"";
          text += g.events().name(t.event);
          text += '"';
          first = false;
        }
      text += ']';
    }
    text += "\n}}\n";
    write_file_atomically(folder / "big.json", text);
  }
  fleet_load_result r;
  r.supervisor_bytes = static_cast<std::size_t>(std::filesystem::file_size(folder / "big.json"));
  dcm_server_options o;
  o.load = {.folder = folder, .max_bytes = std::size_t{1} << 31};
  o.tls = server_tls;
  dcm_server srv(std::move(c), std::move(o));
  srv.start();
  link.timeout = std::chrono::milliseconds(120'000);

  struct sample {
    clock::time_point start, end;
  };
  std::mutex m;
  std::vector<sample> samples;
  std::atomic<bool> stop{false};
  std::atomic<std::size_t> ready{0};
  std::atomic<std::uint64_t> errors{0};
  std::vector<std::thread> fleet;
  for (std::size_t i = 0; i < robots; ++i)
    fleet.emplace_back([&, i] {
      std::vector<sample> mine;
      tcp_link robot("127.0.0.1", srv.port(), link);
      robot.reset(i + 1);
      ++ready;
      for (std::size_t k = 0; !stop; ++k) {
        const auto t0 = clock::now();
        const dcm_reply reply = robot.report(k % 2 ? "e3" : "e2");
        mine.push_back({t0, clock::now()});
        if (!reply.ok) ++errors;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      robot.close();
      std::lock_guard lock(m);
      samples.insert(samples.end(), mine.begin(), mine.end());
    });
  while (ready < robots) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the idle figures
  tcp_link op("127.0.0.1", srv.port(), link);
  const auto l0 = clock::now();
  std::optional<std::string> failure;
  try {
    op.load("big.json");
  } catch (const std::exception& e) {
    failure = e.what();
  }
  const auto l1 = clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  for (std::thread& t : fleet) t.join();
  op.close();
  r.generation = srv.model().generation();
  srv.stop();
  if (failure) throw std::runtime_error("the load failed: " + *failure);
  r.load_seconds = std::chrono::duration<double>(l1 - l0).count();
  r.errors = errors;
  for (const sample& s : samples) {
    const double ms = std::chrono::duration<double, std::milli>(s.end - s.start).count();
    if (s.start >= l0 && s.end <= l1) r.during_ms.push_back(ms);
    if (s.end < l0) r.idle_ms.push_back(ms);
  }
  std::sort(r.during_ms.begin(), r.during_ms.end());
  std::sort(r.idle_ms.begin(), r.idle_ms.end());
  return r;
}

}  // namespace musel::fixtures
