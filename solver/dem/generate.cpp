#include "solver/dem/generate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <numeric>
#include <unordered_map>

namespace bedtwin::dem {

Quat Rng::orientation() {
  const double u1 = uniform(), u2 = uniform(), u3 = uniform();
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const double t2 = 2.0 * std::numbers::pi * u2, t3 = 2.0 * std::numbers::pi * u3;
  return Quat(b * std::cos(t3), a * std::sin(t2), a * std::cos(t2), b * std::sin(t3));
}

PackResult random_pack(DemSystem& sys, const std::vector<PackItem>& items, const PackRequest& req,
                       Rng& rng) {
  PackResult res;
  double rmax = 0.0;
  for (const PackItem& it : items) rmax = std::max(rmax, it.shape ? it.shape->bounding_radius : it.radius);
  if (items.empty()) return res;
  const double h = 2.0 * rmax;
  struct Placed {
    Vec3 x;
    double r;
  };
  std::vector<Placed> placed;
  struct Accepted {
    const PackItem* item;
    Vec3 x;
    Quat q;
  };
  std::vector<Accepted> accepted;
  std::unordered_map<std::int64_t, std::vector<int>> grid;
  auto key = [&](int i, int j, int k) {
    return (static_cast<std::int64_t>(i) * 1000003 + j) * 1000033 + k;
  };
  auto cell = [&](double v, double lo) { return static_cast<int>(std::floor((v - lo) / h)); };
  for (std::size_t idx = 0; idx < items.size(); ++idx) {
    const PackItem& it = items[idx];
    const double r = it.shape ? it.shape->bounding_radius : it.radius;
    const Vec3 lo = req.lo + Vec3::Constant(r), hi = req.hi - Vec3::Constant(r);
    if ((hi - lo).minCoeff() < 0.0) {
      ++res.failed;
      res.failed_items.push_back(static_cast<int>(idx));
      continue;
    }
    bool ok = false;
    Vec3 x;
    for (int a = 0; a < req.max_attempts && !ok; ++a) {
      x = Vec3(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
      const int ci = cell(x.x(), req.lo.x()), cj = cell(x.y(), req.lo.y()), ck = cell(x.z(), req.lo.z());
      ok = true;
      for (int di = -1; di <= 1 && ok; ++di)
        for (int dj = -1; dj <= 1 && ok; ++dj)
          for (int dk = -1; dk <= 1 && ok; ++dk) {
            const auto f = grid.find(key(ci + di, cj + dj, ck + dk));
            if (f == grid.end()) continue;
            for (int p : f->second) {
              const double rr = r + placed[p].r;
              if ((placed[p].x - x).squaredNorm() < rr * rr) {
                ok = false;
                break;
              }
            }
          }
    }
    if (!ok) {
      ++res.failed;
      res.failed_items.push_back(static_cast<int>(idx));
      continue;
    }
    grid[key(cell(x.x(), req.lo.x()), cell(x.y(), req.lo.y()), cell(x.z(), req.lo.z()))].push_back(
        static_cast<int>(placed.size()));
    placed.push_back({x, r});
    const Quat q = it.shape && req.random_orientation ? rng.orientation() : Quat::Identity();
    accepted.push_back({&it, x, q});
    ++res.placed;
  }
  // Add in cell order (z, then y, then x) so neighbours sit close in memory.
  auto order = [&](const Accepted& a) {
    return std::array<int, 3>{cell(a.x.z(), req.lo.z()), cell(a.x.y(), req.lo.y()), cell(a.x.x(), req.lo.x())};
  };
  // The order is sorted, not the records: std::stable_sort's scratch buffer (libstdc++ 12) does
  // not keep the 32-byte alignment of a record that holds a quaternion.
  std::vector<std::size_t> by_cell(accepted.size());
  std::iota(by_cell.begin(), by_cell.end(), std::size_t{0});
  std::stable_sort(by_cell.begin(), by_cell.end(),
                   [&](std::size_t a, std::size_t b) { return order(accepted[a]) < order(accepted[b]); });
  for (const std::size_t k : by_cell) {
    const Accepted& a = accepted[k];
    if (a.item->shape)
      sys.add_clump(*a.item->shape, a.item->material, a.x, a.q, req.velocity);
    else
      sys.add_sphere(a.x, a.item->radius, a.item->material, req.velocity);
  }
  return res;
}

}  // namespace bedtwin::dem
