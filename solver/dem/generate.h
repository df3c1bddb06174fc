#pragma once
// Particle generators: random sequential placement without overlap in a box.
#include <cstdint>
#include <string>
#include <vector>

#include "solver/dem/system.h"

namespace bedtwin::dem {

// A small, portable random generator (SplitMix64): the same seed gives the same stream on
// every platform and standard library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  Quat orientation();  // uniform random rotation (Shoemake 1992)
  std::uint64_t state() const { return s_; }
  void set_state(std::uint64_t s) { s_ = s; }

 private:
  std::uint64_t s_;
};

struct PackItem {
  const ClumpShape* shape = nullptr;  // null: a sphere of `radius`
  double radius = 0.0;
  int material = 0;
};

struct PackRequest {
  Vec3 lo, hi;                 // box the bounding spheres must fit in
  Vec3 velocity = Vec3::Zero();
  int max_attempts = 200;      // per particle
  bool random_orientation = true;
};

struct PackResult {
  int placed = 0;
  int failed = 0;
  std::vector<int> failed_items;  // indices into the request's items, in order
};

// Places the items (in the order given; sort largest first for dense packs) at random
// positions where their bounding spheres overlap nothing placed before.
PackResult random_pack(DemSystem& sys, const std::vector<PackItem>& items, const PackRequest& req,
                       Rng& rng);

}  // namespace bedtwin::dem
