#include "solver/bed/calibrate.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <thread>
#include <chrono>
#include <cmath>
#include <functional>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "solver/bed/deposit.h"
#include "solver/bed/gradation.h"
#include "solver/bed/sphere_fill.h"
#include "solver/bed/stone.h"
#include "solver/dem/generate.h"
#include "solver/dem/system.h"

namespace bedtwin::bed {

namespace {
using dem::DemSystem;
using dem::Quat;
using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr double kG = 9.81;
constexpr int kBallast = 0, kPlate = 1;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void check_params(const CalibrationParams& p) {
  if (!(p.restitution > 0 && p.restitution <= 1)) throw std::invalid_argument("calibration: restitution must be in (0, 1]");
  if (!(p.sliding_friction >= 0 && p.sliding_friction < 10)) throw std::invalid_argument("calibration: sliding friction must be in [0, 10)");
  if (!(p.rolling_friction >= 0 && p.rolling_friction < 10)) throw std::invalid_argument("calibration: rolling friction must be in [0, 10)");
  if (!(p.youngs_modulus > 0) || !(p.density > 0) || !(p.poisson_ratio > 0 && p.poisson_ratio < 0.5))
    throw std::invalid_argument("calibration: need E > 0, density > 0, 0 < ν < 0.5");
  if (!(p.dt_fraction > 0 && p.dt_fraction <= 0.5)) throw std::invalid_argument("calibration: dt_fraction must be in (0, 0.5]");
}

dem::MaterialTable materials(const CalibrationParams& p) {
  dem::MaterialTable t;
  t.add({"ballast", p.youngs_modulus, p.poisson_ratio, p.density});
  t.add({"plate", p.youngs_modulus, p.poisson_ratio, 0.0});
  t.set_default_pair(ballast_pair(p));
  return t;
}

double time_step(const CalibrationParams& p, double min_radius) {
  const double g = p.youngs_modulus / (2.0 * (1.0 + p.poisson_ratio));
  return p.dt_fraction * kPi * min_radius * std::sqrt(p.density / g) / (0.1631 * p.poisson_ratio + 0.8766);
}

DemSystem make_system(const CalibrationParams& p, double min_radius) {
  dem::Settings s;
  s.dt = time_step(p, min_radius);
  s.threads = 1;
  s.max_dt_fraction = 0.5;
  return DemSystem(materials(p), s);
}

// Lowest point of the clump (orientation q, centroid at the origin) along direction n.
double support(const dem::ClumpShape& c, const Quat& q, const Vec3& n) {
  double m = 1e300;
  const Eigen::Matrix3d r = q.toRotationMatrix();
  for (std::size_t k = 0; k < c.centres.size(); ++k) m = std::min(m, n.dot(r * c.centres[k]) - c.radii[k]);
  return m;
}

double lowest_sphere_point(const DemSystem& sys) {
  double z = 1e300;
  for (int s = 0; s < sys.sphere_count(); ++s) z = std::min(z, sys.sphere_position(s).z() - sys.sphere_radius(s));
  return z;
}

double kinetic(const DemSystem& sys) {
  double e = 0;
  for (int b = 0; b < sys.body_count(); ++b)
    e += 0.5 * sys.body_mass(b) * sys.body_velocity(b).squaredNorm() +
         0.5 * sys.body_angular_velocity(b).dot(sys.body_angular_momentum(b));
  return e;
}

double rotation_angle(const Quat& a, const Quat& b) { return a.angularDistance(b); }

}  // namespace

dem::Quat most_stable_rest(const dem::ClumpShape& c, double* tip_angle) {
  std::vector<Vec3> pts;
  const auto dirs = fibonacci_sphere(200);
  for (std::size_t k = 0; k < c.centres.size(); ++k)
    for (const auto& u : dirs) pts.push_back(c.centres[k] + c.radii[k] * u);
  const auto hull = convex_hull(pts, c.name);
  // Each hull facet's normal is a candidate resting direction; what rests on the plate is every
  // hull vertex within a small tolerance of the support plane (a triangulated flat face, or
  // spheres nearly tangent to one plane, support together).
  const double tol = 0.005 * c.bounding_radius;
  double best = -1e300;
  Vec3 best_n(0, 0, -1);
  for (const auto& t : hull.triangles) {
    const Vec3 a = hull.vertices[t[0]];
    Vec3 n = (hull.vertices[t[1]] - a).cross(hull.vertices[t[2]] - a);
    if (n.norm() < 1e-30) continue;
    n.normalize();
    double height = -1e300;
    for (const auto& v : hull.vertices) height = std::max(height, n.dot(v));
    if (!(height > 0)) continue;
    // In-plane frame (e1, e2) and the support points in it; the centroid's foot is the origin.
    const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    std::vector<Eigen::Vector2d> sp;
    for (const auto& v : hull.vertices)
      if (n.dot(v) > height - tol) sp.emplace_back(e1.dot(v), e2.dot(v));
    if (sp.size() < 3) continue;
    // 2-d convex hull (monotone chain), counter-clockwise.
    std::sort(sp.begin(), sp.end(), [](const auto& x, const auto& y) { return x.x() < y.x() || (x.x() == y.x() && x.y() < y.y()); });
    auto cross2 = [](const Eigen::Vector2d& o, const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
      return (p - o).x() * (q - o).y() - (p - o).y() * (q - o).x();
    };
    std::vector<Eigen::Vector2d> h2(2 * sp.size());
    std::size_t k = 0;
    for (std::size_t i = 0; i < sp.size(); ++i) {
      while (k >= 2 && cross2(h2[k - 2], h2[k - 1], sp[i]) <= 0) --k;
      h2[k++] = sp[i];
    }
    for (std::size_t i = sp.size() - 1, lo = k + 1; i-- > 0;) {
      while (k >= lo && cross2(h2[k - 2], h2[k - 1], sp[i]) <= 0) --k;
      h2[k++] = sp[i];
    }
    h2.resize(k - 1);
    if (h2.size() < 3) continue;
    double margin = 1e300;
    for (std::size_t i = 0; i < h2.size(); ++i) {
      const Eigen::Vector2d p = h2[i], q = h2[(i + 1) % h2.size()];
      const Eigen::Vector2d e = (q - p).normalized();
      margin = std::min(margin, e.x() * (-p.y()) - e.y() * (-p.x()));  // left of p→q is inside
    }
    const double tip = std::atan2(margin, height);
    if (tip > best) best = tip, best_n = n;
  }
  if (tip_angle) *tip_angle = best;
  return Quat::FromTwoVectors(best_n, Vec3(0, 0, -1));
}

namespace {


int thread_count(const CalibrationParams& p) { return p.threads > 0 ? p.threads : omp_get_max_threads(); }

// Runs trial(i) for i < n, in parallel; each trial is independent and single-threaded, so the
// results do not depend on the thread count.
template <class T>
std::vector<T> trials(int n, int threads, const std::function<T(int)>& trial) {
  // Plain threads, not an OpenMP team: each trial's DemSystem runs its own (serial) regions.
  std::vector<T> out(n);
  std::vector<std::string> errors(n);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i = next++; i < n; i = next++) {
      try {
        out[i] = trial(i);
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min(threads, n); ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  for (int i = 0; i < n; ++i)
    if (!errors[i].empty()) throw std::runtime_error("calibration trial " + std::to_string(i) + ": " + errors[i]);
  return out;
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }

CalibrationResult finish(std::string test, std::string quantity, std::string unit, double target, double tol,
                         std::vector<double> values, std::chrono::steady_clock::time_point t0) {
  CalibrationResult r;
  r.test = std::move(test);
  r.quantity = std::move(quantity);
  r.unit = std::move(unit);
  r.target = target;
  r.tolerance = tol;
  r.trials = std::move(values);
  r.value = mean(r.trials);
  if (r.trials.size() > 1) {
    double ss = 0;
    for (double x : r.trials) ss += (x - r.value) * (x - r.value);
    r.std_error = std::sqrt(ss / (r.trials.size() - 1) / r.trials.size());
  }
  r.pass = std::isfinite(r.value) && std::abs(r.value - target) <= tol;
  r.wall_s = seconds_since(t0);
  return r;
}

}  // namespace

dem::PairProperties ballast_pair(const CalibrationParams& p) {
  dem::PairProperties pp;
  pp.restitution = p.restitution;
  pp.sliding_friction = p.sliding_friction;
  pp.rolling_friction = p.rolling_friction;
  pp.rolling = p.rolling;
  return pp;
}

json to_json(const CalibrationParams& p) {
  return {{"restitution", p.restitution}, {"sliding_friction", p.sliding_friction}, {"rolling_friction", p.rolling_friction},
          {"rolling_model", dem::to_string(p.rolling)}, {"youngs_modulus_Pa", p.youngs_modulus},
          {"poisson_ratio", p.poisson_ratio}, {"density_kg_per_m3", p.density}, {"dt_fraction", p.dt_fraction}};
}

CalibrationParams calibration_params_from_json(const json& j, const std::string& where) {
  const json& o = j.contains("params") && j["params"].is_object() ? j["params"] : j;
  const std::string w = j.contains("params") ? where + ".params" : where;
  if (!o.is_object()) throw std::invalid_argument(w + ": expected an object of calibration parameters");
  CalibrationParams p;
  const std::vector<std::pair<const char*, double*>> numbers = {
      {"restitution", &p.restitution},       {"sliding_friction", &p.sliding_friction},
      {"rolling_friction", &p.rolling_friction}, {"youngs_modulus_Pa", &p.youngs_modulus},
      {"poisson_ratio", &p.poisson_ratio},   {"density_kg_per_m3", &p.density},
      {"dt_fraction", &p.dt_fraction}};
  for (const auto& [k, v] : o.items()) {
    if (k == "rolling_model") {
      if (!v.is_string()) throw std::invalid_argument(w + ".rolling_model: expected \"cdt\" or \"epsd\"");
      p.rolling = dem::rolling_model_from_string(v.get<std::string>());
      continue;
    }
    const auto it = std::find_if(numbers.begin(), numbers.end(), [&](const auto& n) { return k == n.first; });
    if (it == numbers.end()) throw std::invalid_argument(w + "." + k + ": unknown key");
    if (!v.is_number() || !std::isfinite(v.get<double>())) throw std::invalid_argument(w + "." + k + ": expected a finite number");
    *it->second = v.get<double>();
  }
  try {
    check_params(p);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(w + ": " + e.what());
  }
  return p;
}

json CalibrationResult::to_json() const {
  return {{"test", test},   {"quantity", quantity}, {"value", value},   {"unit", unit},
          {"target", target}, {"tolerance", tolerance}, {"pass", pass}, {"trials", trials}, {"std_error", std_error},
          {"detail", detail}, {"wall_s", wall_s}};
}

std::vector<dem::ClumpShape> calibration_stones(int spheres, double sieve_size) {
  std::vector<dem::ClumpShape> out;
  FillOptions o;
  o.spheres = spheres;
  o.resolution = 40;
  for (auto p : default_stone_params()) {
    p.sieve_size = sieve_size;
    out.push_back(fill_spheres(synthetic_stone(p), o).shape);
  }
  return out;
}

CalibrationResult tilt_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones) {
  check_params(p);
  const auto t0 = std::chrono::steady_clock::now();
  // Each stone in eight orientations about the vertical (a lab re-places a stone that topples).
  const int per_stone = 8;
  const int n = static_cast<int>(stones.size()) * per_stone;
  struct Trial { double angle = 0; double rotation = 0; bool slipped = false; };
  std::vector<Quat> rest;
  for (const auto& st : stones) rest.push_back(most_stable_rest(st));
  const auto res = trials<Trial>(n, thread_count(p), [&](int i) {
    const auto& st = stones[i / per_stone];
    const Quat q = Quat(Eigen::AngleAxisd(2.0 * kPi * (i % per_stone) / per_stone, Vec3::UnitZ())) * rest[i / per_stone];
    DemSystem sys = make_system(p, st.min_radius);
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), kPlate);
    // Flat: the thickness axis (largest principal moment, body z) vertical, 0.1 mm above.
    const int b = sys.add_clump(st, kBallast, Vec3(0, 0, -support(st, q, Vec3(0, 0, 1)) + 1e-4), q);
    const double dt = sys.settings().dt;
    const double size = st.bounding_radius;
    auto speed = [&] { return sys.body_velocity(b).norm() + size * sys.body_angular_velocity(b).norm(); };
    // Settle until at rest (0.1 mm/s), at least 0.3 s, at most 3 s.
    const auto chunk = static_cast<std::int64_t>(0.01 / dt);
    for (double t = 0; t < 3.0; t += chunk * dt) {
      sys.run(chunk);
      if (t > 0.3 && speed() < 1e-4) break;
    }
    const Vec3 x0 = sys.body_position(b);
    const Quat q0 = sys.body_orientation(b);
    const int every = 10;
    double theta = 0.0, theta_rest = 0.0;
    Trial t;
    // Slip: 2 mm of travel; its angle is the last one at which the stone was still at rest
    // (0.5 mm/s), so the detection distance does not bias the angle.
    while (theta < 70.0 * kPi / 180.0) {
      const double rate = (theta < 20.0 * kPi / 180.0 ? 20.0 : 5.0) * kPi / 180.0;  // rad/s
      theta += rate * every * dt;
      sys.set_gravity(kG * Vec3(-std::sin(theta), 0.0, -std::cos(theta)));
      sys.run(every);
      if (speed() < 5e-4) theta_rest = theta;
      if ((sys.body_position(b) - x0).norm() > 2e-3) {
        t.slipped = true;
        break;
      }
    }
    t.angle = theta_rest;
    t.rotation = rotation_angle(q0, sys.body_orientation(b));
    return t;
  });
  std::vector<double> mu;
  json per = json::array();
  int rocked = 0;
  for (int i = 0; i < n; ++i) {
    // Sliding moves the stone 2 mm with almost no rotation; a stone that rocks over its
    // downhill contact (or topples) turns by degrees first and measures no friction.
    const bool rock = res[i].rotation > 3.0 * kPi / 180;
    const double m = std::tan(res[i].angle);
    if (res[i].slipped && !rock) mu.push_back(m);
    rocked += rock;
    per.push_back({{"stone", stones[i / per_stone].name}, {"orientation_deg", 360.0 * (i % per_stone) / per_stone},
                   {"angle_deg", res[i].angle * 180 / kPi}, {"tan_angle", m},
                   {"mode", !res[i].slipped ? "held to 70°" : rock ? "rocked" : "slid"},
                   {"rotation_deg", res[i].rotation * 180 / kPi}});
  }
  if (mu.empty()) mu.push_back(std::numeric_limits<double>::quiet_NaN());
  auto r = finish("tilt", "tan θ at first slip (stones that slid)", "-", 0.861, 0.03, mu, t0);
  r.detail = {{"trials", per}, {"slid", static_cast<int>(mu.size())}, {"rocked", rocked}, {"params", to_json(p)},
              {"method", "gravity turned at 20°/s to 20°, then 5°/s; slip = 2 mm of travel, angle = last at rest (0.5 mm/s); trials that rocked or toppled (> 3° rotation by then) excluded"}};
  return r;
}

namespace {
std::vector<double> drop_trials(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones, int drops, json* per) {
  const double H = 0.2;
  struct Trial { double e = 0; double touch = 0; double apex = 0; double release = 0; };
  const auto res = trials<Trial>(drops, thread_count(p), [&](int i) {
    const auto& st = stones[i % stones.size()];
    dem::Rng rng(1000 + static_cast<std::uint64_t>(i));
    const Quat q = rng.orientation();
    DemSystem sys = make_system(p, st.min_radius);
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), kPlate);
    const int b = sys.add_clump(st, kBallast, Vec3(0, 0, H - support(st, q, Vec3(0, 0, 1))), q);
    const double dt = sys.settings().dt;
    Trial t;
    t.release = sys.body_position(b).z();
    const auto limit = static_cast<std::int64_t>(1.0 / dt);
    std::int64_t n = 0;
    while (lowest_sphere_point(sys) > 0.0 && n < limit) sys.step(), ++n;
    t.touch = sys.body_position(b).z();
    t.apex = t.touch;
    bool rose = false;
    for (; n < limit; ++n) {
      sys.step();
      const double z = sys.body_position(b).z();
      t.apex = std::max(t.apex, z);
      if (sys.body_velocity(b).z() > 0) rose = true;
      if (rose && (sys.body_velocity(b).z() < 0 && z < t.apex - 1e-4)) break;
    }
    t.e = std::sqrt(std::max(0.0, t.apex - t.touch) / (t.release - t.touch));
    return t;
  });
  std::vector<double> e;
  for (int i = 0; i < drops; ++i) {
    e.push_back(res[i].e);
    if (per) per->push_back({{"stone", stones[i % stones.size()].name}, {"e", res[i].e}, {"rebound_mm", 1e3 * (res[i].apex - res[i].touch)}});
  }
  return e;
}
}  // namespace

CalibrationResult drop_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones, int drops) {
  check_params(p);
  if (drops < 1 || drops > 10000) throw std::invalid_argument("drop test: drops must be 1–10000");
  const auto t0 = std::chrono::steady_clock::now();
  json per = json::array();
  auto e = drop_trials(p, stones, drops, &per);
  auto r = finish("drop", "e = √(h/H), centroid rebound", "-", 0.6, 0.03, e, t0);
  // The same drops four times stiffer: how much the reduced modulus matters.
  CalibrationParams stiff = p;
  stiff.youngs_modulus *= 4.0;
  const double e_stiff = mean(drop_trials(stiff, stones, drops, nullptr));
  r.detail = {{"trials", per}, {"params", to_json(p)}, {"drop_height_m", 0.2},
              {"stiffness_check", {{"youngs_modulus_Pa", stiff.youngs_modulus}, {"value", e_stiff}, {"change", e_stiff - r.value}}}};
  r.wall_s = seconds_since(t0);
  return r;
}

CalibrationResult roll_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones, int per_stone) {
  check_params(p);
  if (per_stone < 1 || per_stone > 100) throw std::invalid_argument("rolling test: per_stone must be 1–100");
  const auto t0 = std::chrono::steady_clock::now();
  const double slope = 60.0 * kPi / 180.0, start = 0.030;
  const Vec3 n1(std::sin(slope), 0.0, std::cos(slope));   // incline normal, into the domain
  const Vec3 up(-std::cos(slope), 0.0, std::sin(slope));  // up the incline
  const int n = static_cast<int>(stones.size()) * per_stone;
  struct Trial { double x = 0; double t = 0; };
  const auto res = trials<Trial>(n, thread_count(p), [&](int i) {
    const auto& st = stones[i / per_stone];
    const double phi = 2.0 * kPi * (i % per_stone) / per_stone;
    const Quat q = Quat(Eigen::AngleAxisd(slope, Vec3::UnitY())) * Quat(Eigen::AngleAxisd(phi, Vec3::UnitZ()));
    DemSystem sys = make_system(p, st.min_radius);
    sys.add_plane(Vec3::Zero(), n1, kPlate);
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), kPlate);
    const double d = -support(st, q, n1) + 1e-5;
    const double mz = support(st, q, Vec3(0, 0, 1));
    const double u = (start - mz - d * n1.z()) / up.z();
    const int b = sys.add_clump(st, kBallast, u * up + d * n1, q);
    const double dt = sys.settings().dt;
    const auto limit = static_cast<std::int64_t>(4.0 / dt), min_steps = static_cast<std::int64_t>(0.3 / dt);
    const double rest = 1e-6 * sys.body_mass(b);  // J: 1.4 mm/s
    std::int64_t k = 0;
    for (; k < limit; k += 100) {
      sys.run(100);
      if (k > min_steps && kinetic(sys) < rest) break;
    }
    return Trial{sys.body_position(b).x(), k * dt};
  });
  std::vector<double> x;
  json per = json::array();
  for (int i = 0; i < n; ++i) {
    x.push_back(1e3 * res[i].x);
    per.push_back({{"stone", stones[i / per_stone].name}, {"orientation_deg", 360.0 * (i % per_stone) / per_stone},
                   {"distance_mm", x.back()}, {"time_to_rest_s", res[i].t}});
  }
  auto r = finish("roll", "horizontal distance, foot of the 60° plate to the centroid at rest", "mm", 34.532, 3.0, x, t0);
  r.detail = {{"trials", per}, {"params", to_json(p)}, {"incline_deg", 60}, {"start_height_mm", 30}};
  return r;
}
namespace {
// An open tube of radius r from z0 to z1 (triangles), for the repose cylinder.
dem::TriangleMesh tube(double r, double z0, double z1, int segments, int rows) {
  dem::TriangleMesh m;
  m.name = "cylinder";
  for (int j = 0; j <= rows; ++j)
    for (int i = 0; i < segments; ++i) {
      const double a = 2.0 * kPi * i / segments;
      m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), z0 + (z1 - z0) * j / rows);
    }
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < segments; ++i) {
      const int a = j * segments + i, b = j * segments + (i + 1) % segments;
      m.triangles.push_back({a, a + segments, b});
      m.triangles.push_back({b, a + segments, b + segments});
    }
  m.build_topology();
  return m;
}
}  // namespace

namespace {
CalibrationResult repose_heap(const CalibrationParams& p, const ReposeOptions& o) {
  if (o.stones < 20 || o.stones > 20000) throw std::invalid_argument("repose test: stones must be 20–20000");
  if (!(o.cylinder_radius > 0.03 && o.cylinder_radius < 2.0)) throw std::invalid_argument("repose test: cylinder radius must be 0.03–2 m");
  if (!(o.lift_speed > 0.0 && o.lift_speed <= 2.0)) throw std::invalid_argument("repose test: lift speed must be in (0, 2] m/s");
  const auto t0 = std::chrono::steady_clock::now();
  // Templates at unit sieve size; sizes from the fine half of the TB/T 2140 curve (22.4–40 mm,
  // the band midpoints' shares), so the heap holds enough stones across its width.
  FillOptions fo;
  fo.spheres = o.spheres;
  fo.resolution = 40;
  fo.min_radius = 0.1;
  std::vector<FilledStone> unit;
  std::vector<TemplateSize> ts;
  for (const auto& sp : default_stone_params()) {
    unit.push_back(fill_spheres(synthetic_stone(sp), fo));
    ts.push_back({unit.back().shape.volume, unit.back().report.sieve_size});
  }
  SieveCurve fine;
  fine.name = "TB/T 2140 special grade, 22.4–40 mm part";
  fine.sizes = {0.0224, 0.0315, 0.040};
  fine.passing = {0.0, 0.13 / 0.475, 1.0};
  dem::Rng rng(o.seed);
  auto draw = sample_gradation(fine, ts, 2.0e-5 * o.stones * 1.5, rng);
  // A random subset of the requested size (still a sample of the same distribution).
  for (std::size_t i = draw.stones.size(); i > 1; --i)
    std::swap(draw.stones[i - 1], draw.stones[static_cast<std::size_t>(rng.uniform() * i) % i]);
  if (static_cast<int>(draw.stones.size()) < o.stones) throw std::runtime_error("repose test: too few stones drawn");
  draw.stones.resize(o.stones);
  std::stable_sort(draw.stones.begin(), draw.stones.end(), [](const StoneDraw& x, const StoneDraw& y) { return x.volume > y.volume; });
  std::vector<dem::ClumpShape> shapes;
  double rmin = 1e300, bounding = 0;
  for (const auto& d : draw.stones) {
    shapes.push_back(scaled(unit[d.template_index].shape, d.scale));
    rmin = std::min(rmin, shapes.back().min_radius);
    bounding += 4.0 / 3.0 * kPi * std::pow(shapes.back().bounding_radius, 3);
  }
  dem::MaterialTable mt = materials(p);
  // The cylinder: a smooth steel or PVC tube [our choice]: μ_s 0.3, no rolling friction.
  const int kWall = mt.add({"cylinder", p.youngs_modulus, p.poisson_ratio, 0.0});
  dem::PairProperties wall_pair;
  wall_pair.restitution = p.restitution;
  wall_pair.sliding_friction = 0.3;
  wall_pair.rolling_friction = 0.0;
  mt.set_pair(kBallast, kWall, wall_pair);
  dem::Settings set;
  set.dt = time_step(p, rmin);
  set.threads = thread_count(p);
  DemSystem sys(std::move(mt), set);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), kPlate);
  const double R = o.cylinder_radius;
  // Rained in layers into the square inscribed in the cylinder (drops of one layer at most).
  const double side = R * std::sqrt(2.0) * 0.98;
  // Random sequential placement of bounding spheres reaches about 30 % of the space; the
  // settled heap is far denser, so this bounds the tube's height.
  const double cyl_height = bounding / (side * side * 0.25) + 0.05;
  const int cyl = sys.add_mesh(tube(R, 0.0, cyl_height, 64, std::max(4, static_cast<int>(cyl_height / 0.02))), kWall);
  std::vector<dem::PackItem> items;
  for (const auto& sh : shapes) items.push_back({&sh, 0.0, kBallast});
  RainOptions rain;
  rain.lo = Eigen::Vector2d(-0.5 * side, -0.5 * side);
  rain.hi = Eigen::Vector2d(0.5 * side, 0.5 * side);
  rain.floor = 0.002;
  const auto rained = rain_in_layers(sys, items, rain, rng);
  const double dt = sys.settings().dt;
  const auto chunk = static_cast<std::int64_t>(0.02 / dt);
  auto settle = [&](double tmin, double tmax) {
    double t = 0;
    for (; t < tmax; t += chunk * dt) {
      sys.run(chunk);
      if (t > tmin && kinetic(sys) < 1e-5 * sys.body_count()) break;
    }
    return t;
  };
  const double t_fill = settle(0.3, 2.0);
  // Lift the cylinder clear of the heap, then let the heap come to rest.
  sys.set_mesh_velocity(cyl, Vec3(0, 0, o.lift_speed));
  double top_z = 0;
  for (int s2 = 0; s2 < sys.sphere_count(); ++s2) top_z = std::max(top_z, sys.sphere_position(s2).z() + sys.sphere_radius(s2));
  const auto lift_steps = static_cast<std::int64_t>((top_z + 0.01) / o.lift_speed / dt);
  sys.run(lift_steps);
  sys.set_mesh_velocity(cyl, Vec3::Zero());
  const double t_rest = settle(0.3, 3.0);
  // The heap's outer profile: highest sphere top per 10 mm ring, the cone's flank fitted where
  // the profile lies between 15 % and 85 % of the heap height h1.
  const double ring = 0.010;
  std::vector<double> top;
  for (int s2 = 0; s2 < sys.sphere_count(); ++s2) {
    const Vec3 x = sys.sphere_position(s2);
    const auto k = static_cast<std::size_t>(std::hypot(x.x(), x.y()) / ring);
    if (top.size() <= k) top.resize(k + 1, 0.0);
    top[k] = std::max(top[k], x.z() + sys.sphere_radius(s2));
  }
  double h1 = 0;
  for (std::size_t k = 0; k < std::min<std::size_t>(top.size(), 3); ++k) h1 = std::max(h1, top[k]);
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int nfit = 0;
  json profile = json::array();
  for (std::size_t k = 0; k < top.size(); ++k) {
    const double rho = (k + 0.5) * ring;
    profile.push_back({1e3 * rho, 1e3 * top[k]});
    if (top[k] > 0.15 * h1 && top[k] < 0.85 * h1) {
      sx += rho, sy += top[k], sxx += rho * rho, sxy += rho * top[k];
      ++nfit;
    }
  }
  double alpha = std::numeric_limits<double>::quiet_NaN(), r_base = 0;
  if (nfit >= 3) {
    const double slope = (nfit * sxy - sx * sy) / (nfit * sxx - sx * sx);
    const double icpt = (sy - slope * sx) / nfit;
    r_base = slope < 0 ? -icpt / slope : 0;
    alpha = slope < 0 ? std::atan2(h1, r_base) * 180 / kPi : 0;
  }
  auto r = finish("repose", "α = arctan(h1 / r), cylinder lift", "deg", 37.5, 3.0, {alpha}, t0);
  r.detail = {{"params", to_json(p)}, {"stones", o.stones}, {"spheres_per_stone", o.spheres},
              {"cylinder_radius_mm", 1e3 * R}, {"lift_speed_m_per_s", o.lift_speed}, {"heap_height_mm", 1e3 * h1},
              {"base_radius_mm", 1e3 * r_base}, {"profile_mm", profile}, {"fitted_rings", nfit},
              {"rain_layers", rained.layers}, {"simulated_s", {{"rain", rained.simulated_s}, {"fill", t_fill}, {"lift", lift_steps * dt}, {"rest", t_rest}}}, {"settled_fill_height_mm", 1e3 * top_z},
              {"cylinder_friction", 0.3}, {"dt_s", dt}, {"seed", o.seed}};
  return r;
}
}  // namespace

CalibrationResult repose_test(const CalibrationParams& p, const ReposeOptions& o) {
  check_params(p);
  if (o.heaps < 1 || o.heaps > 1000) throw std::invalid_argument("repose test: heaps must be 1–1000");
  if (o.heaps == 1) return repose_heap(p, o);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> angles;
  json heaps = json::array();
  for (int k = 0; k < o.heaps; ++k) {
    ReposeOptions one = o;
    one.heaps = 1;
    one.seed = o.seed + static_cast<std::uint64_t>(k);
    const CalibrationResult h = repose_heap(p, one);
    angles.push_back(h.value);
    json d = h.detail;
    d["angle_deg"] = h.value;
    d["wall_s"] = h.wall_s;
    heaps.push_back(std::move(d));
  }
  auto r = finish("repose", "α = arctan(h1 / r), cylinder lift, mean of heaps", "deg", 37.5, 3.0, angles, t0);
  r.detail = {{"params", to_json(p)}, {"stones", o.stones}, {"spheres_per_stone", o.spheres}, {"first_seed", o.seed},
              {"heaps", heaps}};
  return r;
}

namespace {
// Bisection on a monotone measured quantity f(x) for f = target over [lo, hi]; `increasing`
// says which way f goes. Each evaluation is logged.
double solve(const std::function<double(double)>& f, double target, double lo, double hi, bool increasing, bool log_scale,
             int iterations, json& log, const std::string& name) {
  // Measured quantities carry trial-to-trial scatter, so the answer is the evaluated value
  // closest to the target, not the last bracket's midpoint.
  auto mid = [&](double a, double b) { return log_scale ? std::sqrt(a * b) : 0.5 * (a + b); };
  double best = mid(lo, hi), best_err = 1e300;
  for (int k = 0; k < iterations; ++k) {
    const double x = mid(lo, hi);
    const double v = f(x);
    log.push_back({{"parameter", name}, {"value", x}, {"measured", v}, {"target", target}});
    if (std::abs(v - target) < best_err) best_err = std::abs(v - target), best = x;
    if ((v < target) == increasing) lo = x;
    else hi = x;
  }
  return best;
}
}  // namespace

CalibrationFit calibrate(const CalibrationParams& start, const CalibrationTargets& t,
                         const std::vector<dem::ClumpShape>& stones, bool with_repose) {
  CalibrationFit fit;
  fit.params = start;
  auto& p = fit.params;
  // μ_s: tan θ of the stones that slide is μ_s itself up to the detection, so a ratio update.
  for (int k = 0; k < 3; ++k) {
    const double v = tilt_test(p, stones).value;
    fit.iterations.push_back({{"parameter", "sliding_friction"}, {"value", p.sliding_friction}, {"measured", v}, {"target", t.tilt_mu}});
    if (!std::isfinite(v)) throw std::runtime_error("calibration: no stone slid in the tilt test");
    if (std::abs(v - t.tilt_mu) < 0.002) break;
    p.sliding_friction *= t.tilt_mu / v;
  }
  for (int round = 0; round < 2; ++round) {
    p.restitution = solve([&](double e) { auto q = p; q.restitution = e; return mean(drop_trials(q, stones, 40, nullptr)); },
                          t.drop_e, 0.05, 0.99, true, false, 8, fit.iterations, "restitution");
    p.rolling_friction = solve([&](double mr) { auto q = p; q.rolling_friction = mr; return roll_test(q, stones, 6).value; },
                               t.roll_mm, 1e-3, 1.0, false, true, 9, fit.iterations, "rolling_friction");
  }
  fit.results.push_back(tilt_test(p, stones));
  fit.results.push_back(drop_test(p, stones, 40));
  fit.results.push_back(roll_test(p, stones, 6));
  if (with_repose) fit.results.push_back(repose_test(p));
  fit.converged = true;
  for (std::size_t k = 0; k < 3; ++k) fit.converged = fit.converged && fit.results[k].pass;
  return fit;
}

json CalibrationFit::to_json() const {
  json r = json::array();
  for (const auto& x : results) r.push_back(x.to_json());
  return {{"params", bed::to_json(params)}, {"converged", converged}, {"iterations", iterations}, {"results", r}};
}

}  // namespace bedtwin::bed
