// Micro-benchmarks: one step of a small settled sphere pile, and the contact-law kernels.
#include <benchmark/benchmark.h>

#include "solver/dem/contact_law.h"
#include "solver/dem/generate.h"
#include "solver/dem/system.h"

using namespace bedtwin::dem;

static void BM_MindlinTangential(benchmark::State& st) {
  Vec3 xi(1e-6, 0, 0), n(0, 0, 1), vt(0.01, 0.002, 0);
  for (auto _ : st) {
    auto r = mindlin_tangential(xi, n, vt, 1e-5, 1e5, 1e5, 1.0, 0.5);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_MindlinTangential);

// A pile of `count` spheres of 5.6 mm rained into a 0.2 m square column and settled 3000 steps.
static DemSystem settled_pile(const Settings& s, int count, double height) {
  PairProperties p;
  p.sliding_friction = 0.861;
  p.rolling_friction = 0.03;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"ballast", 5e8, 0.25, 2700});
  DemSystem sys(t, s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  Rng rng(1);
  std::vector<PackItem> items(static_cast<std::size_t>(count), PackItem{nullptr, 0.0056, 0});
  PackRequest req;
  req.lo = Vec3(0, 0, 0);
  req.hi = Vec3(0.2, 0.2, height);
  random_pack(sys, items, req, rng);
  sys.run(3000);
  return sys;
}

static void BM_PileStep(benchmark::State& st) {
  Settings s;
  s.dt = 1.4e-5;
  s.threads = static_cast<int>(st.range(0));
  DemSystem sys = settled_pile(s, 4000, 0.3);
  for (auto _ : st) sys.step();
  st.counters["sphere_steps_per_s"] = benchmark::Counter(sys.sphere_count(), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_PileStep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// A pile whose first 60 % of bodies (by index, as a heap rained in layers freezes its buried
// stones) are frozen, two threads: chunks of equal length (balance 0) against chunks of equal
// work (balance 1). Both give the same result to the bit.
static void BM_FrozenPileStep(benchmark::State& st) {
  Settings s;
  s.dt = 1.4e-5;
  s.threads = 2;
  s.balance_threads = st.range(0) != 0;
  DemSystem sys = settled_pile(s, 8000, 0.6);
  for (int b = 0; b < sys.body_count() * 6 / 10; ++b) sys.set_body_frozen(b, true);
  sys.run(200);
  for (auto _ : st) sys.step();
  st.counters["sphere_steps_per_s"] = benchmark::Counter(sys.sphere_count(), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_FrozenPileStep)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
