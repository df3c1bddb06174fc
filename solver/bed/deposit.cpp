#include "solver/bed/deposit.h"

#include <algorithm>
#include <cmath>
#include <numeric>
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

namespace bedtwin::bed {

Heightmap::Heightmap(Eigen::Vector2d lo, Eigen::Vector2d hi, double cell, bool periodic_x, double floor)
    : lo_(lo), hi_(hi), cell_(cell), periodic_x_(periodic_x), floor_(floor) {
  if (!(cell > 0) || !((hi - lo).minCoeff() > cell)) throw std::invalid_argument("heightmap: need a cell > 0 smaller than the footprint");
  nx_ = static_cast<int>(std::ceil((hi.x() - lo.x()) / cell));
  ny_ = static_cast<int>(std::ceil((hi.y() - lo.y()) / cell));
  h_.assign(static_cast<std::size_t>(nx_) * ny_, floor);
}

template <typename F>
void Heightmap::cells_under(double x, double y, double r, F&& f) const {
  const int i0 = static_cast<int>(std::floor((x - r - lo_.x()) / cell_)), i1 = static_cast<int>(std::floor((x + r - lo_.x()) / cell_));
  const int j0 = std::max(0, static_cast<int>(std::floor((y - r - lo_.y()) / cell_)));
  const int j1 = std::min(ny_ - 1, static_cast<int>(std::floor((y + r - lo_.y()) / cell_)));
  for (int i = i0; i <= i1; ++i) {
    int ii = i;
    if (periodic_x_) {
      ii = ((i % nx_) + nx_) % nx_;
    } else if (i < 0 || i >= nx_) {
      continue;
    }
    // Nearest point of the cell to the disc's centre (in the unwrapped frame of i).
    const double cx = std::clamp(x, lo_.x() + i * cell_, lo_.x() + (i + 1) * cell_);
    for (int j = j0; j <= j1; ++j) {
      const double cy = std::clamp(y, lo_.y() + j * cell_, lo_.y() + (j + 1) * cell_);
      if ((cx - x) * (cx - x) + (cy - y) * (cy - y) <= r * r) f(static_cast<std::size_t>(j) * nx_ + ii);
    }
  }
}

void Heightmap::add_sphere(const dem::Vec3& c, double r) {
  const double top = c.z() + r;
  cells_under(c.x(), c.y(), r, [&](std::size_t k) { h_[k] = std::max(h_[k], top); });
}

void Heightmap::add_system(const dem::DemSystem& sys) {
  for (int s = 0; s < sys.sphere_count(); ++s) add_sphere(sys.sphere_position(s), sys.sphere_radius(s));
}

double Heightmap::highest_under(double x, double y, double r) const {
  double z = floor_;
  cells_under(x, y, r, [&](std::size_t k) { z = std::max(z, h_[k]); });
  return z;
}

double Heightmap::lowest_under(double x, double y, double r) const {
  double z = 1e300;
  cells_under(x, y, r, [&](std::size_t k) { z = std::min(z, h_[k]); });
  return z < 1e300 ? z : floor_;
}

Eigen::Vector2d Heightmap::cell_centre(int i, int j) const {
  return {lo_.x() + (i + 0.5) * cell_, lo_.y() + (j + 0.5) * cell_};
}

double Heightmap::quantile(double q, const std::function<bool(double, double)>& keep) const {
  std::vector<double> v;
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) {
      const auto c = cell_centre(i, j);
      if (keep(c.x(), c.y())) v.push_back(at(i, j));
    }
  if (v.empty()) return floor_;
  const auto k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

void run_stoppable(dem::DemSystem& sys, std::int64_t steps, const std::function<bool()>& should_stop,
                   const std::function<void(std::int64_t)>& each_step) {
  if (!should_stop) {
    sys.run(steps, each_step);
    return;
  }
  for (std::int64_t done = 0; done < steps;) {
    const std::int64_t n = std::min<std::int64_t>(200, steps - done);
    sys.run(n, each_step);
    done += n;
    if (should_stop()) throw BuildStopped("bed: stopped at simulated time " + std::to_string(sys.time()) + " s");
  }
}

namespace {
// How many stones move faster than `speed`.
int moving(const dem::DemSystem& sys, double speed) {
  int n = 0;
  for (int b = 0; b < sys.body_count(); ++b) n += sys.body_velocity(b).squaredNorm() > speed * speed;
  return n;
}

// Freezes the free stones slower than `speed` whose top lies at least `depth` below the heap's
// surface everywhere over them; returns how many.
int freeze_buried(dem::DemSystem& sys, const Heightmap& hm, double depth, double speed) {
  const int nb = sys.body_count();
  std::vector<double> top(static_cast<std::size_t>(nb), -1e300), reach(static_cast<std::size_t>(nb), 0.0);
  for (int s = 0; s < sys.sphere_count(); ++s) {
    const int b = sys.sphere_body(s);
    const auto k = static_cast<std::size_t>(b);
    const dem::Vec3& x = sys.sphere_position(s);
    const double r = sys.sphere_radius(s);
    top[k] = std::max(top[k], x.z() + r);
    reach[k] = std::max(reach[k], (x - sys.body_position(b)).head<2>().norm() + r);
  }
  int n = 0;
  for (int b = 0; b < nb; ++b) {
    const auto k = static_cast<std::size_t>(b);
    if (sys.body_frozen(b) || sys.body_velocity(b).squaredNorm() > speed * speed) continue;
    const dem::Vec3& c = sys.body_position(b);
    if (hm.lowest_under(c.x(), c.y(), reach[k]) - top[k] < depth) continue;
    sys.set_body_frozen(b, true);
    ++n;
  }
  return n;
}
}  // namespace

HeapRain::HeapRain(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const HeapRainOptions& o, std::uint64_t rng_state,
                   HeapRainReport so_far)
    : sys_(sys), items_(items), o_(o), rng_(0), rep_(std::move(so_far)), pending_(items.size()) {
  if (!(o.layer_height > 0) || !(o.settle_s >= 0) || !(o.gap >= 0) || o.attempts < 1 || !((o.hi - o.lo).minCoeff() > 0))
    throw std::invalid_argument("rain: need a footprint, layer_height > 0, settle_s ≥ 0, gap ≥ 0, attempts ≥ 1");
  rng_.set_state(rng_state);
  std::iota(pending_.begin(), pending_.end(), std::size_t{0});
}

bool HeapRain::layer() {
  if (pending_.empty() || rep_.layers >= o_.max_layers || rep_.finished) return false;
  dem::DemSystem& sys = sys_;
  const auto& items = items_;
  const auto& o = o_;
  auto& rng = rng_;
  auto& rep = rep_;
  auto& pending = pending_;
  constexpr double kPi = 3.14159265358979323846;
  // A layer holds bounding spheres of this share of its slab (random close placement of the
  // bounding spheres fills about a third of the space).
  constexpr double kLayerFill = 0.3;
  const double dt = sys.settings().dt;
  const auto settle_steps = static_cast<std::int64_t>(o.settle_s / dt);
  auto radius = [](const dem::PackItem& it) { return it.shape ? it.shape->bounding_radius : it.radius; };
  {
    Heightmap hm(o.lo, o.hi, o.cell, o.periodic_x, o.floor);
    hm.add_system(sys);
    rep.frozen = o.freeze_depth > 0 ? freeze_buried(sys, hm, o.freeze_depth, o.settled_speed) : 0;
    // The layer's slab over the columns that admit a typical stone at their height.
    const double r_typ = radius(items[pending.front()]);
    double area = 0;
    for (int j = 0; j < hm.ny(); ++j)
      for (int i = 0; i < hm.nx(); ++i) {
        const auto c = hm.cell_centre(i, j);
        if (!o.admit || o.admit(dem::Vec3(c.x(), c.y(), hm.at(i, j) + o.gap + r_typ), r_typ)) area += o.cell * o.cell;
      }
    if (area <= 0) return false;  // nowhere left to put a stone
    double room = kLayerFill * area * o.layer_height;
    struct Placed { dem::Vec3 x; double r; };
    std::vector<Placed> layer;
    std::vector<std::pair<std::size_t, Placed>> accepted;
    std::vector<std::size_t> waiting;
    int misses = 0;
    std::size_t k = 0;
    for (; k < pending.size() && room > 0 && misses < 50; ++k) {
      const dem::PackItem& it = items[pending[k]];
      const double r = radius(it);
      // The lowest of `attempts` admitted positions: holes fill first and the layer stays level.
      bool ok = false;
      dem::Vec3 x;
      for (int a = 0; a < o.attempts; ++a) {
        const double px = rng.uniform(o.periodic_x ? o.lo.x() : o.lo.x() + r, o.periodic_x ? o.hi.x() : o.hi.x() - r);
        const double py = rng.uniform(o.lo.y() + r, o.hi.y() - r);
        const dem::Vec3 c(px, py, hm.highest_under(px, py, r) + o.gap + r);
        if (ok && c.z() >= x.z()) continue;
        if (o.admit && !o.admit(c, r)) continue;
        // The heightmap is cell-wise; check this layer's stones exactly (periodic x too).
        bool clear = true;
        for (const Placed& p : layer) {
          dem::Vec3 d = p.x - c;
          if (o.periodic_x) d.x() -= (o.hi.x() - o.lo.x()) * std::nearbyint(d.x() / (o.hi.x() - o.lo.x()));
          if (d.squaredNorm() < (p.r + r + o.gap) * (p.r + r + o.gap)) {
            clear = false;
            break;
          }
        }
        if (!clear) continue;
        ok = true;
        x = c;
      }
      if (!ok) {
        ++misses;
        waiting.push_back(pending[k]);
        continue;
      }
      misses = 0;
      hm.add_sphere(x, r);
      layer.push_back({x, r});
      accepted.push_back({pending[k], {x, r}});
      room -= 4.0 / 3.0 * kPi * r * r * r;
    }
    waiting.insert(waiting.end(), pending.begin() + static_cast<std::ptrdiff_t>(k), pending.end());
    pending.swap(waiting);
    if (accepted.empty()) return false;
    for (const auto& [idx, p] : accepted) {
      const dem::PackItem& it = items[idx];
      rep.placed_items.push_back(idx);
      if (it.shape)
        sys.add_clump(*it.shape, it.material, p.x, rng.orientation());
      else
        sys.add_sphere(p.x, it.radius, it.material);
    }
    rep.placed += static_cast<int>(accepted.size());
    ++rep.layers;
    // Settle, and go on while more than settled_fraction of the stones move faster than
    // settled_speed (at most 4 more settle times), so that `done` judges a heap at rest. A share,
    // not the fastest stone: a few stones lean on the frictionless profile walls and creep.
    run_stoppable(sys, settle_steps, o.should_stop);
    rep.last_settle_s = settle_steps * dt;
    const auto chunk = std::max<std::int64_t>(1, settle_steps / 2);
    const int allowed = static_cast<int>(o.settled_fraction * (sys.body_count() - sys.frozen_count()));
    int fast = moving(sys, o.settled_speed);
    for (int extra = 0; extra < 8 && fast > allowed; ++extra) {
      run_stoppable(sys, chunk, o.should_stop);
      rep.last_settle_s += chunk * dt;
      fast = moving(sys, o.settled_speed);
    }
    rep.simulated_s += rep.last_settle_s;
    rep.last_moving_share = static_cast<double>(fast) / std::max(1, sys.body_count() - sys.frozen_count());
    if (o.on_layer) o.on_layer(rep);
    if (o.done && o.done(sys)) {
      rep.finished = true;
      return false;
    }
  }
  return true;
}

HeapRainReport rain_on_heap(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const HeapRainOptions& o,
                            dem::Rng& rng) {
  HeapRain rain(sys, items, o, rng.state());
  while (rain.layer()) {
  }
  rng.set_state(rain.rng_state());
  return rain.report();
}

}  // namespace bedtwin::bed
