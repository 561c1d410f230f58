// Sixteen robots keep their round trips while a 10⁶-state supervisor loads (issue 11): the
// load runs on the server's worker thread, so the I/O thread goes on answering. Measured only
// while the load is in progress. The strict figure (p99 under 5 ms) is bench_dcm_load's, on a
// quiet machine (bench/README.md, "load"); under `ctest -j2` on two cores another test may
// take a core, so this test checks a margin that a load on the I/O thread would still break by
// far: every round trip during the load would then wait for the rest of it, seconds.
#include <gtest/gtest.h>

#include <iostream>

#include "support/fixtures.hpp"
#include "support/fleet_load.hpp"

namespace {

using namespace musel::fixtures;

TEST(DcmFleetLoad, SixteenRobotsAreAnsweredWhileAMillionStateSupervisorLoads) {
  const fleet_load_result r = measure_fleet_during_load(1'000'000, 16, scratch_dir("supervisors"));
  EXPECT_EQ(r.generation, 2u);  // it loaded
  EXPECT_EQ(r.errors, 0u);
  // Enough round trips during the load to tell its p99 (16 robots, about one a millisecond
  // each, for the seconds the load takes).
  ASSERT_GT(r.during_ms.size(), 500u) << "the load took " << r.load_seconds << " s";
  const double p50 = percentile(r.during_ms, 0.50), p99 = percentile(r.during_ms, 0.99);
  std::cout << "[ fleet load ] " << r.supervisor_bytes / 1e6 << " MB supervisor loaded in "
            << r.load_seconds << " s; " << r.during_ms.size() << " round trips during it: p50 "
            << p50 << " ms, p99 " << p99 << " ms, max " << r.during_ms.back()
            << " ms; before it: p50 " << percentile(r.idle_ms, 0.5) << " ms, p99 "
            << percentile(r.idle_ms, 0.99) << " ms\n";
  EXPECT_LT(p99, 25.0) << "p99 " << p99 << " ms during the load";
  // Not one round trip waited for the load: the longest is a small part of it.
  EXPECT_LT(r.during_ms.back(), 1000.0 * r.load_seconds / 4);
}

}  // namespace
