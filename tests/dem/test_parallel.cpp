// The thread split: chunks of given shares of the work, shares moved by measured times, and the
// renumbering that makes the chunks slabs across the bed's smallest section.
#include <gtest/gtest.h>

#include <cmath>

#include <omp.h>

#include "solver/dem/bench_cases.h"
#include "solver/dem/generate.h"
#include "solver/dem/parallel.h"
#include "solver/dem/system.h"

using namespace bedtwin::dem;

TEST(ThreadSplit, ChunksTakeTheirSharesOfTheWork) {
  const std::vector<std::int64_t> w(100, 3);
  EXPECT_EQ(balanced_bounds(w, 2), (std::vector<int>{0, 50, 100}));
  EXPECT_EQ(balanced_bounds(w, 2, {0.25, 0.75}), (std::vector<int>{0, 25, 100}));
  EXPECT_EQ(balanced_bounds(w, 3, {0.5, 0.3, 0.2}), (std::vector<int>{0, 50, 80, 100}));
  EXPECT_EQ(balanced_bounds(w, 2, {0.3}), (std::vector<int>{0, 50, 100}));  // shares that do not fit: equal
}

// A chunk twice as slow per unit of work: its share moves halfway to a third, then on towards
// it; never below half of equal; under a millisecond timed moves nothing. The clock is cleared.
TEST(ThreadSplit, SharesFollowTheMeasuredRates) {
  ChunkClock c;
  retune_shares(c, 2);  // nothing timed yet: equal shares
  ASSERT_EQ(c.share, (std::vector<double>{0.5, 0.5}));
  auto timed = [&](double s0, double s1, double w0, double w1) {
    c.busy[0].s = s0, c.busy[1].s = s1;
    c.work = {w0, w1};
    retune_shares(c, 2);
  };
  timed(0.2, 0.1, 100, 100);  // rates 500 and 1000 per second: target 1/3, 2/3
  EXPECT_NEAR(c.share[0], 0.5 * 0.5 + 0.5 / 3, 1e-12);
  EXPECT_NEAR(c.share[1], 0.5 * 0.5 + 1.0 / 3, 1e-12);
  EXPECT_EQ(c.busy[0].s, 0.0);
  EXPECT_EQ(c.work[1], 0.0);
  for (int k = 0; k < 30; ++k) timed(0.2 * c.share[0], 0.1 * c.share[1], c.share[0], c.share[1]);
  EXPECT_NEAR(c.share[0], 1.0 / 3, 1e-6);
  const std::vector<double> before = c.share;
  timed(1e-4, 5e-4, 100, 100);  // 0.6 ms: too short to trust
  EXPECT_EQ(c.share, before);
  for (int k = 0; k < 30; ++k) timed(1.0, 0.001, 100, 100);  // one thread held up
  EXPECT_NEAR(c.share[0], 0.25, 1e-12);
  EXPECT_NEAR(c.share[0] + c.share[1], 1.0, 1e-12);
}

// Bodies in a bed three times longer (y) than wide and deep: after the renumbering the cells
// along y never decrease with the body number, so two chunks of bodies meet across the short x–z
// section.
TEST(ThreadSplit, RenumberingRunsAlongTheLongestExtent) {
  MaterialTable t;
  PairProperties p;
  t.set_default_pair(p);
  t.add({"granite", 5e8, 0.25, 2700});
  Settings s;
  s.dt = 1e-5;
  s.skin = 0.001;
  DemSystem sys(t, s);
  std::vector<PackItem> items(400, PackItem{nullptr, 0.004, 0});
  Rng rng(5);
  PackRequest req;
  req.lo = Vec3(0, 0, 0);
  req.hi = Vec3(0.06, 0.18, 0.06);
  random_pack(sys, items, req, rng);
  sys.run(10);
  sys.sort_spatially();
  const double h = 2 * 0.004 + 0.001;
  double y0 = 1e9;
  for (int b = 0; b < sys.body_count(); ++b) y0 = std::min(y0, sys.body_position(b).y());
  int cells_seen = 0;
  for (int b = 1; b < sys.body_count(); ++b) {
    const int c0 = static_cast<int>((sys.body_position(b - 1).y() - y0) / h);
    const int c1 = static_cast<int>((sys.body_position(b).y() - y0) / h);
    ASSERT_LE(c0, c1) << "bodies " << b - 1 << " and " << b;
    cells_seen += c1 > c0;
  }
  EXPECT_GE(cells_seen, 15);  // the bed spans about 20 cells along y
}

// The benchmark's probe of how far apart the two threads' cores are: a cache line handed over
// and back takes tens to hundreds of nanoseconds between cores, milliseconds on one core.
TEST(ThreadSplit, RoundTripBetweenTwoThreadsIsMeasured) {
  if (omp_get_num_procs() < 2) GTEST_SKIP() << "one processor";
  const double ns = thread_round_trip_ns(2000);
  EXPECT_GT(ns, 10.0);
  EXPECT_LT(ns, 5e7);
}
