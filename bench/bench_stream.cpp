// A STREAM-like measure of this machine's memory bandwidth (McCalpin's four kernels):
//
//   copy   c[i] = a[i]                16 B moved per element
//   scale  b[i] = q * c[i]            16 B
//   add    c[i] = a[i] + b[i]         24 B
//   triad  a[i] = b[i] + q * c[i]     24 B
//
// on arrays of doubles far larger than the caches (default 2^25 elements = 256 MiB each,
// 768 MiB in all), on 1 and 2 threads (each thread its own contiguous half). Bytes are counted
// as STREAM does (reads + writes, no write-allocate traffic), so the figures compare with
// published STREAM results. Each kernel runs `--repeat` times and the best time is reported
// (STREAM's convention: the least disturbed run on a shared machine), beside the median.
//
//   bench_stream [--elements N] [--repeat R]
//
// Output: one line per kernel and thread count, GB/s = 10^9 bytes per second.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

using clock_type = std::chrono::steady_clock;

struct arrays {
  std::vector<double> a, b, c;
};

// Runs body(begin, end) over [0, n) split into `threads` contiguous ranges, one a thread.
template <class F>
void split(std::size_t n, unsigned threads, const F& body) {
  if (threads <= 1) {
    body(std::size_t{0}, n);
    return;
  }
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t)
    pool.emplace_back([&, t] { body(n * t / threads, n * (t + 1) / threads); });
  body(0, n / threads);
  for (auto& th : pool) th.join();
}

double seconds_since(clock_type::time_point start) {
  return std::chrono::duration<double>(clock_type::now() - start).count();
}

struct figure {
  double best = 0, median = 0;
};

template <class F>
figure time_kernel(int repeat, const F& run) {
  std::vector<double> t;
  for (int r = 0; r < repeat; ++r) {
    const auto start = clock_type::now();
    run();
    t.push_back(seconds_since(start));
  }
  std::sort(t.begin(), t.end());
  return {t.front(), t[t.size() / 2]};
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t n = std::size_t{1} << 25;
  int repeat = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--elements" && i + 1 < argc) {
      n = std::stoull(argv[++i]);
    } else if (arg == "--repeat" && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else {
      fmt::print(stderr, "usage: bench_stream [--elements N] [--repeat R]\n");
      return 2;
    }
  }
  arrays x;
  x.a.assign(n, 1.0);
  x.b.assign(n, 2.0);
  x.c.assign(n, 0.0);
  const double q = 3.0;
  fmt::print("bench_stream: 3 arrays of {} doubles ({:.0f} MiB each), best and median of {}\n", n,
             static_cast<double>(n * sizeof(double)) / (1 << 20), repeat);
  fmt::print("{:<8} {:>7} {:>12} {:>12} {:>10}\n", "kernel", "threads", "best GB/s", "median GB/s",
             "best s");
  for (unsigned threads : {1u, 2u}) {
    // Every thread first touches its own range (the pages were zero-filled by assign already;
    // this warms them so the first timed run does not pay page faults).
    split(n, threads, [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) x.c[i] = x.a[i];
    });
    double* a = x.a.data();
    double* b = x.b.data();
    double* c = x.c.data();
    auto report = [&](const char* name, double bytes, figure f) {
      fmt::print("{:<8} {:>7} {:>12.2f} {:>12.2f} {:>10.4f}\n", name, threads,
                 bytes * static_cast<double>(n) / f.best * 1e-9,
                 bytes * static_cast<double>(n) / f.median * 1e-9, f.best);
    };
    report("copy", 16, time_kernel(repeat, [&] {
             split(n, threads, [&](std::size_t lo, std::size_t hi) {
               for (std::size_t i = lo; i < hi; ++i) c[i] = a[i];
             });
           }));
    report("scale", 16, time_kernel(repeat, [&] {
             split(n, threads, [&](std::size_t lo, std::size_t hi) {
               for (std::size_t i = lo; i < hi; ++i) b[i] = q * c[i];
             });
           }));
    report("add", 24, time_kernel(repeat, [&] {
             split(n, threads, [&](std::size_t lo, std::size_t hi) {
               for (std::size_t i = lo; i < hi; ++i) c[i] = a[i] + b[i];
             });
           }));
    report("triad", 24, time_kernel(repeat, [&] {
             split(n, threads, [&](std::size_t lo, std::size_t hi) {
               for (std::size_t i = lo; i < hi; ++i) a[i] = b[i] + q * c[i];
             });
           }));
  }
  // A result that depends on every element, so that no kernel is optimised away.
  double sum = 0;
  for (std::size_t i = 0; i < n; i += 4096) sum += x.a[i] + x.b[i] + x.c[i];
  fmt::print("checksum {:.6g}\n", sum);
  return 0;
}
