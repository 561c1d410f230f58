// The live view must not slow the robots (issue 14; bench/README.md, "live view"): robots run
// missions on the robot plant over TCP for a few seconds, once without the view
// (dcm_server_config::live off, no HTTP server) and once with it and `pages` open pages: each
// reads the stream and fetches what an update says changed (identification, performance,
// supervisor), as the page does. Each robot sends one event every `period` ms on a fixed
// schedule (the offered load is robots * 1000 / period events a second), or with period 0 as
// fast as it can (a round trip, then 1 ms of sleep: the two cores saturated). Counters:
// round-trip p50 and p99 (ms), round trips, sends late by more than 1 ms and schedule slots
// missed (period > 0), the 1-minute load average at the start, pages' updates per second each,
// and with the view the server's threads, descriptors and RSS (KiB) before the pages opened and
// after they closed.
#include <benchmark/benchmark.h>
#include <dirent.h>
#include <httplib.h>
#include <malloc.h>
#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/dcm/server.hpp"
#include "musel/io/model_file.hpp"
#include "view_load.hpp"

namespace {

using namespace musel;
using clock_type = std::chrono::steady_clock;

automaton robot_plant() {
  automaton g = build_plant(read_model(MUSEL_SOURCE_DIR "/examples/robot/plant.yaml"));
  apply_costs(g, read_costs_csv(MUSEL_SOURCE_DIR "/examples/robot/costs.csv"));
  return g;
}

std::size_t entries(const char* dir) {
  std::size_t n = 0;
  if (DIR* d = opendir(dir)) {
    while (readdir(d)) ++n;
    closedir(d);
  }
  return n;
}

std::size_t rss_kib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

double percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1,
                    static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5))];
}

// CPU time (ms) the threads named `name` have run, from /proc/self/task/*/schedstat.
double threads_cpu_ms(const std::string& name) {
  double ns = 0.0;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d)) {
      if (e->d_name[0] == '.') continue;
      const std::string task = std::string("/proc/self/task/") + e->d_name;
      std::string comm;
      std::getline(std::ifstream(task + "/comm"), comm);
      if (comm != name) continue;
      double run = 0.0;
      if (std::ifstream(task + "/schedstat") >> run) ns += run;
    }
    closedir(d);
  }
  return ns / 1e6;
}

double load_average() {
  double l = 0.0;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = 0.0;
    std::fclose(f);
  }
  return l;
}

struct run_result {
  std::vector<double> round_trips_ms;
  std::uint64_t late = 0, missed = 0;  // period > 0: sends > 1 ms late, slots skipped
  double load0 = 0.0, load1 = 0.0;
  // CPU ms a second while measuring: the view's threads (musel-view), the pages' readers.
  double view_cpu = 0.0, pages_cpu = 0.0;
  double updates_per_second = 0.0;  // per page
  std::uint64_t refused = 0;
  std::size_t threads0 = 0, threads1 = 0, fds0 = 0, fds1 = 0, rss0 = 0, rss1 = 0, rss_trimmed = 0;
  std::vector<std::size_t> rss_samples;  // KiB, every 10 s while measuring (with the view)
};

// view: 0 off, 1 on with the view's threads at nice +10 (http_view_options::nice = 10), 2 on
// at the robots' priority (nice 0, SCHED_OTHER), 3 on in SCHED_BATCH at nice 0
// (http_view_options::batch), 4 on in SCHED_BATCH at nice +5. period_ms: one event
// a robot every period_ms on a fixed schedule, or 0: as fast as it can.
run_result run(std::size_t robots, std::size_t pages, double seconds, int view_mode,
               int period_ms) {
  const bool view_on = view_mode != 0;
  dcm_server_config c;
  c.plant = robot_plant();
  c.live = view_on;
  auto d = std::make_shared<dcm>(std::move(c));
  dcm_server_options so;
  so.max_sessions_per_peer = 0;
  dcm_server srv(d, so);
  srv.start();
  std::optional<http_view> view;
  if (view_on) {
    http_view_options vo;
    vo.max_streams = std::max<std::size_t>(pages, 1) + 4;
    vo.nice = view_mode == 1 ? 10 : view_mode == 4 ? 5 : 0;
    vo.batch = view_mode == 3 || view_mode == 4;
    view.emplace(*d, std::move(vo));
    view->start();
    // As a page does when it opens; this also waits for Graphviz, which draws the plant once
    // at the view's start (a quarter of a second of CPU), so that it does not run into the
    // measurement.
    httplib::Client("127.0.0.1", view->port()).Get("/api/plant.svg");
  }
  const automaton& g = d->plant();
  run_result r;
  std::mutex m;
  std::atomic<bool> stop{false}, measuring{false};
  std::atomic<std::size_t> ready{0};
  std::atomic<std::uint64_t> refused{0}, late{0}, missed{0};
  const auto period = std::chrono::milliseconds(period_ms);
  std::vector<std::thread> fleet;
  for (std::size_t i = 0; i < robots; ++i)
    fleet.emplace_back([&, i] {
      pthread_setname_np(pthread_self(), "bench-robot");
      std::vector<double> mine;
      std::mt19937_64 rng(i + 1);
      tcp_link link("127.0.0.1", srv.port());
      dcm_reply reply = link.reset(i);
      ++ready;
      // The robots' schedules are spread over one period, so that they do not all send at once.
      auto next_send =
          clock_type::now() + period * static_cast<long>(i) / static_cast<long>(robots);
      for (int k = 0; !stop; ++k) {
        const std::optional<std::string> next = bench::next_robot_event(g, reply, k, rng);
        if (!next) {
          reply = link.reset(rng());
          continue;
        }
        const std::string& event = *next;
        if (period_ms > 0) {
          std::this_thread::sleep_until(next_send);
          if (measuring && clock_type::now() - next_send > std::chrono::milliseconds(1)) ++late;
        }
        const auto t0 = clock_type::now();
        reply = link.report(event);
        const auto t1 = clock_type::now();
        if (!reply.ok) ++refused;
        if (measuring) mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        if (period_ms == 0) {
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
          continue;
        }
        next_send += period;
        // A robot more than a period behind skips the slots it missed (and counts them).
        if (t1 - next_send > period) {
          const auto behind = (t1 - next_send) / period;
          if (measuring) missed += static_cast<std::uint64_t>(behind);
          next_send += period * behind;
        }
      }
      link.close();
      std::lock_guard lock(m);
      r.round_trips_ms.insert(r.round_trips_ms.end(), mine.begin(), mine.end());
    });
  while (ready < robots) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (view) {
    r.threads0 = entries("/proc/self/task");
    r.fds0 = entries("/proc/self/fd");
    r.rss0 = rss_kib();
  }
  std::atomic<bool> close_pages{false};
  std::atomic<std::uint64_t> updates{0};
  std::vector<std::thread> readers;
  for (std::size_t p = 0; view && p < pages; ++p)
    readers.emplace_back([&] {
      pthread_setname_np(pthread_self(), "bench-page");
      bench::read_page(view->port(), close_pages, [&] {
        if (measuring) ++updates;
      });
    });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // pages open, robots settle
  r.load0 = load_average();
  const double view_cpu0 = threads_cpu_ms("musel-view"), pages_cpu0 = threads_cpu_ms("bench-page");
  measuring = true;
  const auto m0 = clock_type::now();
  // RSS every 10 s while the pages read: a leak grows with the time, a cache plateaus.
  for (double left = seconds; left > 0; left -= 10) {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, 10.0)));
    if (view) r.rss_samples.push_back(rss_kib());
  }
  measuring = false;
  r.load1 = load_average();
  const double measured = std::chrono::duration<double>(clock_type::now() - m0).count();
  r.view_cpu = (threads_cpu_ms("musel-view") - view_cpu0) / measured;
  r.pages_cpu = (threads_cpu_ms("bench-page") - pages_cpu0) / measured;
  close_pages = true;
  for (std::thread& t : readers) t.join();
  if (view) {
    for (int k = 0; k < 500 && view->streams() > 0; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    r.threads1 = entries("/proc/self/task");
    r.fds1 = entries("/proc/self/fd");
    r.rss1 = rss_kib();
    // What glibc gives back when asked: the rest of rss1 - rss0 is memory in use (a leak) or
    // thread stacks; what goes is freed memory the allocator's arenas kept.
    malloc_trim(0);
    r.rss_trimmed = rss_kib();
  }
  stop = true;
  for (std::thread& t : fleet) t.join();
  if (view) view->stop();
  srv.stop();
  r.refused = refused;
  r.late = late;
  r.missed = missed;
  r.updates_per_second =
      pages ? static_cast<double>(updates) / static_cast<double>(pages) / measured : 0;
  return r;
}

void BM_robots_with_live_view(benchmark::State& state) {
  const auto robots = static_cast<std::size_t>(state.range(0));
  const auto pages = static_cast<std::size_t>(state.range(1));
  const auto mode = static_cast<int>(state.range(2));
  const bool view = mode != 0;
  const double seconds = static_cast<double>(state.range(3));
  const auto period = static_cast<int>(state.range(4));
  for (auto _ : state) {
    run_result r = run(robots, pages, seconds, mode, period);
    state.counters["round_trips"] = static_cast<double>(r.round_trips_ms.size());
    state.counters["load"] = r.load0;
    state.counters["load_end"] = r.load1;
    if (period > 0) {
      state.counters["late"] = static_cast<double>(r.late);
      state.counters["missed"] = static_cast<double>(r.missed);
    }
    state.counters["p50_ms"] = percentile(r.round_trips_ms, 0.50);
    state.counters["p99_ms"] = percentile(r.round_trips_ms, 0.99);
    state.counters["refused"] = static_cast<double>(r.refused);
    if (view) {
      state.counters["updates_per_s"] = r.updates_per_second;
      state.counters["view_cpu_ms_per_s"] = r.view_cpu;
      state.counters["pages_cpu_ms_per_s"] = r.pages_cpu;
      state.counters["threads"] = static_cast<double>(r.threads0);
      state.counters["threads_after"] = static_cast<double>(r.threads1);
      state.counters["fds"] = static_cast<double>(r.fds0);
      state.counters["fds_after"] = static_cast<double>(r.fds1);
      state.counters["rss_kib"] = static_cast<double>(r.rss0);
      state.counters["rss_after_kib"] = static_cast<double>(r.rss1);
      state.counters["rss_trimmed_kib"] = static_cast<double>(r.rss_trimmed);
      std::string trace;
      for (std::size_t kib : r.rss_samples) trace += " " + std::to_string(kib / 1024);
      std::fprintf(stderr, "pages %zu: RSS every 10 s (MB):%s\n", pages, trace.c_str());
    }
  }
}
// What the live picture costs a request, without sockets: one session in process walking the
// robot plant (the decision, else the first uncontrollable event; a reset every 30 events),
// without (live:0) and with (live:1) dcm_server_config::live.
void BM_session_event_in_process(benchmark::State& state) {
  dcm_server_config c;
  c.plant = robot_plant();
  c.live = state.range(0) != 0;
  dcm d(std::move(c));
  const automaton& g = d.plant();
  session_link link(d);
  dcm_reply r = link.reset(1);
  std::uint64_t k = 0;
  for (auto _ : state) {
    std::string_view event;
    if (r.decision) {
      event = *r.decision;
    } else {
      for (const transition& t : g.out(static_cast<state_id>(r.plant_state)))
        if (!g.events().controllable(t.event)) {
          event = g.events().name(t.event);
          break;
        }
    }
    if (event.empty() || ++k % 30 == 0)
      r = link.reset(k);
    else
      r = link.report(event);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_session_event_in_process)->Arg(0)->Arg(1)->ArgName("live");

// robots, pages, view, seconds, period (ms; 0: as fast as it can): at each period, four
// rounds of without the view, with it at the robots' priority (view:2), at nice +10 (view:1),
// in SCHED_BATCH (view:3) and in SCHED_BATCH at nice +5 (view:4), alternating; then the minute
// of 100 streams. Select with --benchmark_filter, e.g. 'view:[0-3]/seconds:10/period:10$'.
[[maybe_unused]] const bool registered = [] {
  auto add = [](int pages, int mode, int seconds, int period) {
    benchmark::RegisterBenchmark("BM_robots_with_live_view", BM_robots_with_live_view)
        ->Args({50, pages, mode, seconds, period})
        ->ArgNames({"robots", "pages", "view", "seconds", "period"})
        ->Iterations(1)
        ->Unit(benchmark::kSecond)
        ->UseRealTime();
  };
  for (int period : {0, 10, 5, 20})
    for (int round = 0; round < 4; ++round)
      for (int mode : {0, 2, 1, 3, 4}) add(mode ? 10 : 0, mode, 10, period);
  for (int period : {0, 10}) add(100, 1, 60, period);
  // MUSEL_BENCH_VIEW_LONG=1 adds 100 pages for three minutes (is the RSS growth a leak?).
  if (std::getenv("MUSEL_BENCH_VIEW_LONG"))
    for (int period : {0, 10}) add(100, 1, 180, period);
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
