#include "solver/bed/deposit.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::bed {

double top_of_spheres(const dem::DemSystem& sys) {
  double z = -1e300;
  for (int s = 0; s < sys.sphere_count(); ++s) z = std::max(z, sys.sphere_position(s).z() + sys.sphere_radius(s));
  return z;
}

RainReport rain_in_layers(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const RainOptions& o, dem::Rng& rng) {
  if (!(o.layer_height > 0) || !(o.settle_s >= 0) || !(o.fill_fraction > 0 && o.fill_fraction < 0.6) || !((o.hi - o.lo).minCoeff() > 0))
    throw std::invalid_argument("rain: need a footprint, layer_height > 0, settle_s ≥ 0, 0 < fill_fraction < 0.6");
  constexpr double kPi = 3.14159265358979323846;
  const double area = (o.hi - o.lo).prod();
  const double dt = sys.settings().dt;
  const auto settle_steps = static_cast<std::int64_t>(o.settle_s / dt);
  RainReport rep;
  std::vector<dem::PackItem> pending = items;
  while (!pending.empty()) {
    const double base = std::max(o.floor, sys.sphere_count() ? top_of_spheres(sys) + o.gap : o.floor);
    // As many of the pending stones as their bounding spheres fill the slab to fill_fraction.
    double room = o.fill_fraction * area * o.layer_height;
    std::size_t take = 0;
    while (take < pending.size()) {
      const double r = pending[take].shape ? pending[take].shape->bounding_radius : pending[take].radius;
      const double v = 4.0 / 3.0 * kPi * r * r * r;
      if (take > 0 && v > room) break;
      room -= v;
      ++take;
    }
    std::vector<dem::PackItem> layer(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(take));
    dem::PackRequest req;
    req.lo = Eigen::Vector3d(o.lo.x(), o.lo.y(), base);
    double rmax = 0;
    for (const auto& it : layer) rmax = std::max(rmax, it.shape ? it.shape->bounding_radius : it.radius);
    req.hi = Eigen::Vector3d(o.hi.x(), o.hi.y(), base + std::max(o.layer_height, 2.0 * rmax));
    req.max_attempts = 500;
    const auto res = dem::random_pack(sys, layer, req, rng);
    if (res.placed == 0)
      throw std::runtime_error("rain: layer " + std::to_string(rep.layers + 1) + " placed no stone (footprint smaller than a stone?)");
    std::vector<dem::PackItem> rest;
    for (int k : res.failed_items) rest.push_back(layer[static_cast<std::size_t>(k)]);
    rest.insert(rest.end(), pending.begin() + static_cast<std::ptrdiff_t>(take), pending.end());
    pending.swap(rest);
    rep.placed += res.placed;
    ++rep.layers;
    sys.run(settle_steps);
    rep.simulated_s += settle_steps * dt;
  }
  return rep;
}

}  // namespace bedtwin::bed
