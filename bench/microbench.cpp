// Micro-benchmarks: one step of a small settled sphere pile, and the contact-law kernels.
#include <benchmark/benchmark.h>

#include "solver/dem/contact_law.h"
#include "solver/dem/generate.h"
#include "solver/dem/system.h"
#include "solver/mfbd/model.h"
#include "solver/mfbd/pad.h"

#include <random>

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


// One MFBD step of a sleeper of the coupled example's mesh (26 × 3 × 2 elements; here on a bonded
// 80 kN/mm pad, 540 free DOFs, where the example's sprung pad has 648; guided, generalized-α
// ρ∞ 0.5 at 10 µs) with an interface tangent that changes every step: each
// of the pad's 108 bottom nodes carries max(0, k_j sin(2πs/P_j + φ_j) − 0.75 k_j) × 4, k_j in
// 10–100 MN/m and periods of 256–2048 steps, so contacts come and go smoothly and a node touches
// arccos(0.75)/π = 23 % of the time, 25 at a time on average (the coupled example's mean is 20 DOFs). The stored load is
// shifted with the tangent as the coupled body does. 0: conjugate gradients on a factorisation
// with the mean tangent on every bottom node (the iterative way between refactorisations);
// 1: the direct step on the factorisation without it.
static void BM_SleeperInterfaceStep(benchmark::State& st) {
  namespace mf = bedtwin::mfbd;
  mf::SleeperGeometry g;
  g.nx = 26;
  g.ny = 3;
  g.nz = 2;
  g.pad_thickness = 0.011;
  const mf::HexMesh mesh = mf::sleeper_mesh(g);
  const mf::Assembled a = mf::assemble(mesh, {{36e9, 0.2, 2500.0}, mf::calibrate_pad(g, {}).material});
  const int n = static_cast<int>(a.K.rows());
  std::vector<char> fixed(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; i += 3) fixed[static_cast<std::size_t>(i)] = fixed[static_cast<std::size_t>(i) + 1] = 1;
  std::vector<int> bottom;
  for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i)
    if (mesh.nodes[static_cast<std::size_t>(i)].z() < -g.pad_thickness + 1e-9) bottom.push_back(3 * i + 2);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ks(1e7, 1e8), phase(0, 2 * M_PI);
  std::uniform_int_distribution<int> octave(8, 11);
  constexpr int kSteps = 2048;
  std::vector<std::vector<std::pair<int, double>>> touched(kSteps);
  double mean = 0.0;
  for (int d : bottom) {
    const double k = ks(rng), phi = phase(rng), period = std::ldexp(1.0, octave(rng));
    for (int s = 0; s < kSteps; ++s) {
      const double v = 4.0 * std::max(0.0, k * std::sin(2 * M_PI * s / period + phi) - 0.75 * k);
      if (v > 0) touched[static_cast<std::size_t>(s)].emplace_back(d, v);
      mean += v / (kSteps * static_cast<double>(bottom.size()));
    }
  }
  const mf::SpMat C = mf::rayleigh(a.M, a.K, 20.0, 1e-5);
  mf::SpMat K = a.K;
  const bool direct = st.range(0) != 0;
  mf::Vec base = mf::Vec::Zero(n);
  if (!direct)
    for (int d : bottom) base(d) = mean;
  for (int d : bottom) K.coeffRef(d, d) += base(d);
  mf::LinearDynamics body(a.M, C, K, fixed, 1e-5, mf::AlphaParameters::from_rho_inf(0.5));
  mf::Vec load = mf::Vec::Zero(n);
  for (int i = 2; i < n; i += 3) load(i) = -10.0;
  body.set_state(mf::Vec::Zero(n), mf::Vec::Zero(n), load);
  mf::Vec kc = mf::Vec::Zero(n), last = mf::Vec::Zero(n);
  std::size_t s = 0;
  for (auto _ : st) {
    kc.setZero();
    for (const auto& [d, v] : touched[s++ % kSteps]) kc(d) = v;
    body.shift_last_load((kc - last).cwiseProduct(body.u()));
    last = kc;
    if (direct) {
      if (!body.step_direct(load + kc.cwiseProduct(body.u()), kc)) {
        st.SkipWithError("the direct step refused the tangent");
        break;
      }
    } else
      body.step(load + kc.cwiseProduct(body.u()), kc - base);
  }
  st.counters["u_mm"] = 1e3 * body.u().cwiseAbs().maxCoeff();
}
BENCHMARK(BM_SleeperInterfaceStep)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
