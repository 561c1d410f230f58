// Robots and pages against a running `musel serve --http`, from a process of their own, so that
// the server's memory can be watched without the clients' in it (bench/README.md, "live view",
// "Is the RSS growth with 100 pages a leak?"). The robots walk the robot plant as
// bench_http_view's do (one event every `--period` ms on a fixed schedule); the pages read
// /api/stream and fetch what each update's `changed` names, as bench_http_view's pages do.
// Prints one line every 10 s: the seconds, the server's VmRSS (of `--pid`) and this process's,
// in KiB; then the pages' updates a second each.
//
//   http_view_clients --pid PID --robot-port P --http-port H [--robots 50] [--period 10]
//                     [--pages 100] [--seconds 180] [--settle 5]
#include <httplib.h>
#include <pthread.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/io/model_file.hpp"
#include "view_load.hpp"

namespace {

using namespace musel;
using clock_type = std::chrono::steady_clock;

std::size_t rss_kib(const std::string& pid) {
  std::ifstream in("/proc/" + pid + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

const char* arg(int argc, char** argv, const char* name, const char* fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::string_view(argv[i]) == name) return argv[i + 1];
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string pid = arg(argc, argv, "--pid", "self");
  const auto robot_port =
      static_cast<std::uint16_t>(std::atoi(arg(argc, argv, "--robot-port", "0")));
  const int http_port = std::atoi(arg(argc, argv, "--http-port", "0"));
  const int robots = std::atoi(arg(argc, argv, "--robots", "50"));
  const int period_ms = std::atoi(arg(argc, argv, "--period", "10"));
  const int pages = std::atoi(arg(argc, argv, "--pages", "100"));
  const double seconds = std::atof(arg(argc, argv, "--seconds", "180"));
  const double settle = std::atof(arg(argc, argv, "--settle", "5"));
  if (robot_port == 0 || (pages > 0 && http_port == 0) || period_ms <= 0) {
    std::fprintf(stderr, "usage: http_view_clients --pid PID --robot-port P --http-port H ...\n");
    return 2;
  }
  automaton g = build_plant(read_model(MUSEL_SOURCE_DIR "/examples/robot/plant.yaml"));
  std::atomic<bool> stop{false}, close_pages{false};
  std::atomic<std::uint64_t> refused{0}, updates{0};
  const auto period = std::chrono::milliseconds(period_ms);
  std::vector<std::thread> fleet;
  for (int i = 0; i < robots; ++i)
    fleet.emplace_back([&, i] {
      std::mt19937_64 rng(static_cast<std::uint64_t>(i) + 1);
      tcp_link link("127.0.0.1", robot_port);
      dcm_reply reply = link.reset(static_cast<std::uint64_t>(i));
      auto next_send = clock_type::now() + period * i / robots;
      for (int k = 0; !stop; ++k) {
        const std::optional<std::string> next = bench::next_robot_event(g, reply, k, rng);
        if (!next) {
          reply = link.reset(rng());
          continue;
        }
        const std::string& event = *next;
        std::this_thread::sleep_until(next_send);
        reply = link.report(event);
        if (!reply.ok) ++refused;
        next_send += period;
        if (clock_type::now() - next_send > period) next_send = clock_type::now();
      }
      link.close();
    });
  const auto sample = [&](const char* what, double t) {
    std::printf("%s %.0f s: server %zu KiB, clients %zu KiB\n", what, t, rss_kib(pid),
                rss_kib("self"));
    std::fflush(stdout);
  };
  std::this_thread::sleep_for(std::chrono::duration<double>(settle));
  sample("before the pages", 0);
  std::vector<std::thread> readers;
  for (int p = 0; p < pages; ++p)
    readers.emplace_back([&] { bench::read_page(http_port, close_pages, [&] { ++updates; }); });
  const auto t0 = clock_type::now();
  for (double left = seconds; left > 0; left -= 10) {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, 10.0)));
    sample("pages open", std::chrono::duration<double>(clock_type::now() - t0).count());
  }
  const double measured = std::chrono::duration<double>(clock_type::now() - t0).count();
  close_pages = true;
  for (std::thread& t : readers) t.join();
  std::this_thread::sleep_for(std::chrono::seconds(3));
  sample("pages closed", measured);
  stop = true;
  for (std::thread& t : fleet) t.join();
  std::printf("updates a second each: %.2f; refused: %llu\n",
              pages ? static_cast<double>(updates) / pages / measured : 0.0,
              static_cast<unsigned long long>(refused.load()));
  return 0;
}
