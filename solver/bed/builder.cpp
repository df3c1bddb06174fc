#include "solver/bed/builder.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "solver/bed/deposit.h"
#include "solver/bed/sphere_fill.h"
#include "solver/bed/stone.h"
#include "solver/common/atomic_file.h"
#include "solver/dem/resume_journal.h"
#include "solver/dem/vtk_writer.h"

namespace bedtwin::bed {

namespace {
using dem::DemSystem;
using dem::Vec3;
using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr int kBallast = 0, kBase = 1, kSleeper = 2, kSmooth = 3;

std::string fmt_fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string fmt_number(double v) {  // shortest form: 50, 2.5
  std::ostringstream s;
  s << v;
  return s.str();
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

dem::MaterialTable bed_materials(const BedBuildOptions& o) {
  const auto& p = o.ballast;
  dem::MaterialTable t;
  t.add({"ballast", p.youngs_modulus, p.poisson_ratio, p.density});
  t.add({"base", 36e9, 0.2, 0.0});     // concrete floor of the bench pit [literature, C60-like]
  t.add({"sleeper", 36e9, 0.2, 0.0});  // C60 concrete [literature]
  t.add({"smooth", p.youngs_modulus, p.poisson_ratio, 0.0});  // symmetry and profile walls
  const dem::PairProperties bb = ballast_pair(p);
  t.set_default_pair(bb);
  dem::PairProperties base = bb, sl = bb, smooth = bb;
  base.sliding_friction = o.base_friction;
  base.restitution = o.base_restitution;
  sl.sliding_friction = o.sleeper_friction;
  sl.restitution = o.sleeper_restitution;
  // A symmetry plane is a mirror: no friction, no rolling resistance.
  smooth.sliding_friction = 0.0;
  smooth.rolling_friction = 0.0;
  t.set_pair(kBallast, kBase, base);
  t.set_pair(kBallast, kSleeper, sl);
  t.set_pair(kBallast, kSmooth, smooth);
  return t;
}

namespace {

double rayleigh_step(const CalibrationParams& p, double r) {
  const double g = p.youngs_modulus / (2.0 * (1.0 + p.poisson_ratio));
  return kPi * r * std::sqrt(p.density / g) / (0.1631 * p.poisson_ratio + 0.8766);
}

// A rectangle origin + [0,1]·u + [0,1]·v split into squares of about `h`, wound so that its
// normal is u × v.
void add_face(dem::TriangleMesh& m, const Vec3& origin, const Vec3& u, const Vec3& v, double h) {
  const int nu = std::max(1, static_cast<int>(std::ceil(u.norm() / h)));
  const int nv = std::max(1, static_cast<int>(std::ceil(v.norm() / h)));
  const int base = static_cast<int>(m.vertices.size());
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) m.vertices.push_back(origin + u * (double(i) / nu) + v * (double(j) / nv));
  auto id = [&](int i, int j) { return base + j * (nu + 1) + i; };
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
}

// The sleeper as a box [x0,x1]×[y0,y1]×[z0,z1], faces outward; without the y0 face when it
// lies on the symmetry plane. Faces split into 50 mm squares.
dem::TriangleMesh sleeper_box(const std::string& name, double x0, double x1, double y0, double y1, double z0, double z1,
                              bool open_y0) {
  dem::TriangleMesh m;
  m.name = name;
  const double h = 0.05;
  const Vec3 dx(x1 - x0, 0, 0), dy(0, y1 - y0, 0), dz(0, 0, z1 - z0);
  const Vec3 o(x0, y0, z0);
  add_face(m, o, dy, dx, h);                    // bottom, normal −z
  add_face(m, o + dz, dx, dy, h);               // top, +z
  if (!open_y0) add_face(m, o, dx, dz, h);      // x–z face at y0: normal −y
  add_face(m, o + dy, dz, dx, h);               // at y1: +y
  add_face(m, o, dz, dy, h);                    // at x0: −x
  add_face(m, o + dx, dy, dz, h);               // at x1: +x
  // Weld the faces' shared edge vertices (to a nanometre) so that edges between faces are
  // shared and a stone on a sleeper edge feels one contact, not one per face.
  std::map<std::array<long long, 3>, int> index;
  std::vector<int> remap(m.vertices.size());
  std::vector<Vec3> welded;
  for (std::size_t v = 0; v < m.vertices.size(); ++v) {
    const std::array<long long, 3> k{std::llround(m.vertices[v].x() * 1e9), std::llround(m.vertices[v].y() * 1e9),
                                     std::llround(m.vertices[v].z() * 1e9)};
    const auto [it, fresh] = index.emplace(k, static_cast<int>(welded.size()));
    if (fresh) welded.push_back(m.vertices[v]);
    remap[v] = it->second;
  }
  for (auto& t : m.triangles)
    for (int& v : t) v = remap[static_cast<std::size_t>(v)];
  m.vertices = std::move(welded);
  return m;
}

struct Geometry {
  BedPreset preset;
  CrossSection xs;
  double length = 0, B = 0, ylo = 0, yhi = 0;
  // The temporary profile walls stand this far (horizontally) outside the slope, so that the
  // heap can fill the slope to its surface before it is trimmed.
  double wall_offset = 0;
  double slope_norm = 0;
  std::vector<double> sleeper_x;
  bool inside_profile(const Vec3& c, double r) const {
    return std::abs(c.y()) + xs.side_slope * c.z() + r * slope_norm <= B + wall_offset;
  }
  // Horizontal footprint of sleeper k, optionally grown by `g`.
  bool over_sleeper(double x, double y, double g = 0.0) const {
    for (double xc : sleeper_x) {
      double dx = x - xc;
      if (preset.periodic) dx -= length * std::nearbyint(dx / length);
      if (std::abs(dx) <= 0.5 * xs.sleeper_width + g && std::abs(y) <= 0.5 * xs.sleeper_length + g) return true;
    }
    return false;
  }
  double clearance_to_sleepers(const Vec3& c) const {  // distance from a point to the nearest box
    double best = 1e300;
    for (double xc : sleeper_x) {
      double dx = c.x() - xc;
      if (preset.periodic) dx -= length * std::nearbyint(dx / length);
      const double ex = std::max(0.0, std::abs(dx) - 0.5 * xs.sleeper_width);
      const double ey = std::max(0.0, std::abs(c.y()) - 0.5 * xs.sleeper_length);
      const double ez = std::max({0.0, xs.sleeper_bottom() - c.z(), c.z() - xs.sleeper_top()});
      best = std::min(best, std::sqrt(ex * ex + ey * ey + ez * ez));
    }
    return best;
  }
};

Geometry make_geometry(const BedPreset& preset, const CrossSection& xs) {
  Geometry g;
  g.preset = preset;
  g.xs = xs;
  g.length = preset.sleepers * xs.spacing;
  g.B = xs.base_half_width();
  g.ylo = preset.half_width ? 0.0 : -g.B;
  g.yhi = g.B;  // widened with the wall offset once the stones are known
  g.slope_norm = std::sqrt(1.0 + xs.side_slope * xs.side_slope);
  for (int k = 0; k < preset.sleepers; ++k) g.sleeper_x.push_back(xs.spacing * (k + 0.5));
  return g;
}

// Final walls: base, symmetry plane, end walls. The temporary profile planes come after them.
void add_walls(DemSystem& sys, const Geometry& g, bool profile) {
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), kBase);
  if (g.preset.half_width) sys.add_plane(Vec3::Zero(), Vec3(0, 1, 0), kSmooth);
  if (g.preset.periodic) {
    sys.set_periodic(0, 0.0, g.length);
  } else {
    sys.add_plane(Vec3::Zero(), Vec3(1, 0, 0), kBase);
    sys.add_plane(Vec3(g.length, 0, 0), Vec3(-1, 0, 0), kBase);
  }
  if (profile) {
    const double s = g.xs.side_slope;
    const double b = g.B + g.wall_offset;
    sys.add_plane(Vec3(0, b, 0), Vec3(0, -1, -s) / g.slope_norm, kSmooth);
    if (!g.preset.half_width) sys.add_plane(Vec3(0, -b, 0), Vec3(0, 1, -s) / g.slope_norm, kSmooth);
  }
}

std::vector<int> add_sleepers(DemSystem& sys, const Geometry& g, const std::vector<double>& z_bottom) {
  std::vector<int> ids;
  for (std::size_t k = 0; k < g.sleeper_x.size(); ++k) {
    const double xc = g.sleeper_x[k], hw = 0.5 * g.xs.sleeper_width, hl = 0.5 * g.xs.sleeper_length;
    const double zb = z_bottom.empty() ? g.xs.sleeper_bottom() : z_bottom[k];
    ids.push_back(sys.add_mesh(sleeper_box("sleeper" + std::to_string(k + 1), xc - hw, xc + hw, g.preset.half_width ? 0.0 : -hl, hl,
                                           zb, zb + g.xs.sleeper_height, g.preset.half_width),
                               kSleeper));
  }
  return ids;
}

struct Templates {
  std::vector<FilledStone> filled;
  std::vector<TemplateSize> sizes;
};

Templates make_templates(const BedBuildOptions& o) {
  Templates t;
  FillOptions fo;
  fo.spheres = o.spheres_per_stone;
  fo.resolution = 40;
  fo.min_radius = o.min_sphere_fraction;
  for (const auto& sp : default_stone_params()) {
    t.filled.push_back(fill_spheres(synthetic_stone(sp), fo));
    t.sizes.push_back({t.filled.back().shape.volume, t.filled.back().report.sieve_size});
  }
  return t;
}

dem::Settings bed_settings(const BedBuildOptions& o, double min_radius) {
  dem::Settings s;
  s.dt = o.ballast.dt_fraction * rayleigh_step(o.ballast, min_radius);
  s.threads = o.threads > 0 ? o.threads : omp_get_max_threads();
  return s;
}


// Steps the system with the sleepers free: each moves vertically under its weight, the
// ballast's force and `load(t)` (N, downward, per sleeper of the model), semi-implicit Euler at
// the DEM step.
void run_with_sleepers(DemSystem& sys, std::vector<SleeperBox>& sleepers, std::int64_t steps,
                       const SleeperLoad& load, const std::function<bool()>& should_stop = {}) {
  const double dt = sys.settings().dt;
  run_stoppable(sys, steps, should_stop, [&](std::int64_t) {
    const double t = sys.time();
    for (std::size_t k = 0; k < sleepers.size(); ++k) {
      auto& s = sleepers[k];
      const double fz = sys.mesh_force(s.mesh).z() - (load ? load(t, static_cast<int>(k)) : 0.0) - s.mass * 9.81;
      s.velocity += dt * fz / s.mass;
      sys.set_mesh_velocity(s.mesh, Vec3(0, 0, s.velocity));
    }
  });
}

double mesh_bottom(const DemSystem& sys, int mesh) {
  double z = 1e300;
  for (const auto& v : sys.mesh(mesh).vertices) z = std::min(z, v.z());
  return z;
}

}  // namespace

json VoidRatio::to_json() const {
  return {{"control_volume_m", {{"lo", {box.lo.x(), box.lo.y(), box.lo.z()}}, {"hi", {box.hi.x(), box.hi.y(), box.hi.z()}}}},
          {"volume_m3", box.volume()},
          {"sampling_cell_m", cell},
          {"solid_spheres_m3", solid_spheres},
          {"solid_stones_m3", solid_stones},
          {"void_ratio_spheres", void_ratio_spheres},
          {"void_ratio_stones", void_ratio_stones},
          {"void_ratio_stones_resolved", stones_resolved()}};
}


VoidRatio void_ratio_in_box(const DemSystem& sys, const AxisBox& box, double cell, const std::vector<double>& stone_factor) {
  if (!(cell > 0) || !((box.hi - box.lo).minCoeff() > cell)) throw std::invalid_argument("void ratio: the box must be larger than the sampling cell");
  double rmax = 0;
  for (int s = 0; s < sys.sphere_count(); ++s) rmax = std::max(rmax, sys.sphere_radius(s));
  const double h = std::max(2.0 * rmax, cell);
  struct S { Vec3 x; double r2; int body; };
  std::unordered_map<std::int64_t, std::vector<S>> grid;
  auto key = [](int i, int j, int k) {
    return (static_cast<std::int64_t>(i) * 73856093) ^ (static_cast<std::int64_t>(j) * 19349663) ^ (static_cast<std::int64_t>(k) * 83492791);
  };
  auto cidx = [&](double v, double lo) { return static_cast<int>(std::floor((v - lo) / h)); };
  // Spheres reaching into the box, with their periodic images on periodic axes.
  for (int s = 0; s < sys.sphere_count(); ++s) {
    const double r = sys.sphere_radius(s);
    const Vec3 x0 = sys.sphere_position(s);
    for (int ix = -1; ix <= 1; ++ix)
      for (int iy = -1; iy <= 1; ++iy)
        for (int iz = -1; iz <= 1; ++iz) {
          const int sh[3] = {ix, iy, iz};
          Vec3 x = x0;
          bool skip = false;
          for (int a = 0; a < 3; ++a) {
            if (sh[a] == 0) continue;
            if (!sys.periodic(a)) skip = true;
            else x[a] += sh[a] * sys.period_length(a);
          }
          if (skip) continue;
          if ((x.array() + r < box.lo.array()).any() || (x.array() - r > box.hi.array()).any()) continue;
          grid[key(cidx(x.x(), box.lo.x()), cidx(x.y(), box.lo.y()), cidx(x.z(), box.lo.z()))].push_back({x, r * r, sys.sphere_body(s)});
        }
  }
  const Eigen::Vector3i n = ((box.hi - box.lo) / cell).array().floor().cast<int>();
  const Vec3 step = (box.hi - box.lo).cwiseQuotient(n.cast<double>());  // cell-centred points
  std::vector<double> body_points(static_cast<std::size_t>(sys.body_count()), 0.0);
  double solid = 0;
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const Vec3 p = box.lo + step.cwiseProduct(Vec3(i + 0.5, j + 0.5, k + 0.5));
        const int ci = cidx(p.x(), box.lo.x()), cj = cidx(p.y(), box.lo.y()), ck = cidx(p.z(), box.lo.z());
        int hit = -1;
        for (int di = -1; di <= 1 && hit < 0; ++di)
          for (int dj = -1; dj <= 1 && hit < 0; ++dj)
            for (int dk = -1; dk <= 1 && hit < 0; ++dk) {
              const auto f = grid.find(key(ci + di, cj + dj, ck + dk));
              if (f == grid.end()) continue;
              for (const S& s : f->second)
                if ((s.x - p).squaredNorm() <= s.r2) {
                  hit = s.body;
                  break;
                }
            }
        if (hit >= 0) {
          solid += 1;
          body_points[static_cast<std::size_t>(hit)] += 1;
        }
      }
  VoidRatio v;
  v.box = box;
  v.cell = cell;
  const double dv = step.prod();
  v.solid_spheres = solid * dv;
  double stones = 0;
  for (int b = 0; b < sys.body_count(); ++b) {
    const double f = stone_factor.empty() ? 1.0 : stone_factor.at(static_cast<std::size_t>(sys.body_id(b)));
    stones += body_points[static_cast<std::size_t>(b)] * f;
  }
  v.solid_stones = std::min(stones * dv, box.volume());
  v.void_ratio_spheres = v.solid_spheres > 0 ? (box.volume() - v.solid_spheres) / v.solid_spheres : 1e300;
  v.void_ratio_stones = v.solid_stones > 0 ? (box.volume() - v.solid_stones) / v.solid_stones : 1e300;
  return v;
}

AxisBox control_volume(const BedPreset& preset, const CrossSection& xs, double largest_stone) {
  const int mid = preset.sleepers / 2;
  const double xc = xs.spacing * (mid + 0.5);
  // Out to 0.3 m short of the sleeper end (on a 2.6 m sleeper; proportionally on others).
  const double yend = 0.5 * xs.sleeper_length * (1.0 - 0.6 / 2.6);
  AxisBox b;
  b.lo = Vec3(xc - 0.5 * xs.sleeper_width, preset.half_width ? 0.0 : -yend, largest_stone);
  b.hi = Vec3(xc + 0.5 * xs.sleeper_width, yend, xs.sleeper_bottom() - largest_stone);
  if (!(b.hi.z() - b.lo.z() > 0.02))
    throw std::invalid_argument("bed: the layer under the sleeper is too thin for a control volume (two largest stones + 20 mm)");
  return b;
}

json BedReport::to_json() const {
  json cyc = json::array(), pass = json::array();
  for (double s : cycle_settlement) cyc.push_back(s * 1e3);
  for (double x : achieved_passing) pass.push_back(100 * x);
  return {{"preset", preset},
          {"stones", stones},
          {"spheres", spheres},
          {"rained_stones", rained_stones},
          {"levelled_out", levelled_out},
          {"trimmed_out", trimmed_out},
          {"achieved_passing_percent", pass},
          {"max_gradation_deviation_pp", 100 * max_gradation_deviation},
          {"time_step_s", time_step},
          {"simulated_s", simulated_s},
          {"wall_s", wall_s},
          {"sphere_steps", sphere_steps},
          {"before_compaction", before_compaction.to_json()},
          {"after_compaction", after_compaction.to_json()},
          {"cycle_settlement_mm", cyc},
          {"preload_cycles", preload_cycles},
          {"preload_start_bottom_m", preload_start_bottom},
          {"sleeper_settlement_mm", sleeper_settlement * 1e3},
          {"sleeper_contacts", sleeper_contacts},
          {"stiffening", stiffening},
          {"phases", phases},
          {"builds", builds}};
}

void BedReport::itemise_earlier() {
  if (phases.empty() && wall_s > 0) mark_phase("earlier (not itemised)", simulated_s, "unrecorded");
}

void BedReport::note_builds(const std::vector<std::string>& run) {
  for (const std::string& b : run)
    if (builds.empty() || builds.back() != b) builds.push_back(b);
}

void BedReport::mark_phase(const std::string& name, double simulated_total, const std::string& build) {
  double wall = 0, sim = 0;
  for (const auto& p : phases) wall += p.at("wall_s").get<double>(), sim += p.at("simulated_s").get<double>();
  phases.push_back({{"phase", name}, {"wall_s", std::max(0.0, wall_s - wall)}, {"simulated_s", std::max(0.0, simulated_total - sim)},
                    {"build", build.empty() ? std::string(dem::build_id()) : build}});
}

namespace {

json sleepers_json(const std::vector<SleeperBox>& sleepers) {
  json sl = json::array();
  for (const auto& s : sleepers)
    sl.push_back({{"mesh", s.mesh}, {"x_centre_m", s.x_centre}, {"mass_kg", s.mass}, {"z0_m", s.z0}, {"velocity_m_per_s", s.velocity}});
  return sl;
}

std::vector<SleeperBox> sleepers_from_json(const json& sl) {
  std::vector<SleeperBox> out;
  for (const auto& s : sl)
    out.push_back({s.at("mesh").get<int>(), s.at("x_centre_m").get<double>(), s.at("mass_kg").get<double>(), s.at("z0_m").get<double>(),
                   s.at("velocity_m_per_s").get<double>()});
  return out;
}

BedReport report_from_json(const json& j);

// The report's figures in SI, exactly (the report's JSON converts some to mm and percent).
json report_state(const BedReport& r) {
  return {{"report", r.to_json()},
          {"cycle_settlement_m", r.cycle_settlement},
          {"achieved_passing", r.achieved_passing},
          {"max_gradation_deviation", r.max_gradation_deviation},
          {"sleeper_settlement_m", r.sleeper_settlement}};
}

BedReport report_from_state(const json& st) {
  BedReport r = report_from_json(st.at("report"));
  r.cycle_settlement = st.at("cycle_settlement_m").get<std::vector<double>>();
  r.achieved_passing = st.at("achieved_passing").get<std::vector<double>>();
  r.max_gradation_deviation = st.at("max_gradation_deviation");
  r.sleeper_settlement = st.at("sleeper_settlement_m");
  return r;
}

// The state a build carries between its phases.
struct Build {
  Build(const BedBuildOptions& opts, Geometry geo, dem::MaterialTable table) : o(opts), g(std::move(geo)), mt(std::move(table)) {}
  const BedBuildOptions& o;
  Geometry g;
  dem::MaterialTable mt;
  dem::Settings set;
  std::vector<dem::ClumpShape> shapes;  // per draw
  std::vector<StoneDraw> draws;
  std::vector<double> template_factor;
  std::unique_ptr<DemSystem> sys;
  std::vector<int> body_draw;  // creation id → draw
  std::vector<char> used;      // per draw: rained (in the bed or removed)
  std::vector<SleeperBox> sleepers;
  double sphere_steps = 0;
  double cell = 0.01;
  double simulated = 0;  // s, over all phases (a rebuilt system starts its clock at zero)
  const Templates* tp = nullptr;
  std::string fill_state = "not measured";  // how full the last `done` check found the heap
  dem::Rng supply_rng{0};
  double supply_volume = 0;  // m³ of stone per extra draw
  int draw_rounds = 0;       // more_stones() calls (the first included)

  void progress(const std::string& phase, const std::string& detail) const {
    if (o.on_progress) o.on_progress(phase, sys ? sys->time() : 0.0, detail);
  }
  // Runs `steps`; sleepers that are free move vertically under their weight, the ballast and
  // `load(t)` (N, downward, per sleeper of this model).
  void run(std::int64_t steps, bool sleepers_free = false) {
    simulated += static_cast<double>(steps) * sys->settings().dt;
    if (!sleepers_free || sleepers.empty()) run_stoppable(*sys, steps, o.should_stop);
    else run_with_sleepers(*sys, sleepers, steps, {}, o.should_stop);
    sphere_steps += static_cast<double>(steps) * sys->sphere_count();
  }
  double sleeper_bottom(const SleeperBox& s) const {
    double z = 1e300;
    for (const auto& v : sys->mesh(s.mesh).vertices) z = std::min(z, v.z());
    return z;
  }
  void rebuild(const std::function<bool(int body)>& keep, bool profile) {
    auto next = std::make_unique<DemSystem>(mt, set);
    add_walls(*next, g, profile);
    std::vector<int> next_draw;
    for (int b = 0; b < sys->body_count(); ++b) {
      if (!keep(b)) continue;
      const int draw = body_draw[static_cast<std::size_t>(sys->body_id(b))];
      next->add_clump(shapes[static_cast<std::size_t>(draw)], kBallast, sys->body_position(b), sys->body_orientation(b),
                      sys->body_velocity(b), sys->body_angular_velocity(b));
      next_draw.push_back(draw);
    }
    if (!sleepers.empty()) {
      std::vector<double> zb;
      for (const auto& s : sleepers) zb.push_back(sleeper_bottom(s));
      const auto ids = add_sleepers(*next, g, zb);
      for (std::size_t k = 0; k < ids.size(); ++k) sleepers[k].mesh = ids[k];
    }
    sys = std::move(next);
    body_draw = std::move(next_draw);
  }
  // Rains until `done`; after every settled layer `save_point(rain state)` may record a resume
  // point, and `resume` (such a state) continues a rain where it stood.
  void rain(const std::string& phase, const std::function<bool(const Vec3&, double)>& admit,
            const std::function<bool(const DemSystem&)>& done, const json& resume,
            const std::function<void(const json&)>& save_point) {
    HeapRainOptions ro;
    ro.lo = Eigen::Vector2d(0.0, g.ylo);
    ro.hi = Eigen::Vector2d(g.length, g.yhi);
    ro.periodic_x = g.preset.periodic;
    ro.cell = cell;
    ro.layer_height = o.layer_height;
    ro.settle_s = o.layer_settle_s;
    ro.freeze_depth = o.freeze_depth;
    ro.admit = admit;
    ro.done = done;
    ro.should_stop = o.should_stop;
    ro.on_layer = [&](const HeapRainReport& r) {
      progress(phase, "layer " + std::to_string(r.layers) + ", " + std::to_string(r.placed) + " stones, " + std::to_string(sys->sphere_count()) +
                          " spheres; settled " + fmt_fixed(r.last_settle_s, 2) + " s, " + fmt_fixed(100 * r.last_moving_share, 1) +
                          " % of the free stones faster than " + fmt_fixed(ro.settled_speed, 2) + " m/s" +
                          (ro.freeze_depth > 0 ? "; " + std::to_string(sys->frozen_count()) + " buried stones frozen" : ""));
    };
    // Everything rained moves again once the rain is over.
    struct Thaw {
      DemSystem& s;
      ~Thaw() {
        for (int b = 0; b < s.body_count(); ++b)
          if (s.body_frozen(b)) s.set_body_frozen(b, false);
      }
    } thaw{*sys};
    int total_layers = 0, total_placed = 0;
    for (int round = 0;; ++round) {
      // A round rains the unused draws in order (the pending ones of a resumed round).
      std::vector<std::size_t> draw_of;
      std::uint64_t rng_state = o.seed * 1000003ULL + static_cast<std::uint64_t>(sys->body_count());
      HeapRainReport so_far;
      std::size_t round_items = 0;
      int round_placed = 0;
      if (round == 0 && !resume.is_null()) {
        round = resume.at("round");
        draw_of = resume.at("pending").get<std::vector<std::size_t>>();
        rng_state = resume.at("rng");
        so_far.layers = resume.at("layers");
        so_far.placed = resume.at("placed");
        round_items = resume.at("round_items");
        round_placed = resume.at("round_placed");
        total_layers = resume.at("total_layers");
        total_placed = resume.at("total_placed");
      } else {
        for (std::size_t k = 0; k < shapes.size(); ++k)
          if (!used[k]) draw_of.push_back(k);
        round_items = draw_of.size();
      }
      std::vector<dem::PackItem> items;
      for (std::size_t k : draw_of) items.push_back({&shapes[k], 0.0, kBallast});
      HeapRain hr(*sys, items, ro, rng_state, so_far);
      std::size_t seen = 0;
      for (;;) {
        const auto steps0 = sys->step_count();
        const double sim0 = hr.report().simulated_s;
        const int layers_before = hr.report().layers;
        const bool more = hr.layer();
        sphere_steps += static_cast<double>(sys->step_count() - steps0) * sys->sphere_count();
        simulated += hr.report().simulated_s - sim0;
        const auto& placed = hr.report().placed_items;
        for (; seen < placed.size(); ++seen) {
          body_draw.push_back(static_cast<int>(draw_of[placed[seen]]));
          used[draw_of[placed[seen]]] = 1;
          ++round_placed, ++total_placed;
        }
        if (hr.report().layers > layers_before) ++total_layers;
        if (!more) break;
        if (save_point) {
          json pending = json::array();
          for (std::size_t k : hr.pending()) pending.push_back(draw_of[k]);
          save_point({{"round", round}, {"pending", pending}, {"rng", hr.rng_state()}, {"layers", hr.report().layers},
                      {"placed", hr.report().placed}, {"round_items", round_items}, {"round_placed", round_placed},
                      {"total_layers", total_layers}, {"total_placed", total_placed}});
        }
      }
      if (hr.report().finished) return;
      if (static_cast<std::size_t>(round_placed) < round_items || round >= 20)
        throw std::runtime_error("bed: the " + phase + " admits no more stones but is not full (" + std::to_string(total_placed) +
                                 " placed in " + std::to_string(total_layers) + " layers; " + fill_state + ")");
      more_stones();  // the draw ran out: draw more of the same curve
    }
  }
  void more_stones() {
    ++draw_rounds;
    auto more = sample_gradation(o.curve, tp->sizes, supply_volume, supply_rng).stones;
    for (std::size_t i = more.size(); i > 1; --i) std::swap(more[i - 1], more[static_cast<std::size_t>(supply_rng.uniform() * i) % i]);
    for (const auto& d : more) {
      draws.push_back(d);
      shapes.push_back(scaled(tp->filled[static_cast<std::size_t>(d.template_index)].shape, d.scale));
      used.push_back(0);
    }
  }
  // What the build carries, for a resume point (the DEM state goes to the checkpoint).
  json state() const {
    std::string u(used.size(), '0');
    for (std::size_t k = 0; k < used.size(); ++k) u[k] = used[k] ? '1' : '0';
    return {{"body_draw", body_draw}, {"used", u}, {"draw_rounds", draw_rounds}, {"supply_rng", supply_rng.state()},
            {"sphere_steps", sphere_steps}, {"simulated", simulated}, {"fill_state", fill_state}, {"sleepers", sleepers_json(sleepers)}};
  }
  // Back to a saved state: the draws replayed from the seed, the system rebuilt with its walls
  // (the profile walls until the trim) and sleeper meshes, then the checkpoint read into it.
  void restore(const json& st, const std::string& checkpoint, bool profile) {
    const json& b = st.at("build");
    while (draw_rounds < b.at("draw_rounds").get<int>()) more_stones();
    if (supply_rng.state() != b.at("supply_rng").get<std::uint64_t>() || b.at("used").get<std::string>().size() != used.size())
      throw std::runtime_error("bed: the resume state does not match the stones these options draw");
    const std::string u = b.at("used");
    for (std::size_t k = 0; k < used.size(); ++k) used[k] = u[k] == '1';
    body_draw = b.at("body_draw").get<std::vector<int>>();
    sphere_steps = b.at("sphere_steps");
    simulated = b.at("simulated");
    fill_state = b.at("fill_state");
    sleepers = sleepers_from_json(b.at("sleepers"));
    sys = std::make_unique<DemSystem>(mt, set);
    add_walls(*sys, g, profile);
    if (!sleepers.empty()) {
      std::vector<double> z0;
      for (const auto& s : sleepers) z0.push_back(s.z0);
      const auto ids = add_sleepers(*sys, g, z0);
      for (std::size_t k = 0; k < ids.size(); ++k) sleepers[k].mesh = ids[k];
    }
    sys->read_checkpoint(checkpoint);
    if (static_cast<std::size_t>(sys->body_count()) != body_draw.size())
      throw std::runtime_error("bed: the resume checkpoint holds " + std::to_string(sys->body_count()) + " stones, its state " +
                               std::to_string(body_draw.size()));
  }
  Heightmap heightmap() const {
    Heightmap hm(Eigen::Vector2d(0.0, g.ylo), Eigen::Vector2d(g.length, g.yhi), cell, g.preset.periodic, 0.0);
    hm.add_system(*sys);
    return hm;
  }
  std::vector<double> factors() const {  // per creation id
    std::vector<double> f;
    for (int d : body_draw) f.push_back(template_factor[static_cast<std::size_t>(draws[static_cast<std::size_t>(d)].template_index)]);
    return f;
  }
  double kinetic_per_body() const {
    double e = 0;
    for (int b = 0; b < sys->body_count(); ++b) e += 0.5 * sys->body_mass(b) * sys->body_velocity(b).squaredNorm();
    return e / std::max(1, sys->body_count());
  }
};

}  // namespace

namespace {

AxisBox box_from_json(const json& j) {
  AxisBox b;
  b.lo = Vec3(j.at("lo").at(0), j.at("lo").at(1), j.at("lo").at(2));
  b.hi = Vec3(j.at("hi").at(0), j.at("hi").at(1), j.at("hi").at(2));
  return b;
}

VoidRatio void_ratio_from_json(const json& j) {
  VoidRatio v;
  v.box = box_from_json(j.at("control_volume_m"));
  v.cell = j.at("sampling_cell_m");
  v.solid_spheres = j.at("solid_spheres_m3");
  v.solid_stones = j.at("solid_stones_m3");
  v.void_ratio_spheres = j.at("void_ratio_spheres");
  v.void_ratio_stones = j.at("void_ratio_stones");
  return v;
}

BedReport report_from_json(const json& j) {
  BedReport r;
  r.preset = j.at("preset");
  r.stones = j.at("stones");
  r.spheres = j.at("spheres");
  r.rained_stones = j.at("rained_stones");
  r.levelled_out = j.at("levelled_out");
  r.trimmed_out = j.at("trimmed_out");
  for (double x : j.at("achieved_passing_percent")) r.achieved_passing.push_back(x / 100);
  r.max_gradation_deviation = j.at("max_gradation_deviation_pp").get<double>() / 100;
  r.time_step = j.at("time_step_s");
  r.simulated_s = j.at("simulated_s");
  r.wall_s = j.at("wall_s");
  r.sphere_steps = j.at("sphere_steps");
  r.before_compaction = void_ratio_from_json(j.at("before_compaction"));
  r.after_compaction = void_ratio_from_json(j.at("after_compaction"));
  for (double x : j.at("cycle_settlement_mm")) r.cycle_settlement.push_back(x / 1e3);
  r.preload_cycles = j.at("preload_cycles");
  r.preload_start_bottom = j.at("preload_start_bottom_m");
  r.sleeper_settlement = j.at("sleeper_settlement_mm").get<double>() / 1e3;
  r.sleeper_contacts = j.at("sleeper_contacts");
  r.stiffening = j.value("stiffening", json::array());
  r.phases = j.value("phases", json::array());
  r.builds = j.value("builds", json::array());
  return r;
}

}  // namespace

namespace {
// Resume points of the preload: `save` after the ramp and each cycle, `resume` the last one.
struct CompactionJournal {
  json resume;
  std::function<void(const json&)> save;
};
void compact(Bed& bed, const CompactionOptions& c,
             const std::function<void(const std::string&, double, const std::string&)>& on_progress, const CompactionJournal& cj);
}  // namespace

Bed build_bed(const BedBuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.section.validate();
  if (o.spheres_per_stone < 1 || o.spheres_per_stone > 100) throw std::invalid_argument("bed.spheres_per_stone: must be 1–100");
  if (!(o.min_sphere_fraction >= 0.02 && o.min_sphere_fraction <= 0.5)) throw std::invalid_argument("bed.min_sphere_fraction: must be 0.02–0.5");
  if (!(o.compaction.cycles >= 0 && o.compaction.cycles <= 1000)) throw std::invalid_argument("bed.compaction.cycles: must be 0–1000");
  if (!(o.compaction.frequency > 0 && o.compaction.frequency <= 50)) throw std::invalid_argument("bed.compaction.frequency_Hz: must be in (0, 50]");
  if (!(o.compaction.min_force >= 0 && o.compaction.max_force >= o.compaction.min_force && o.compaction.max_force < 1e6))
    throw std::invalid_argument("bed.compaction: need 0 ≤ min_force_kN ≤ max_force_kN < 1000");
  if (!(o.freeze_depth >= 0 && o.freeze_depth <= 10)) throw std::invalid_argument("bed.freeze_depth_m: must be 0–10 (0: never freeze)");
  if (!(o.sleeper_mass > 0 && o.sleeper_mass < 1e4)) throw std::invalid_argument("bed.sleeper_mass_kg: must be in (0, 10000)");
  if (!(o.layer_height > 0.01 && o.layer_height < 1.0)) throw std::invalid_argument("bed.layer_height_m: must be 0.01–1");
  if (!(o.layer_settle_s > 0 && o.layer_settle_s < 5) || !(o.settle_s > 0 && o.settle_s < 10))
    throw std::invalid_argument("bed.layer_settle_s / settle_s: must be positive (below 5 s and 10 s)");
  if (o.deposit_modulus != 0 && !(o.deposit_modulus >= 1e6 && o.deposit_modulus < o.ballast.youngs_modulus))
    throw std::invalid_argument("bed.deposit_youngs_modulus_Pa: must be 0 (the stones' own) or from 1e6 Pa to below the stones' " +
                                fmt_fixed(o.ballast.youngs_modulus, 0) + " Pa");
  // Deposited soft: the rain, the cribs and the settling run with these options' stones.
  const bool soft = o.deposit_modulus > 0;
  BedBuildOptions od = o;
  if (soft) od.ballast.youngs_modulus = o.deposit_modulus;

  Build b(od, make_geometry(bed_preset(o.preset), o.section), bed_materials(od));
  const Geometry& g = b.g;
  const double width_share = g.preset.half_width ? 0.5 : 1.0;

  // Stones: templates, then a gradation sample for the bulk at a loose void ratio (0.6) with a
  // 25 % margin, in random order; raining stops when the profile is full, the rest is unused.
  b.progress("templates", std::to_string(o.spheres_per_stone) + " spheres per stone");
  const Templates tp = make_templates(o);
  for (const auto& f : tp.filled) b.template_factor.push_back(f.report.mesh_volume / f.report.union_volume);
  const double bulk = o.section.area(g.B) * width_share * g.length;
  b.tp = &tp;
  b.supply_rng.set_state(o.seed);
  b.supply_volume = bulk / 1.5;
  b.more_stones();
  b.supply_volume = 0.2 * bulk;  // later draws, when the first runs out
  const auto& draws = b.draws;
  double rmin = 1e300, dmax = 0, dsum = 0;
  // Bounds from the curve, so that later draws never hold a smaller sphere than the step allows.
  for (std::size_t t = 0; t < tp.filled.size(); ++t)
    rmin = std::min(rmin, tp.filled[t].shape.min_radius * o.curve.sizes.front() / tp.sizes[t].sieve_size);
  dmax = o.curve.sizes.back();
  for (const auto& d : draws) dsum += d.sieve_size;
  const double dmean = dsum / static_cast<double>(draws.size());
  b.cell = std::clamp(0.25 * dmean, 0.003, 0.02);
  b.set = bed_settings(od, rmin);
  Bed bed;
  bed.options = o;
  bed.options.on_progress = nullptr;
  bed.options.should_stop = nullptr;
  bed.options.resume_dir.clear();
  bed.options.inspect_only = false;
  bed.report.time_step = b.set.dt;
  b.g.wall_offset = 2.0 * dmax;
  b.g.yhi = b.g.B + b.g.wall_offset;
  if (!g.preset.half_width) b.g.ylo = -b.g.yhi;
  const AxisBox cv = control_volume(g.preset, o.section, dmax);

  // Resume points: 0 raining under the sleepers, 1 sleepers placed (raining cribs), 2 trimmed,
  // 3 settled with the sleepers held, 4 settled free and measured (then the preload's cycles;
  // deposited soft: the ramp to the stones' modulus follows), 5 a soft deposition ramped to the
  // stones' modulus (then the preload's cycles at it).
  dem::ResumeJournal journal(o.resume_dir, "bedtwin-bed-resume", to_json(bed.options), "bed options");
  const json resumed = journal.load();
  int stage = 0;
  double wall_before = 0;
  if (resumed.is_null()) {
    b.sys = std::make_unique<DemSystem>(b.mt, b.set);
    add_walls(*b.sys, g, true);
  } else {
    stage = resumed.at("stage");
    if (stage >= 5) {  // stiffened to the stones' modulus: their materials and step
      b.mt = bed_materials(o);
      b.set.dt = report_from_state(resumed.at("report")).time_step;
    }
    b.restore(resumed, journal.checkpoint(resumed), stage < 2);
    bed.report = report_from_state(resumed.at("report"));
    wall_before = bed.report.wall_s;
    b.progress("resumed", resumed.value("detail", std::string("stage ") + std::to_string(stage)));
  }
  if (o.inspect_only) {
    if (resumed.is_null()) throw std::runtime_error("bed: no resume point in '" + o.resume_dir + "' to inspect");
    bed.sleepers = b.sleepers;
    bed.sys = std::move(b.sys);
    bed.report.stones = bed.sys->body_count();
    bed.report.spheres = bed.sys->sphere_count();
    bed.report.simulated_s = b.simulated;
    return bed;
  }
  auto save = [&](int at, const std::string& detail, const json& extra) {
    bed.report.wall_s = wall_before + seconds_since(t0);
    json st{{"stage", at}, {"detail", detail}, {"simulated_s", b.simulated}, {"build", b.state()}, {"report", report_state(bed.report)}};
    for (const auto& [k, v] : extra.items()) st[k] = v;
    journal.save(std::move(st), *b.sys);
  };
  // The saved rain state continues the rain it was saved in, no other.
  const int resumed_stage = stage;
  auto rain_resume = [&](int at) {
    return !resumed.is_null() && resumed_stage == at && resumed.contains("rain") ? resumed["rain"] : json();
  };
  const double sb = o.section.sleeper_bottom();
  auto mark = [&](const std::string& phase) {
    bed.report.wall_s = wall_before + seconds_since(t0);
    bed.report.mark_phase(phase, b.simulated);
  };

  if (stage == 0) {
    // 1. The layer under the sleepers, rained over the whole footprint inside the profile until
    //    the median column over the sleepers stands half a mean stone above their bottom.
    b.rain("under-sleeper layer", [&](const Vec3& c, double r) { return g.inside_profile(c, r); },
           [&](const DemSystem&) {
             const double q = b.heightmap().quantile(0.5, [&](double x, double y) { return g.over_sleeper(x, y); });
             b.fill_state = "median column over the sleepers " + std::to_string(1e3 * q) + " mm, " + std::to_string(1e3 * (sb + 0.5 * dmean)) + " mm needed";
             return q >= sb + 0.5 * dmean;
           },
           rain_resume(0), [&](const json& rs) { save(0, "under-sleeper layer, " + std::to_string(rs.at("total_layers").get<int>()) + " layers", {{"rain", rs}}); });
    // 2. Levelled: stones that reach above the sleeper bottom where a sleeper will sit go.
    std::vector<char> reaches(static_cast<std::size_t>(b.sys->body_count()), 0);
    for (int s = 0; s < b.sys->sphere_count(); ++s) {
      const Vec3 x = b.sys->sphere_position(s);
      const double r = b.sys->sphere_radius(s);
      if (x.z() + r > sb && g.over_sleeper(x.x(), x.y(), r)) reaches[static_cast<std::size_t>(b.sys->sphere_body(s))] = 1;
    }
    const int under_layer = b.sys->body_count();
    bed.report.levelled_out = static_cast<double>(std::count(reaches.begin(), reaches.end(), 1));
    b.progress("under-sleeper layer", std::to_string(under_layer) + " stones rained");
    b.rebuild([&](int body) { return !reaches[static_cast<std::size_t>(body)]; }, true);
    const auto ids = add_sleepers(*b.sys, g, {});
    for (std::size_t k = 0; k < ids.size(); ++k) b.sleepers.push_back({ids[k], g.sleeper_x[k], o.sleeper_mass * width_share, sb, 0.0});
    b.progress("levelled", std::to_string(static_cast<int>(bed.report.levelled_out)) + " stones removed above the sleeper bottom");
    mark("under-sleeper layer, levelled");
    stage = 1;
    save(1, "levelled, sleepers placed", {});
  }
  if (stage == 1) {
    // 3. Cribs and shoulders, around the fixed sleepers, until the median column outside the
    //    sleepers reaches the profile.
    const double clearance = 0.002;
    auto full = [&](const DemSystem&) {
      const Heightmap hm = b.heightmap();
      int in = 0, up = 0;
      for (int j = 0; j < hm.ny(); ++j)
        for (int i = 0; i < hm.nx(); ++i) {
          const auto c = hm.cell_centre(i, j);
          if (g.over_sleeper(c.x(), c.y(), b.cell) || std::abs(c.y()) > g.B - dmean) continue;
          ++in;
          if (hm.at(i, j) >= o.section.surface(c.y())) ++up;
        }
      b.fill_state = "the heap reaches the profile over " + std::to_string(in ? 100 * up / in : 100) + " % of the columns (50 % needed)";
      return in == 0 || up >= 0.5 * in;
    };
    b.rain("cribs and shoulders",
           [&](const Vec3& c, double r) { return g.inside_profile(c, r) && g.clearance_to_sleepers(c) > r + clearance; }, full,
           rain_resume(1), [&](const json& rs) { save(1, "cribs and shoulders, " + std::to_string(rs.at("total_layers").get<int>()) + " layers", {{"rain", rs}}); });
    // 4. Trimmed to the profile (stones whose centroid lies above the surface), the temporary
    //    profile walls removed.
    const int before_trim = b.sys->body_count();
    bed.report.rained_stones = before_trim + bed.report.levelled_out;
    b.rebuild([&](int body) { const Vec3& x = b.sys->body_position(body); return x.z() <= o.section.surface(x.y()); }, false);
    bed.report.trimmed_out = before_trim - b.sys->body_count();
    b.progress("trimmed", std::to_string(static_cast<int>(bed.report.trimmed_out)) + " stones above the profile removed");
    mark("cribs and shoulders, trimmed");
    stage = 2;
    save(2, "trimmed", {});
  }
  const double dt = b.set.dt;
  if (stage == 2) {  // settled with the sleepers held, then under their own weight
    b.run(static_cast<std::int64_t>(0.5 * o.settle_s / dt));
    stage = 3;
    save(3, "settled with the sleepers held", {});
  }
  if (stage == 3) {
    b.run(static_cast<std::int64_t>(o.settle_s / dt), true);
    b.progress("settled", "kinetic energy " + std::to_string(b.kinetic_per_body()) + " J per stone");
    bed.report.before_compaction = void_ratio_in_box(*b.sys, cv, std::clamp(0.05 * dmean, 0.0015, 0.004), b.factors());
    bed.report.preload_start_bottom = b.sleepers.empty() ? 0.0 : b.sleeper_bottom(b.sleepers[g.sleeper_x.size() / 2]);
    // What the bed holds.
    std::vector<StoneDraw> in_bed;
    for (int d : b.body_draw) in_bed.push_back(draws[static_cast<std::size_t>(d)]);
    bed.report.achieved_passing = sieve_analysis(o.curve, in_bed);
    for (std::size_t k = 0; k < o.curve.sizes.size(); ++k)
      bed.report.max_gradation_deviation = std::max(bed.report.max_gradation_deviation, std::abs(bed.report.achieved_passing[k] - o.curve.passing[k]));
    bed.report.preset = g.preset.name;
    bed.report.stones = b.sys->body_count();
    bed.report.spheres = b.sys->sphere_count();
    bed.report.simulated_s = b.simulated;
    bed.report.sphere_steps = b.sphere_steps;
    bed.report.after_compaction = bed.report.before_compaction;
    mark("settled");
    stage = 4;
    save(4, "settled, void ratio measured", {});
  }
  bed.preset = g.preset;
  bed.control_volume = cv;
  for (int d : b.body_draw) {
    bed.stone_template.push_back(draws[static_cast<std::size_t>(d)].template_index);
    bed.stone_scale.push_back(draws[static_cast<std::size_t>(d)].scale);
  }
  bed.stone_factor = b.factors();
  bed.sleepers = b.sleepers;
  bed.sys = std::move(b.sys);
  bed.report.sleeper_contacts = sleeper_contacts(bed);
  const json build_state = b.state();
  auto journal_save = [&](int at, const std::string& detail, double simulated, json extra) {
    BedReport r = bed.report;  // as it stands, with the wall time so far (the report itself keeps its own count)
    r.wall_s = wall_before + seconds_since(t0);
    json st{{"stage", at}, {"detail", detail}, {"simulated_s", simulated}, {"build", build_state}, {"report", report_state(r)}};
    st["build"]["sleepers"] = sleepers_json(bed.sleepers);
    for (auto& [k, v] : extra.items()) st[k] = std::move(v);
    journal.save(std::move(st), *bed.sys);
  };
  if (soft && stage == 4) {
    // Deposited soft: the stones ramped to their own modulus with the sleepers free; the void
    // ratio before compaction is the one at that modulus (the soft one is in the record).
    bed.options.ballast.youngs_modulus = o.deposit_modulus;
    bed.options.should_stop = o.should_stop;
    StiffenOptions so;
    so.youngs_modulus = o.ballast.youngs_modulus;
    stiffen_bed(bed, so, o.on_progress);
    bed.options.should_stop = nullptr;
    bed.report.before_compaction = bed.report.after_compaction;
    // The preload's settlement counts from the sleeper where the ramp left it (it rose).
    bed.report.preload_start_bottom = mesh_bottom(*bed.sys, bed.sleepers[g.sleeper_x.size() / 2].mesh);
    stage = 5;
    if (journal.active()) journal_save(5, "stiffened to the stones' modulus", bed.report.simulated_s, json::object());
  }
  // 5. Compaction preload on the built bed (the same step as `bedtwin bed compact` on a saved
  //    one), with a resume point after the ramp and every cycle.
  CompactionJournal cj;
  cj.resume = !resumed.is_null() && resumed.contains("compaction") ? resumed["compaction"] : json();
  if (journal.active())
    cj.save = [&](const json& c) {
      journal_save(soft ? 5 : 4, "compaction, " + std::to_string(bed.report.cycle_settlement.size()) + " cycles",
                   bed.report.simulated_s + c.at("steps_run").get<double>() * bed.sys->settings().dt, {{"compaction", c}});
    };
  bed.options.should_stop = o.should_stop;
  compact(bed, o.compaction, o.on_progress, cj);
  bed.options.should_stop = nullptr;
  bed.report.wall_s = wall_before + seconds_since(t0);
  bed.report.note_builds(journal.builds_of_run());
  return bed;  // the resume points stay until the caller has saved the bed
}


void run_bed(Bed& bed, std::int64_t steps, const SleeperLoad& load) {
  run_with_sleepers(*bed.sys, bed.sleepers, steps, load);
}

double sleeper_contacts(const Bed& bed) {
  if (bed.sleepers.empty()) return 0.0;
  return static_cast<double>(bed.sys->mesh_loads(bed.sleepers[bed.sleepers.size() / 2].mesh).size());
}

void compact_bed(Bed& bed, const CompactionOptions& c,
                 const std::function<void(const std::string&, double, const std::string&)>& on_progress, const std::string& resume_dir,
                 const json& identity) {
  dem::ResumeJournal journal(resume_dir, "bedtwin-bed-compaction-resume", identity, "bed or preload");
  const json st = journal.load();
  CompactionJournal cj;
  if (!st.is_null()) {
    bed.sys->read_checkpoint(journal.checkpoint(st));
    const auto sl = sleepers_from_json(st.at("sleepers"));
    if (sl.size() != bed.sleepers.size()) throw std::runtime_error("bed: the compaction's resume state has another number of sleepers");
    for (std::size_t k = 0; k < sl.size(); ++k) bed.sleepers[k].velocity = sl[k].velocity;
    bed.report = report_from_state(st.at("report"));
    cj.resume = st.at("compaction");
    if (on_progress) on_progress("resumed", bed.sys->time(), st.value("detail", std::string()));
  }
  if (journal.active())
    cj.save = [&](const json& cs) {
      journal.save({{"stage", "compaction"},
                    {"detail", "compaction, " + std::to_string(bed.report.cycle_settlement.size()) + " cycles in all"},
                    {"simulated_s", bed.report.simulated_s + cs.at("steps_run").get<double>() * bed.sys->settings().dt},
                    {"sleepers", sleepers_json(bed.sleepers)},
                    {"report", report_state(bed.report)},
                    {"compaction", cs}},
                   *bed.sys);
    };
  compact(bed, c, on_progress, cj);
  bed.report.note_builds(journal.builds_of_run());
}

namespace {

void compact(Bed& bed, const CompactionOptions& c,
             const std::function<void(const std::string&, double, const std::string&)>& on_progress, const CompactionJournal& cj) {
  if (!(c.cycles >= 0 && c.cycles <= 1000)) throw std::invalid_argument("bed.compaction.cycles: must be 0–1000");
  if (!(c.frequency > 0 && c.frequency <= 50)) throw std::invalid_argument("bed.compaction.frequency_Hz: must be in (0, 50]");
  if (!(c.min_force >= 0 && c.max_force >= c.min_force && c.max_force < 1e6))
    throw std::invalid_argument("bed.compaction: need 0 ≤ min_force_kN ≤ max_force_kN < 1000");
  if (c.cycles <= 0 || bed.sleepers.empty()) return;
  const auto t0 = std::chrono::steady_clock::now();
  bed.report.itemise_earlier();
  const double wall0 = bed.report.wall_s;
  DemSystem& sys = *bed.sys;
  const double dt = sys.settings().dt;
  const double share = bed.preset.half_width ? 0.5 : 1.0;
  const int mid = static_cast<int>(bed.sleepers.size() / 2);
  // Per sleeper F(t) = Fmin + (Fmax − Fmin)(1 − cos 2πft)/2 after a 0.1 s ramp to Fmin (the
  // half-width model carries half); a continued compaction ramps again.
  double t_start = sys.time();
  const double ramp = 0.1;
  double steps_run = 0;
  int done = -1;  // cycles of this call done (−1: not even the ramp)
  if (!cj.resume.is_null()) {
    t_start = cj.resume.at("t_start");
    steps_run = cj.resume.at("steps_run");
    done = cj.resume.at("cycles_done");
  }
  auto load = [&](double t, int) {
    const double tau = t - t_start;
    if (tau < ramp) return share * c.min_force * tau / ramp;
    return share * (c.min_force + (c.max_force - c.min_force) * 0.5 * (1.0 - std::cos(2.0 * kPi * c.frequency * (tau - ramp))));
  };
  auto go = [&](std::int64_t n, bool loaded) {
    run_with_sleepers(sys, bed.sleepers, n, loaded ? SleeperLoad(load) : SleeperLoad(), bed.options.should_stop);
    steps_run += static_cast<double>(n);
  };
  auto save = [&] {
    if (cj.save) cj.save({{"t_start", t_start}, {"steps_run", steps_run}, {"cycles_done", done}});
  };
  if (done < 0) {
    go(static_cast<std::int64_t>(ramp / dt), true);
    done = 0;
    save();
  }
  const auto per_cycle = static_cast<std::int64_t>(std::llround(1.0 / c.frequency / dt));
  const int whole = static_cast<int>(std::ceil(c.cycles));
  for (int k = done; k < whole; ++k) {
    go(k + 1 <= c.cycles ? per_cycle : static_cast<std::int64_t>((c.cycles - k) * per_cycle), true);
    bed.report.cycle_settlement.push_back(bed.report.preload_start_bottom - mesh_bottom(sys, bed.sleepers[mid].mesh));
    if (on_progress)
      on_progress("compaction", sys.time(),
                  "cycle " + std::to_string(bed.report.cycle_settlement.size()) + " (" + std::to_string(k + 1) + " of " + std::to_string(whole) +
                      " now), settlement " + std::to_string(1e3 * bed.report.cycle_settlement.back()) + " mm");
    done = k + 1;
    if (done < whole) save();
  }
  // Unloaded, the bed comes to rest under the sleepers' weight.
  go(static_cast<std::int64_t>(bed.options.settle_s / dt), false);
  bed.report.preload_cycles += c.cycles;
  bed.report.sleeper_settlement = bed.report.preload_start_bottom - mesh_bottom(sys, bed.sleepers[mid].mesh);
  bed.report.after_compaction = void_ratio_in_box(sys, bed.control_volume, bed.report.before_compaction.cell, bed.stone_factor);
  bed.report.sleeper_contacts = sleeper_contacts(bed);
  bed.report.simulated_s += steps_run * dt;
  bed.report.sphere_steps += steps_run * sys.sphere_count();
  bed.report.wall_s = wall0 + seconds_since(t0);
  bed.report.mark_phase("compaction, " + fmt_number(c.cycles) + " cycles", bed.report.simulated_s);
}

}  // namespace

void stiffen_bed(Bed& bed, const StiffenOptions& s,
                 const std::function<void(const std::string&, double, const std::string&)>& on_progress) {
  if (!(s.youngs_modulus >= 1e6 && s.youngs_modulus <= 1e12)) throw std::invalid_argument("stiffen: youngs_modulus must be in [1e6, 1e12] Pa");
  if (!(s.ramp_s > 0 && s.ramp_s <= 2)) throw std::invalid_argument("stiffen: ramp_s must be in (0, 2] s");
  if (!(s.stages >= 1 && s.stages <= 1000)) throw std::invalid_argument("stiffen: stages must be 1–1000");
  if (!(s.settle_s >= 0 && s.settle_s <= 5)) throw std::invalid_argument("stiffen: settle_s must be in [0, 5] s");
  const double E0 = bed.options.ballast.youngs_modulus, E1 = s.youngs_modulus;
  if (std::abs(E1 / E0 - 1.0) < 1e-12) throw std::invalid_argument("stiffen: the stones already have " + fmt_fixed(E0 / 1e9, 3) + " GPa");
  if (bed.sleepers.empty()) throw std::invalid_argument("stiffen: the bed has no sleepers");
  const auto t0 = std::chrono::steady_clock::now();
  bed.report.itemise_earlier();
  DemSystem& sys = *bed.sys;
  const int mid = static_cast<int>(bed.sleepers.size() / 2);
  const double dt0 = sys.settings().dt, dt1 = dt0 * std::sqrt(E0 / E1), dt_ramp = std::min(dt0, dt1);
  if (s.ramp_s / s.stages < 10 * dt_ramp)
    throw std::invalid_argument("stiffen: " + std::to_string(s.stages) + " stages over " + fmt_fixed(s.ramp_s, 4) + " s are under 10 steps of " +
                                fmt_fixed(dt_ramp * 1e6, 3) + " µs each; fewer stages or a longer ramp");
  const double bottom0 = mesh_bottom(sys, bed.sleepers[mid].mesh), sim0 = sys.time();
  const VoidRatio before = void_ratio_in_box(sys, bed.control_volume, bed.report.before_compaction.cell, bed.stone_factor);
  BedBuildOptions o = bed.options;
  double steps = 0;
  auto go = [&](double seconds) {
    const auto n = static_cast<std::int64_t>(std::llround(seconds / sys.settings().dt));
    run_with_sleepers(sys, bed.sleepers, n, {}, bed.options.should_stop);
    steps += static_cast<double>(n);
  };
  for (int k = 1; k <= s.stages; ++k) {
    o.ballast.youngs_modulus = E0 * std::pow(E1 / E0, static_cast<double>(k) / s.stages);
    sys.set_materials(bed_materials(o), dt_ramp);
    go(s.ramp_s / s.stages);
    if (on_progress)
      on_progress("stiffen", sys.time(), "stage " + std::to_string(k) + " of " + std::to_string(s.stages) + ": " +
                                             fmt_fixed(o.ballast.youngs_modulus / 1e9, 3) + " GPa, sleeper " +
                                             fmt_fixed(1e3 * (mesh_bottom(sys, bed.sleepers[mid].mesh) - bottom0), 3) + " mm");
  }
  o.ballast.youngs_modulus = E1;
  sys.set_materials(bed_materials(o), dt1);
  go(s.settle_s);
  double kinetic = 0;
  for (int b = 0; b < sys.body_count(); ++b) kinetic += 0.5 * sys.body_mass(b) * sys.body_velocity(b).squaredNorm();
  kinetic /= std::max(1, sys.body_count());
  bed.options.ballast.youngs_modulus = E1;
  BedReport& r = bed.report;
  r.time_step = dt1;
  r.after_compaction = void_ratio_in_box(sys, bed.control_volume, r.before_compaction.cell, bed.stone_factor);
  r.sleeper_contacts = sleeper_contacts(bed);
  r.simulated_s += sys.time() - sim0;
  r.sphere_steps += steps * sys.sphere_count();
  const double wall = seconds_since(t0);
  r.wall_s += wall;
  r.stiffening.push_back({{"from_Pa", E0},
                          {"to_Pa", E1},
                          {"ramp_s", s.ramp_s},
                          {"stages", s.stages},
                          {"settle_s", s.settle_s},
                          {"time_step_s", {dt0, dt1}},
                          {"sleeper_rise_mm", 1e3 * (mesh_bottom(sys, bed.sleepers[mid].mesh) - bottom0)},
                          {"void_ratio_spheres", {before.void_ratio_spheres, r.after_compaction.void_ratio_spheres}},
                          {"void_ratio_stones", {before.void_ratio_stones, r.after_compaction.void_ratio_stones}},
                          {"kinetic_J_per_stone", kinetic},
                          {"wall_s", wall}});
  r.mark_phase("stiffened to " + fmt_fixed(E1 / 1e9, 3) + " GPa", r.simulated_s);
  r.note_builds({dem::build_id()});
  if (on_progress) on_progress("stiffened", sys.time(), "kinetic energy " + fmt_fixed(kinetic, 9) + " J per stone");
}

namespace {

json vec_json(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

json section_json(const CrossSection& x) {
  return {{"depth_below_sleeper_m", x.depth_below_sleeper}, {"top_width_m", x.top_width}, {"side_slope", x.side_slope},
          {"shoulder_height_m", x.shoulder_height},         {"sleeper_length_m", x.sleeper_length},
          {"sleeper_width_m", x.sleeper_width},             {"sleeper_height_m", x.sleeper_height},
          {"spacing_m", x.spacing}};
}

json curve_json(const SieveCurve& c) {
  json j{{"name", c.name}, {"sieves_mm", json::array()}, {"passing_percent", json::array()}};
  for (std::size_t k = 0; k < c.sizes.size(); ++k) {
    j["sieves_mm"].push_back(c.sizes[k] * 1e3);
    j["passing_percent"].push_back(c.passing[k] * 1e2);
  }
  if (!c.lower.empty()) {
    j["lower_percent"] = json::array();
    j["upper_percent"] = json::array();
    for (std::size_t k = 0; k < c.lower.size(); ++k) {
      j["lower_percent"].push_back(c.lower[k] * 1e2);
      j["upper_percent"].push_back(c.upper[k] * 1e2);
    }
  }
  return j;
}

// Reads the numbers of `j` into the named fields (times their factor); other keys are errors
// unless `nested` handles them.
void read_numbers(const json& j, const std::string& where, const std::vector<std::tuple<const char*, double*, double>>& fields,
                  const std::function<bool(const std::string&, const json&)>& nested = {}) {
  if (!j.is_object()) throw std::invalid_argument(where + ": expected an object");
  for (const auto& [k, v] : j.items()) {
    if (nested && nested(k, v)) continue;
    const auto it = std::find_if(fields.begin(), fields.end(), [&](const auto& f) { return k == std::get<0>(f); });
    if (it == fields.end()) throw std::invalid_argument(where + "." + k + ": unknown key");
    if (!v.is_number() || !std::isfinite(v.get<double>())) throw std::invalid_argument(where + "." + k + ": expected a finite number");
    *std::get<1>(*it) = v.get<double>() * std::get<2>(*it);
  }
}

}  // namespace

json to_json(const BedBuildOptions& o) {
  json j{{"preset", o.preset},
          {"section", section_json(o.section)},
          {"curve", curve_json(o.curve)},
          {"ballast", to_json(o.ballast)},
          {"spheres_per_stone", o.spheres_per_stone},
          {"min_sphere_fraction", o.min_sphere_fraction},
          {"sleeper_friction", o.sleeper_friction},
          {"sleeper_restitution", o.sleeper_restitution},
          {"base_friction", o.base_friction},
          {"base_restitution", o.base_restitution},
          {"sleeper_mass_kg", o.sleeper_mass},
          {"layer_height_m", o.layer_height},
          {"layer_settle_s", o.layer_settle_s},
          {"freeze_depth_m", o.freeze_depth},
          {"settle_s", o.settle_s},
          {"compaction",
           {{"cycles", o.compaction.cycles},
            {"frequency_Hz", o.compaction.frequency},
            {"min_force_kN", o.compaction.min_force * 1e-3},
            {"max_force_kN", o.compaction.max_force * 1e-3}}},
          {"seed", o.seed}};
  if (o.deposit_modulus > 0) j["deposit_youngs_modulus_Pa"] = o.deposit_modulus;
  return j;
}

BedBuildOptions bed_build_options_from_json(const json& j, const std::string& where) {
  BedBuildOptions o;
  double spheres = o.spheres_per_stone, seed = static_cast<double>(o.seed);
  read_numbers(j, where,
               {{"spheres_per_stone", &spheres, 1.0},
                {"min_sphere_fraction", &o.min_sphere_fraction, 1.0},
                {"sleeper_friction", &o.sleeper_friction, 1.0},
                {"sleeper_restitution", &o.sleeper_restitution, 1.0},
                {"base_friction", &o.base_friction, 1.0},
                {"base_restitution", &o.base_restitution, 1.0},
                {"sleeper_mass_kg", &o.sleeper_mass, 1.0},
                {"layer_height_m", &o.layer_height, 1.0},
                {"layer_settle_s", &o.layer_settle_s, 1.0},
                {"freeze_depth_m", &o.freeze_depth, 1.0},
                {"settle_s", &o.settle_s, 1.0},
                {"deposit_youngs_modulus_Pa", &o.deposit_modulus, 1.0},
                {"seed", &seed, 1.0}},
               [&](const std::string& k, const json& v) {
                 if (k == "preset") {
                   if (!v.is_string()) throw std::invalid_argument(where + ".preset: expected a string");
                   o.preset = v.get<std::string>();
                   bed_preset(o.preset);  // names the presets when unknown
                 } else if (k == "section") {
                   read_numbers(v, where + ".section",
                                {{"depth_below_sleeper_m", &o.section.depth_below_sleeper, 1.0},
                                 {"top_width_m", &o.section.top_width, 1.0},
                                 {"side_slope", &o.section.side_slope, 1.0},
                                 {"shoulder_height_m", &o.section.shoulder_height, 1.0},
                                 {"sleeper_length_m", &o.section.sleeper_length, 1.0},
                                 {"sleeper_width_m", &o.section.sleeper_width, 1.0},
                                 {"sleeper_height_m", &o.section.sleeper_height, 1.0},
                                 {"spacing_m", &o.section.spacing, 1.0}});
                 } else if (k == "curve") {
                   o.curve = parse_sieve_curve(v, where + ".curve");
                 } else if (k == "ballast") {
                   o.ballast = calibration_params_from_json(v, where + ".ballast");
                 } else if (k == "compaction") {
                   read_numbers(v, where + ".compaction",
                                {{"cycles", &o.compaction.cycles, 1.0},
                                 {"frequency_Hz", &o.compaction.frequency, 1.0},
                                 {"min_force_kN", &o.compaction.min_force, 1e3},
                                 {"max_force_kN", &o.compaction.max_force, 1e3}});
                 } else {
                   return false;
                 }
                 return true;
               });
  if (spheres != std::floor(spheres) || spheres < 1 || spheres > 100) throw std::invalid_argument(where + ".spheres_per_stone: expected an integer 1–100");
  if (seed != std::floor(seed) || seed < 0 || seed > 9.0e15) throw std::invalid_argument(where + ".seed: expected a non-negative integer");
  o.spheres_per_stone = static_cast<int>(spheres);
  o.seed = static_cast<std::uint64_t>(seed);
  try {
    o.section.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(where + ".section." + std::string(e.what()).substr(4));  // "bed.<field>: …" → where.section.<field>
  }
  return o;
}

void save_bed(const Bed& bed, const std::string& dir) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  const DemSystem& sys = *bed.sys;
  const json sl = sleepers_json(bed.sleepers);
  // Templates as the build made them (unit scale), so that a reader can rebuild every stone.
  const Templates tp = make_templates(bed.options);
  json templates = json::array();
  for (const auto& f : tp.filled) {
    json sp = json::array();
    for (std::size_t k = 0; k < f.shape.centres.size(); ++k)
      sp.push_back({f.shape.centres[k].x(), f.shape.centres[k].y(), f.shape.centres[k].z(), f.shape.radii[k]});
    templates.push_back({{"name", f.shape.name}, {"volume_m3", f.shape.volume}, {"union_volume_m3", f.report.union_volume}, {"spheres", sp}});
  }
  // Stones in creation order (the body number the DEM keeps across renumbering).
  const auto n = static_cast<std::size_t>(sys.body_count());
  std::vector<int> slot(n);
  for (int b = 0; b < sys.body_count(); ++b) slot[static_cast<std::size_t>(sys.body_id(b))] = b;
  json stones = json::array();
  for (std::size_t id = 0; id < n; ++id) {
    const int b = slot[id];
    const auto& q = sys.body_orientation(b);
    stones.push_back({bed.stone_template[id], bed.stone_scale[id], vec_json(sys.body_position(b)), {q.w(), q.x(), q.y(), q.z()}});
  }
  json doc{{"format", "bedtwin-bed"},
           {"version", 1},
           {"preset", {{"name", bed.preset.name}, {"sleepers", bed.preset.sleepers}, {"periodic", bed.preset.periodic},
                       {"half_width", bed.preset.half_width}, {"description", bed.preset.description}}},
           {"options", to_json(bed.options)},
           {"time_step_s", sys.settings().dt},
           {"report", bed.report.to_json()},
           {"control_volume_m", {{"lo", vec_json(bed.control_volume.lo)}, {"hi", vec_json(bed.control_volume.hi)}}},
           {"sleepers", sl},
           {"templates", templates},
           {"stone_columns", {"template", "scale", "position_m", "orientation_wxyz"}},
           {"stones", stones}};
  sys.write_checkpoint((fs::path(dir) / "bed.ckpt").string());
  dem::write_particles_vtu(sys, (fs::path(dir) / "bed.vtu").string());
  for (std::size_t k = 0; k < bed.sleepers.size(); ++k)
    dem::write_mesh_vtu(sys, bed.sleepers[k].mesh, (fs::path(dir) / ("sleeper" + std::to_string(k + 1) + ".vtu")).string());
  write_file_atomic((fs::path(dir) / "bed.json").string(), doc.dump(1) + "\n");
}

Bed load_bed(const std::string& dir, int threads) {
  namespace fs = std::filesystem;
  const std::string path = (fs::path(dir) / "bed.json").string();
  json doc;
  try {
    doc = json::parse(read_file(path));
  } catch (const json::exception& e) {
    throw std::runtime_error("bed '" + path + "': not JSON (" + e.what() + ")");
  }
  if (doc.value("format", "") != "bedtwin-bed" || doc.value("version", 0) != 1)
    throw std::runtime_error("bed '" + path + "': not a bed file of version 1");
  Bed bed;
  bed.options = bed_build_options_from_json(doc.at("options"), path + ": options");
  bed.options.threads = threads;
  bed.preset = bed_preset(bed.options.preset);
  const Geometry g = make_geometry(bed.preset, bed.options.section);
  dem::Settings set = bed_settings(bed.options, 1.0);
  set.dt = doc.at("time_step_s").get<double>();
  bed.sys = std::make_unique<DemSystem>(bed_materials(bed.options), set);
  add_walls(*bed.sys, g, false);
  std::vector<double> z0;
  for (const auto& s : doc.at("sleepers")) z0.push_back(s.at("z0_m").get<double>());
  const auto ids = add_sleepers(*bed.sys, g, z0);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const auto& s = doc["sleepers"][k];
    bed.sleepers.push_back({ids[k], s.at("x_centre_m").get<double>(), s.at("mass_kg").get<double>(), z0[k], s.at("velocity_m_per_s").get<double>()});
  }
  bed.sys->read_checkpoint((fs::path(dir) / "bed.ckpt").string());
  for (const auto& st : doc.at("stones")) {
    bed.stone_template.push_back(st.at(0).get<int>());
    bed.stone_scale.push_back(st.at(1).get<double>());
  }
  if (bed.stone_template.size() != static_cast<std::size_t>(bed.sys->body_count()))
    throw std::runtime_error("bed '" + path + "': lists " + std::to_string(bed.stone_template.size()) + " stones, the checkpoint holds " +
                             std::to_string(bed.sys->body_count()));
  std::vector<double> factor;
  for (const auto& t : doc.at("templates")) factor.push_back(t.at("volume_m3").get<double>() / t.at("union_volume_m3").get<double>());
  for (int t : bed.stone_template) bed.stone_factor.push_back(factor.at(static_cast<std::size_t>(t)));
  try {
    bed.control_volume = box_from_json(doc.at("control_volume_m"));
    bed.report = report_from_json(doc.at("report"));
  } catch (const json::exception& e) {
    throw std::runtime_error("bed '" + path + "': report or control volume unreadable (" + e.what() + ")");
  }
  return bed;
}

}  // namespace bedtwin::bed
