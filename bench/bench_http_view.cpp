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
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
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

// One robot's sending schedule: with a period, a send every period from `next` (a robot more
// than a period behind skips the slots it missed and counts them); without (0), as fast as it
// can with 1 ms between round trips. Counts go to the run's shared counters while `counting`.
struct send_schedule {
  std::chrono::milliseconds period;
  clock_type::time_point next;

  // Before a send: sleeps until its slot; a send that starts over 1 ms late is counted.
  void wait(bool counting, std::atomic<std::uint64_t>& late) {
    if (period.count() == 0) return;
    std::this_thread::sleep_until(next);
    if (counting && clock_type::now() - next > std::chrono::milliseconds(1)) ++late;
  }
  // After the reply (at `t1`): the next slot.
  void advance(clock_type::time_point t1, bool counting, std::atomic<std::uint64_t>& missed) {
    if (period.count() == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      return;
    }
    next += period;
    if (t1 - next > period) {
      const auto behind = (t1 - next) / period;
      if (counting) missed += static_cast<std::uint64_t>(behind);
      next += period * behind;
    }
  }
};

http_view_options view_options(int view_mode, std::size_t pages) {
  http_view_options vo;
  vo.max_streams = std::max<std::size_t>(pages, 1) + 4;
  vo.nice = view_mode == 1 ? 10 : view_mode == 4 ? 5 : 0;
  vo.scheduling = view_mode == 3 || view_mode == 4   ? view_scheduling::batch
                  : view_mode == 5 || view_mode == 6 ? view_scheduling::idle
                                                     : view_scheduling::normal;
  return vo;
}

void page_reader_priority(int view_mode) {
  pthread_setname_np(pthread_self(), "bench-page");
  if (view_mode >= 6) {
    sched_param param{};
    pthread_setschedparam(pthread_self(), SCHED_IDLE, &param);
  }
}

// view: 0 off, 1 on with the view's threads at nice +10 (http_view_options::nice = 10), 2 on
// at the robots' priority (nice 0, SCHED_OTHER), 3 on in SCHED_BATCH at nice 0
// (view_scheduling::batch), 4 on in SCHED_BATCH at nice +5, 5 on in SCHED_IDLE
// (view_scheduling::idle); 6 and 7 as 5 and 2 with the pages' readers in SCHED_IDLE too, as
// browsers on another machine (their CPU then is what the robots leave). period_ms: one event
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
    view.emplace(*d, view_options(view_mode, pages));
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
      send_schedule schedule{
          period, clock_type::now() + period * static_cast<long>(i) / static_cast<long>(robots)};
      for (int k = 0; !stop; ++k) {
        const std::optional<std::string> next = bench::next_robot_event(g, reply, k, rng);
        if (!next) {
          reply = link.reset(rng());
          continue;
        }
        schedule.wait(measuring, late);
        const auto t0 = clock_type::now();
        reply = link.report(*next);
        const auto t1 = clock_type::now();
        if (!reply.ok) ++refused;
        if (measuring) mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        schedule.advance(t1, measuring, missed);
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
      page_reader_priority(view_mode);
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

// Every run's round trips by (period, view mode), for the pooled p99 printed at the end.
struct pooled_key {
  int period = 0, mode = 0;
  auto operator<=>(const pooled_key&) const = default;
};
std::map<pooled_key, std::vector<std::vector<double>>>& pooled_runs() {
  static std::map<pooled_key, std::vector<std::vector<double>>> runs;
  return runs;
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
    if (pages <= 10) pooled_runs()[{period, mode}].push_back(std::move(r.round_trips_ms));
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
// The same comparison with the machine's drift taken out: two DCMs in this process at once,
// one without the view (dcm_server_config::live off, no HTTP server) and one with it and
// `pages` pages reading it, and the robots talking to one, then the other, in phases of
// `phase_ms` (each robot has a session on both and walks each where it left it). While the
// robots talk to the first, the second's fleet does not change and, once it has announced the
// last changes, its view sends nothing, so each phase is a run with or without the view, and
// a pair of phases sees the same machine. The first `settle_ms` of every phase are not
// measured: the view announces the figures at most once a second, so the last changes of a
// phase with the view can still be sent up to a second into the next (1100 ms leaves that
// out; the counters updates_off and view_cpu_off show what is left). Round trips that began
// in the phase before are left out too.
struct interleaved_result {
  std::vector<std::vector<double>> phases;  // ms, by phase; even: without the view
  // CPU ms a second of the view's threads and of the pages' readers (view:8: the burner's),
  // over the phases without ([0]) and with ([1]) the view.
  std::array<double, 2> view_cpu{}, pages_cpu{};
  // Per page and second, over the phases without ([0]) and with ([1]) the view.
  std::array<double, 2> updates_per_second{};
  std::uint64_t late = 0, missed = 0, refused = 0;
  double load0 = 0.0, load1 = 0.0;
};

interleaved_result run_interleaved(std::size_t robots, std::size_t pages, double seconds,
                                   int view_mode, int period_ms, int phase_ms, int settle_ms) {
  auto make_dcm = [](bool live) {
    dcm_server_config c;
    c.plant = robot_plant();
    c.live = live;
    return std::make_shared<dcm>(std::move(c));
  };
  dcm_server_options so;
  so.max_sessions_per_peer = 0;
  // view:0: both DCMs without the view, a check of the method (the change should be 0).
  // view:8: neither has the view, but in the second's phases a thread at the robots' priority
  // burns 2.5 ms of CPU every 100 ms (the view's and its pages' CPU together at 10 ms): does
  // the method see that much work?
  const bool burner = view_mode == 8;
  if (view_mode == 0 || burner) {
    pages = 0;
    view_mode = 0;
  }
  auto d_off = make_dcm(false), d_on = make_dcm(view_mode != 0);
  dcm_server off(d_off, so), on(d_on, so);
  off.start();
  on.start();
  std::optional<http_view> view;
  if (view_mode != 0) {
    view.emplace(*d_on, view_options(view_mode, pages));
    view->start();
    httplib::Client("127.0.0.1", view->port()).Get("/api/plant.svg");  // waits for Graphviz
  }
  const automaton& g = d_on->plant();
  const auto phase_length = std::chrono::milliseconds(phase_ms);
  const auto settle = std::chrono::milliseconds(settle_ms);
  const std::size_t phases = static_cast<std::size_t>(seconds * 1000.0 / phase_ms) / 2 * 2;
  interleaved_result r;
  r.phases.resize(phases);
  std::mutex m;
  std::atomic<bool> stop{false};
  std::atomic<std::size_t> ready{0};
  std::atomic<long> phase{-1};                            // -1: warming up, else the phase now
  std::atomic<clock_type::duration::rep> phase_start{0};  // since the epoch of clock_type
  std::atomic<std::uint64_t> refused{0}, late{0}, missed{0};
  const auto period = std::chrono::milliseconds(period_ms);
  std::vector<std::thread> fleet;
  for (std::size_t i = 0; i < robots; ++i)
    fleet.emplace_back([&, i] {
      pthread_setname_np(pthread_self(), "bench-robot");
      std::vector<std::vector<double>> mine(phases);
      std::mt19937_64 rng(i + 1);
      std::array<std::unique_ptr<tcp_link>, 2> links{
          std::make_unique<tcp_link>("127.0.0.1", off.port()),
          std::make_unique<tcp_link>("127.0.0.1", on.port())};
      std::array<dcm_reply, 2> replies{links[0]->reset(i), links[1]->reset(i)};
      std::array<int, 2> steps{0, 0};
      ++ready;
      send_schedule schedule{
          period, clock_type::now() + period * static_cast<long>(i) / static_cast<long>(robots)};
      while (!stop) {
        schedule.wait(phase >= 0, late);
        const long at = phase.load();
        const int which = at < 0 ? 0 : static_cast<int>(at % 2);
        dcm_reply& reply = replies[which];
        const std::optional<std::string> next =
            bench::next_robot_event(g, reply, steps[which]++, rng);
        const auto t0 = clock_type::now();
        reply = next ? links[which]->report(*next) : links[which]->reset(rng());
        const auto t1 = clock_type::now();
        if (!reply.ok) ++refused;
        // Counted when the phase is the same at the end and past its settle time.
        if (at >= 0 && phase.load() == at && static_cast<std::size_t>(at) < phases &&
            t0.time_since_epoch() - clock_type::duration(phase_start.load()) >= settle)
          mine[static_cast<std::size_t>(at)].push_back(
              std::chrono::duration<double, std::milli>(t1 - t0).count());
        schedule.advance(t1, phase >= 0, missed);
      }
      for (auto& l : links) l->close();
      std::lock_guard lock(m);
      for (std::size_t k = 0; k < phases; ++k)
        r.phases[k].insert(r.phases[k].end(), mine[k].begin(), mine[k].end());
    });
  while (ready < robots) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::atomic<bool> close_pages{false};
  std::array<std::atomic<std::uint64_t>, 2> updates{};
  std::vector<std::thread> readers;
  for (std::size_t p = 0; p < pages; ++p)
    readers.emplace_back([&] {
      page_reader_priority(view_mode);
      bench::read_page(view->port(), close_pages, [&] {
        if (const long at = phase.load(); at >= 0) ++updates[at % 2];
      });
    });
  std::thread burn;
  if (burner)
    burn = std::thread([&] {
      pthread_setname_np(pthread_self(), "bench-burner");
      while (!stop) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        if (phase < 0 || phase % 2 == 0) continue;
        const auto until = clock_type::now() + std::chrono::microseconds(2500);
        while (clock_type::now() < until) {
        }
      }
    });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  r.load0 = load_average();
  const char* worker = burner ? "bench-burner" : "musel-view";
  double view_at = 0.0, pages_at = 0.0;
  std::array<std::uint64_t, 2> measured_updates{};
  const auto m0 = clock_type::now();
  double settled = 0.0;  // seconds measured, per side
  for (std::size_t k = 0; k < phases; ++k) {
    const auto start = m0 + phase_length * static_cast<long>(k);
    phase_start = start.time_since_epoch().count();
    phase = static_cast<long>(k);
    // The CPU over the measured part of the phase only (after `settle`).
    std::this_thread::sleep_until(start + settle);
    const auto from = clock_type::now();
    view_at = threads_cpu_ms(worker);
    pages_at = threads_cpu_ms("bench-page");
    const std::uint64_t updates_at = updates[k % 2];
    std::this_thread::sleep_until(start + phase_length);
    r.view_cpu[k % 2] += threads_cpu_ms(worker) - view_at;
    r.pages_cpu[k % 2] += threads_cpu_ms("bench-page") - pages_at;
    measured_updates[k % 2] += updates[k % 2] - updates_at;
    if (k % 2 == 0) settled += std::chrono::duration<double>(clock_type::now() - from).count();
  }
  phase = static_cast<long>(phases);
  r.load1 = load_average();
  for (int side = 0; side < 2; ++side) {
    r.view_cpu[side] /= settled;
    r.pages_cpu[side] /= settled;
    if (pages > 0)
      r.updates_per_second[side] =
          static_cast<double>(measured_updates[side]) / static_cast<double>(pages) / settled;
  }
  close_pages = true;
  for (std::thread& t : readers) t.join();
  stop = true;
  for (std::thread& t : fleet) t.join();
  if (burn.joinable()) burn.join();
  if (view) view->stop();
  on.stop();
  off.stop();
  r.refused = refused;
  r.late = late;
  r.missed = missed;
  return r;
}

// The p99 of phases `pick` (repeats allowed) of `phases`, pooled, into `scratch`.
double phases_p99(const std::vector<std::vector<double>>& phases,
                  const std::vector<std::size_t>& pick, std::vector<double>& scratch) {
  scratch.clear();
  for (std::size_t k : pick) scratch.insert(scratch.end(), phases[k].begin(), phases[k].end());
  if (scratch.empty()) return 0.0;
  const auto at = static_cast<std::size_t>(0.99 * static_cast<double>(scratch.size() - 1) + 0.5);
  std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(at),
                   scratch.end());
  return scratch[at];
}

void BM_robots_view_interleaved(benchmark::State& state) {
  const auto robots = static_cast<std::size_t>(state.range(0));
  const auto pages = static_cast<std::size_t>(state.range(1));
  const auto mode = static_cast<int>(state.range(2));
  const double seconds = static_cast<double>(state.range(3));
  const auto period = static_cast<int>(state.range(4));
  const auto phase_ms = static_cast<int>(state.range(5));
  const auto settle_ms = static_cast<int>(state.range(6));
  for (auto _ : state) {
    interleaved_result r =
        run_interleaved(robots, pages, seconds, mode, period, phase_ms, settle_ms);
    // Pairs of phases (without, with): the pooled p99 of each side, and a 95 % interval for
    // its change from resampling pairs (a pair shares the machine's state; pairs do not).
    const std::size_t pairs = r.phases.size() / 2;
    std::vector<std::size_t> without, with;
    for (std::size_t k = 0; k < pairs; ++k) {
      without.push_back(2 * k);
      with.push_back(2 * k + 1);
    }
    std::vector<double> scratch;
    const double p_off = phases_p99(r.phases, without, scratch);
    const double p_on = phases_p99(r.phases, with, scratch);
    std::mt19937_64 rng(14);
    std::vector<double> changes;
    std::vector<std::size_t> a, b;
    for (int rep = 0; rep < 1000 && pairs > 0; ++rep) {
      a.clear();
      b.clear();
      for (std::size_t k = 0; k < pairs; ++k) {
        const std::size_t pick = rng() % pairs;
        a.push_back(2 * pick);
        b.push_back(2 * pick + 1);
      }
      const double z = phases_p99(r.phases, a, scratch);
      if (z > 0) changes.push_back(phases_p99(r.phases, b, scratch) / z - 1.0);
    }
    std::sort(changes.begin(), changes.end());
    // Pairs whose with-view phase had the larger p99: half of them if the view changes nothing.
    std::size_t worse = 0, trips = 0;
    std::vector<std::size_t> one(1);
    for (std::size_t k = 0; k < pairs; ++k) {
      one[0] = 2 * k;
      const double x = phases_p99(r.phases, one, scratch);
      one[0] = 2 * k + 1;
      if (phases_p99(r.phases, one, scratch) > x) ++worse;
      trips += r.phases[2 * k].size() + r.phases[2 * k + 1].size();
    }
    state.counters["pairs"] = static_cast<double>(pairs);
    state.counters["round_trips"] = static_cast<double>(trips);
    state.counters["p99_off_ms"] = p_off;
    state.counters["p99_on_ms"] = p_on;
    state.counters["change_pct"] = p_off > 0 ? 100.0 * (p_on / p_off - 1.0) : 0.0;
    state.counters["lo95_pct"] =
        changes.empty() ? 0.0 : 100.0 * changes[changes.size() * 25 / 1000];
    state.counters["hi95_pct"] =
        changes.empty() ? 0.0 : 100.0 * changes[changes.size() * 975 / 1000];
    state.counters["pairs_worse"] = static_cast<double>(worse);
    state.counters["updates_off"] = r.updates_per_second[0];
    state.counters["updates_on"] = r.updates_per_second[1];
    state.counters["view_cpu_off"] = r.view_cpu[0];
    state.counters["view_cpu_on"] = r.view_cpu[1];
    state.counters["pages_cpu_off"] = r.pages_cpu[0];
    state.counters["pages_cpu_on"] = r.pages_cpu[1];
    state.counters["late"] = static_cast<double>(r.late);
    state.counters["missed"] = static_cast<double>(r.missed);
    state.counters["refused"] = static_cast<double>(r.refused);
    state.counters["load"] = r.load0;
    state.counters["load_end"] = r.load1;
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
// in SCHED_BATCH (view:3), in SCHED_BATCH at nice +5 (view:4), in SCHED_IDLE (view:5), and
// view:6 and view:7 (5 and 2 with the pages' readers in SCHED_IDLE), alternating; then the minute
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
  // MUSEL_BENCH_VIEW_ROUNDS=N: N rounds instead of four.
  const char* rounds_text = std::getenv("MUSEL_BENCH_VIEW_ROUNDS");
  const int rounds = rounds_text ? std::max(1, std::atoi(rounds_text)) : 4;
  for (int period : {0, 10, 5, 20})
    for (int round = 0; round < rounds; ++round)
      for (int mode : {0, 2, 1, 3, 4, 5, 6, 7}) add(mode ? 10 : 0, mode, 10, period);
  for (int period : {0, 10}) add(100, 1, 60, period);
  // Interleaved: robots, pages, view, seconds, period, phase and settle (ms); view:0 is the
  // check of the method (both DCMs without the view), view:8 its positive control (a burner
  // instead of the view), the others as above. MUSEL_BENCH_VIEW_SECONDS=S: S seconds, not 120.
  const char* seconds_text = std::getenv("MUSEL_BENCH_VIEW_SECONDS");
  const int interleaved_seconds = seconds_text ? std::max(4, std::atoi(seconds_text)) : 120;
  for (int period : {10, 5})
    for (int mode : {0, 8, 2, 1, 3, 4, 5, 6, 7})
      benchmark::RegisterBenchmark("BM_robots_view_interleaved", BM_robots_view_interleaved)
          ->Args({50, 10, mode, interleaved_seconds, period, 3000, 1100})
          ->ArgNames({"robots", "pages", "view", "seconds", "period", "phase_ms", "settle_ms"})
          ->Iterations(1)
          ->Unit(benchmark::kSecond)
          ->UseRealTime();
  // MUSEL_BENCH_VIEW_LONG=1 adds 100 pages for three minutes (is the RSS growth a leak?).
  if (std::getenv("MUSEL_BENCH_VIEW_LONG"))
    for (int period : {0, 10}) add(100, 1, 180, period);
  return true;
}();

// The p99 of the round trips of runs `pick` (indices into `tails`, repeats allowed), each run
// given by its largest samples in descending order (enough of them for any pick of that many
// runs) and its number of samples.
double pooled_p99(const std::vector<std::vector<double>>& tails,
                  const std::vector<std::size_t>& sizes, const std::vector<std::size_t>& pick,
                  std::vector<double>& scratch) {
  scratch.clear();
  std::size_t n = 0;
  for (std::size_t i : pick) {
    scratch.insert(scratch.end(), tails[i].begin(), tails[i].end());
    n += sizes[i];
  }
  if (n == 0) return 0.0;
  // percentile()'s index, counted from the top.
  const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(n - 1) + 0.5);
  const std::size_t from_top = std::min(n - 1 - k, scratch.size() - 1);
  std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(from_top),
                   scratch.end(), std::greater<>());
  return scratch[from_top];
}

// After the runs: per period and view mode, the p99 of all its runs' round trips together, and
// its change against the runs without the view with a 95 % interval from resampling whole runs
// (a run's own tail moves with the machine, so runs, not round trips, are the samples).
void print_pooled() {
  struct mode_tails {
    std::vector<std::vector<double>> tails;
    std::vector<std::size_t> sizes;
  };
  std::map<pooled_key, mode_tails> modes;
  for (auto& [key, runs] : pooled_runs()) {
    std::size_t largest = 0;
    for (const auto& r : runs) largest = std::max(largest, r.size());
    const std::size_t keep = runs.size() * largest / 100 + 2;
    mode_tails& t = modes[key];
    for (auto& r : runs) {
      // Sorted ascending by percentile(): the tail is its end, reversed.
      t.tails.emplace_back(r.rbegin(),
                           r.rbegin() + static_cast<std::ptrdiff_t>(std::min(keep, r.size())));
      t.sizes.push_back(r.size());
    }
  }
  if (modes.empty()) return;
  std::printf(
      "\npooled p99 (all runs' round trips together), change against the runs without "
      "the view, 95 %% interval from resampling runs:\n");
  std::printf("%7s %5s %5s %12s %10s %20s\n", "period", "view", "runs", "p99_ms", "change",
              "95% interval");
  std::mt19937_64 rng(14);
  std::vector<double> scratch;
  for (const auto& [key, t] : modes) {
    std::vector<std::size_t> all(t.tails.size());
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
    const double p99 = pooled_p99(t.tails, t.sizes, all, scratch);
    const auto off = modes.find({key.period, 0});
    if (key.mode == 0 || off == modes.end()) {
      std::printf("%7d %5d %5zu %12.3f\n", key.period, key.mode, all.size(), p99);
      continue;
    }
    std::vector<std::size_t> all_off(off->second.tails.size());
    for (std::size_t i = 0; i < all_off.size(); ++i) all_off[i] = i;
    const double base = pooled_p99(off->second.tails, off->second.sizes, all_off, scratch);
    std::vector<double> ratios;
    std::vector<std::size_t> pick, pick_off;
    for (int b = 0; b < 2000; ++b) {
      pick.clear();
      pick_off.clear();
      for (std::size_t i = 0; i < all.size(); ++i) pick.push_back(rng() % all.size());
      for (std::size_t i = 0; i < all_off.size(); ++i) pick_off.push_back(rng() % all_off.size());
      const double a = pooled_p99(t.tails, t.sizes, pick, scratch);
      const double z = pooled_p99(off->second.tails, off->second.sizes, pick_off, scratch);
      if (z > 0) ratios.push_back(a / z - 1.0);
    }
    std::sort(ratios.begin(), ratios.end());
    const double lo = ratios.empty() ? 0.0 : ratios[ratios.size() * 25 / 1000];
    const double hi = ratios.empty() ? 0.0 : ratios[ratios.size() * 975 / 1000];
    std::printf("%7d %5d %5zu %12.3f %+9.1f%% %+9.1f%% .. %+.1f%%\n", key.period, key.mode,
                all.size(), p99, 100.0 * (p99 / base - 1.0), 100.0 * lo, 100.0 * hi);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_pooled();
  return 0;
}
