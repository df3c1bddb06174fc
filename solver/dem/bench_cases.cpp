#include "solver/dem/bench_cases.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <stdexcept>

#include "solver/common/progress.h"
#include "solver/dem/generate.h"
#include "solver/dem/system.h"

namespace bedtwin::dem {

double thread_round_trip_ns(int rounds) {
  using clock = std::chrono::steady_clock;
  alignas(64) std::atomic<int> line{0};  // odd: the first thread's turn is over; even: the second's
  alignas(64) std::atomic<bool> stop{false};
  double ns = 0.0;
#pragma omp parallel num_threads(2)
  {
    if (omp_get_num_threads() == 2) {
      const int t = omp_get_thread_num();
#pragma omp barrier
      const auto t0 = clock::now();
      for (int i = 0; i < rounds; ++i) {
        if (t == 0) {
          line.store(2 * i + 1, std::memory_order_release);
          while (line.load(std::memory_order_acquire) != 2 * i + 2) {
          }
          if (i + 1 == rounds || ((i & 63) == 63 && clock::now() - t0 > std::chrono::milliseconds(50))) {
            ns = std::chrono::duration<double, std::nano>(clock::now() - t0).count() / (i + 1);
            stop.store(true, std::memory_order_release);
            break;
          }
        } else {
          while (line.load(std::memory_order_acquire) != 2 * i + 1)
            if (stop.load(std::memory_order_acquire)) break;
          if (stop.load(std::memory_order_acquire)) break;
          line.store(2 * i + 2, std::memory_order_release);
        }
      }
    }
  }
  return ns;
}

namespace {

// Material of both cases: E = 5e8 Pa, ν = 0.25, e = 0.6, μ_s = 0.861, μ_r = 0.03 (CDT).
MaterialTable bench_materials() {
  PairProperties p;
  p.restitution = 0.6;
  p.sliding_friction = 0.861;
  p.rolling_friction = 0.03;
  p.rolling = RollingModel::kConstantTorque;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"ballast", 5.0e8, 0.25, 2700.0});
  return t;
}

void add_box(DemSystem& sys) {
  sys.add_plane(Vec3(0, 0, 0), Vec3(0, 0, 1), 0);
  sys.add_plane(Vec3(0, 0, 0), Vec3(1, 0, 0), 0);
  sys.add_plane(Vec3(0.6, 0, 0), Vec3(-1, 0, 0), 0);
  sys.add_plane(Vec3(0, 0, 0), Vec3(0, 1, 0), 0);
  sys.add_plane(Vec3(0, 0.6, 0), Vec3(0, -1, 0), 0);
}

}  // namespace

BenchResult run_bench(const BenchOptions& o) {
  BenchResult r;
  r.case_name = o.case_name;
  const int all = omp_get_max_threads();
  Settings s;
  s.threads = all;
  s.sort_every_rebuilds = 10;
  std::vector<ClumpShape> stones;
  std::vector<PackItem> items;
  double height = 0.0;
  if (o.case_name == "dense-bed") {
    // 13,702 × 5.6 mm, 9,400 × 8.0 mm, 3,426 × 11.2 mm in 0.6 × 0.6 × 0.4 m, dt 1.4e-5 s.
    s.dt = 1.4e-5;
    for (int k = 0; k < 3426; ++k) items.push_back({nullptr, 0.0112, 0});
    for (int k = 0; k < 9400; ++k) items.push_back({nullptr, 0.008, 0});
    for (int k = 0; k < 13702; ++k) items.push_back({nullptr, 0.0056, 0});
    height = 0.4;
    r.settle_steps = 30000;
    r.steps = 5000;
  } else if (o.case_name == "clump-bed") {
    // 4,949 stones of 12 spheres (mass fractions 0.2 / 0.4 / 0.4 of S / M / L), dt 1e-5 s.
    s.dt = 1.0e-5;
    const std::string dir = o.stones_dir.empty() ? std::string("bench/cases") : o.stones_dir;
    for (const char* n : {"stoneS", "stoneM", "stoneL"}) {
      const std::string f = dir + "/" + n + ".multisphere";
      if (!std::filesystem::exists(f)) throw std::runtime_error("clump template missing: " + f + " (set --stones DIR)");
      stones.push_back(read_clump_file(f, n));
    }
    s.skin = 0.5 * std::min({stones[0].min_radius, stones[1].min_radius, stones[2].min_radius});
    const int counts[3] = {2583, 1767, 599};  // 52.2 %, 35.7 %, 12.1 % of 4,949 by number
    for (int t = 2; t >= 0; --t)
      for (int k = 0; k < counts[t]; ++k) items.push_back({&stones[t], 0.0, 0});
    height = 0.35;
    r.settle_steps = 35000;
    r.steps = 2000;
  } else {
    throw std::invalid_argument("unknown bench case '" + o.case_name + "' (expected dense-bed or clump-bed)");
  }
  if (o.settle_steps >= 0) r.settle_steps = o.settle_steps;
  if (o.timed_steps >= 0) r.steps = o.timed_steps;
  DemSystem sys(bench_materials(), s);
  const auto t0 = std::chrono::steady_clock::now();
  if (!o.bed_cache.empty() && std::filesystem::exists(o.bed_cache)) {
    try {
      sys.read_checkpoint(o.bed_cache);
      r.bed_from_cache = true;
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "bench: not reusing the settled bed (%s); settling again\n", e.what());
      sys = DemSystem(bench_materials(), s);
    }
  }
  if (!r.bed_from_cache) {
    add_box(sys);
    Rng rng(49979687);
    PackRequest req;
    req.lo = Vec3(0, 0, 0);
    req.hi = Vec3(0.6, 0.6, height);
    req.velocity = Vec3(0, 0, -0.5);
    const PackResult pr = random_pack(sys, items, req, rng);
    if (pr.failed > 0) {
      // Dense random packing may leave some particles without a place; put them above.
      std::vector<PackItem> rest(items.end() - pr.failed, items.end());
      req.lo.z() = height;
      req.hi.z() = 2.0 * height;
      random_pack(sys, rest, req, rng);
    }
    Progress p("settle " + o.case_name, r.settle_steps, o.quiet);
    for (std::int64_t k = 0; k < r.settle_steps; ++k) {
      sys.step();
      p.update(k + 1, sys.time());
    }
    p.finish();
    if (!o.bed_cache.empty()) sys.write_checkpoint(o.bed_cache);
  }
  r.settle_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const EnergyReport e = sys.energy();
  r.kinetic_energy_J = e.kinetic_translational + e.kinetic_rotational;
  for (int k = 0; k < sys.sphere_count(); ++k)
    r.bed_height_m = std::max(r.bed_height_m, sys.sphere_position(k).z() + sys.sphere_radius(k));
  sys.sort_spatially();  // start the timed phase from cell order
  sys.set_threads(o.threads);
  sys.keep_contact_forces(false);  // no contact output: as a run between its snapshots
  r.threads = o.threads;
  sys.step();  // warm the caches with the new thread count
  if (o.threads > 1) r.round_trip_before_ns = thread_round_trip_ns();
  const std::int64_t rebuilds_before = sys.neighbour_rebuilds();
  const auto t1 = std::chrono::steady_clock::now();
  for (std::int64_t k = 0; k < r.steps; ++k) sys.step();
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  if (o.threads > 1) r.round_trip_after_ns = thread_round_trip_ns();
  r.rebuilds = sys.neighbour_rebuilds() - rebuilds_before;
  r.spheres = sys.sphere_count();
  r.clumps = o.case_name == "clump-bed" ? sys.body_count() : 0;
  r.sphere_steps_per_s = r.spheres * static_cast<double>(r.steps) / r.wall_s;
  r.clump_steps_per_s = r.clumps * static_cast<double>(r.steps) / r.wall_s;
  const ContactStats cs = sys.contact_stats();
  r.contacts_per_sphere = cs.mean_contacts_per_sphere;
  r.neighbour_pairs_per_sphere = static_cast<double>(cs.neighbour_pairs) / r.spheres;
  return r;
}

}  // namespace bedtwin::dem
