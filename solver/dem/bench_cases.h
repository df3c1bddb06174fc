#pragma once
// The side-by-side speed cases (shared/bench/dense-bed.md, clump-bed.md): build, settle, then
// time a fixed number of steps of the settled bed.
#include <cstdint>
#include <string>

namespace bedtwin::dem {

struct BenchOptions {
  std::string case_name = "dense-bed";  // dense-bed | clump-bed
  int threads = 1;                      // threads of the timed phase
  std::int64_t settle_steps = -1;       // < 0: the case's value
  std::int64_t timed_steps = -1;        // < 0: the case's value
  std::string stones_dir;               // clump templates (stoneS/M/L.multisphere)
  std::string bed_cache;                // checkpoint of the settled bed: read if present, else written
  bool quiet = false;
};

struct BenchResult {
  std::string case_name;
  int spheres = 0, clumps = 0, threads = 1;
  std::int64_t steps = 0, settle_steps = 0;
  double wall_s = 0.0, settle_wall_s = 0.0;
  double sphere_steps_per_s = 0.0, clump_steps_per_s = 0.0;
  double contacts_per_sphere = 0.0;
  double neighbour_pairs_per_sphere = 0.0;
  std::int64_t rebuilds = 0;      // neighbour-list rebuilds in the timed phase
  double kinetic_energy_J = 0.0;  // at the end of settling
  double bed_height_m = 0.0;      // highest sphere top after settling
  bool bed_from_cache = false;
  // Two or more threads: how long a cache line takes to go from the first thread's core to the
  // second's and back, before and after the timed phase (ns; 0 with one thread). A virtual
  // machine's two cores may share a cache or not, and the speed-up on two threads follows it.
  double round_trip_before_ns = 0.0, round_trip_after_ns = 0.0;
};

BenchResult run_bench(const BenchOptions& opts);

// The round trip above, averaged over up to `rounds` (at most about 50 ms of them: two threads
// on one core hand the line over once per time slice). 0 where no team of two starts.
double thread_round_trip_ns(int rounds = 20000);

}  // namespace bedtwin::dem
