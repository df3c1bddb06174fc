#include "solver/dem/verification.h"

#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <stdexcept>

#include "solver/dem/impact_reference.h"
#include "solver/dem/system.h"

namespace bedtwin::dem {

namespace {

using verify::Result;
constexpr double kPi = std::numbers::pi;

MaterialTable one_material(double e_mod, double nu, double rho, const PairProperties& p) {
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"m", e_mod, nu, rho});
  return t;
}

PairProperties pair_properties(double e, double mu_s, double mu_r) {
  PairProperties p;
  p.restitution = e;
  p.sliding_friction = mu_s;
  p.rolling_friction = mu_r;
  return p;
}

PairProperties frictionless(double e) {
  PairProperties p;
  p.restitution = e;
  p.sliding_friction = 0.0;
  p.rolling_friction = 0.0;
  return p;
}

// Hertz theory for an elastic normal impact at relative speed v (Johnson 1985, §11.4):
// δ_max = (15 m* v² / (16 E* √R*))^{2/5}, F_max = 4/3 E* √R* δ_max^{3/2}, t_c = 2.9432 δ_max/v.
struct HertzImpact {
  double overlap, force, duration;
};
HertzImpact hertz_theory(double e_star, double r_star, double m_star, double v) {
  const double d = std::pow(15.0 * m_star * v * v / (16.0 * e_star * std::sqrt(r_star)), 0.4);
  return {d, 4.0 / 3.0 * e_star * std::sqrt(r_star) * std::pow(d, 1.5), 2.94328 * d / v};
}

struct ImpactRecord {
  double max_overlap = 0.0, max_force = 0.0, duration = 0.0;
};

// Runs until the spheres separate after first contact; returns what was observed on body 0.
// `each_step`, when given, is called after every step.
ImpactRecord record_impact(DemSystem& sys, const std::function<double()>& overlap,
                           const std::function<void()>& each_step = {}) {
  ImpactRecord r;
  bool touched = false;
  std::int64_t steps_in_contact = 0;
  for (std::int64_t k = 0; k < 10'000'000; ++k) {
    sys.step();
    if (each_step) each_step();
    const double f = sys.body_force(0).norm();
    const double ov = overlap();
    if (ov > 0.0) {
      touched = true;
      ++steps_in_contact;
      r.max_overlap = std::max(r.max_overlap, ov);
      r.max_force = std::max(r.max_force, f);
    } else if (touched) {
      break;
    }
  }
  r.duration = static_cast<double>(steps_in_contact) * sys.settings().dt;
  return r;
}

const char* kHertzSource = "Hertz theory (Johnson 1985), as Chung & Ooi (2011) test ";

std::vector<Result> hertz_sphere_sphere() {
  // Chung & Ooi (2011) test 1: two identical glass spheres, R = 10 mm, 10 m/s each.
  const double E = 4.8e10, nu = 0.2, rho = 2800.0, R = 0.01, v = 10.0;
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 2e-8;
  DemSystem sys(one_material(E, nu, rho, frictionless(1.0)), s);
  sys.add_sphere(Vec3(-R - 1e-5, 0, 0), R, 0, Vec3(v, 0, 0));
  sys.add_sphere(Vec3(R + 1e-5, 0, 0), R, 0, Vec3(-v, 0, 0));
  const auto rec = record_impact(sys, [&] {
    return 2 * R - (sys.sphere_position(0) - sys.sphere_position(1)).norm();
  });
  const double m = rho * 4.0 / 3.0 * kPi * R * R * R;
  const HertzImpact th = hertz_theory(E / (2 * (1 - nu * nu)), R / 2, m / 2, 2 * v);
  const std::string src = std::string(kHertzSource) + "1";
  return {verify::relative("dem/hertz_sphere_sphere/max_overlap", src, th.overlap, rec.max_overlap, 0.01, "m"),
          verify::relative("dem/hertz_sphere_sphere/max_force", src, th.force, rec.max_force, 0.01, "N"),
          verify::relative("dem/hertz_sphere_sphere/duration", src, th.duration, rec.duration, 0.01, "s")};
}

std::vector<Result> hertz_sphere_wall() {
  // Chung & Ooi (2011) test 2: aluminium-alloy sphere on a wall of the same material, 0.2 m/s.
  const double E = 7.0e10, nu = 0.33, rho = 2699.0, R = 0.1, v = 0.2;
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 1e-7;
  DemSystem sys(one_material(E, nu, rho, frictionless(1.0)), s);
  sys.add_sphere(Vec3(0, 0, R + 1e-6), R, 0, Vec3(0, 0, -v));
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  const auto rec = record_impact(sys, [&] { return R - sys.sphere_position(0).z(); });
  const double m = rho * 4.0 / 3.0 * kPi * R * R * R;
  const HertzImpact th = hertz_theory(E / (2 * (1 - nu * nu)), R, m, v);
  const std::string src = std::string(kHertzSource) + "2";
  return {verify::relative("dem/hertz_sphere_wall/max_overlap", src, th.overlap, rec.max_overlap, 0.01, "m"),
          verify::relative("dem/hertz_sphere_wall/max_force", src, th.force, rec.max_force, 0.01, "N"),
          verify::relative("dem/hertz_sphere_wall/duration", src, th.duration, rec.duration, 0.01, "s")};
}

std::vector<Result> restitution() {
  std::vector<Result> out;
  for (double e : {0.3, 0.6, 0.9}) {
    const double R = 0.01, v = 1.0;
    Settings s;
    s.gravity = Vec3::Zero();
    s.dt = 2e-7;
    DemSystem sys(one_material(5e8, 0.25, 2700, frictionless(e)), s);
    sys.add_sphere(Vec3(0, 0, R + 1e-6), R, 0, Vec3(0, 0, -v));
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    record_impact(sys, [&] { return R - sys.sphere_position(0).z(); });
    char name[64];
    std::snprintf(name, sizeof name, "dem/restitution/e=%.1f", e);
    out.push_back(verify::relative(name, "target restitution (EDEM damping, Chung & Ooi 2011 test 3)", e,
                                   sys.body_velocity(0).z() / v, 0.02));
  }
  return out;
}

std::vector<Result> oblique_sliding() {
  // Chung & Ooi (2011) tests 4/5: alumina sphere, R = 2.55 mm, 3.9 m/s, μ = 0.092, elastic.
  // At incidence angles with tan θ > 7/2 μ (1+e) the sphere slides throughout the impact and
  // rigid-body impulse theory gives Δv_t = −μ(1+e)v_n and ω = 5 μ (1+e) v_n / (2R).
  std::vector<Result> out;
  for (double deg : {45.0, 70.0}) {
    const double E = 3.8e11, nu = 0.23, rho = 4000.0, R = 2.55e-3, speed = 3.9, mu = 0.092;
    PairProperties p = frictionless(1.0);
    p.sliding_friction = mu;
    Settings s;
    s.gravity = Vec3::Zero();
    s.dt = 2e-9;
    DemSystem sys(one_material(E, nu, rho, p), s);
    const double th = deg * kPi / 180.0;
    const double vn = speed * std::cos(th), vt = speed * std::sin(th);
    sys.add_sphere(Vec3(0, 0, R + 1e-8), R, 0, Vec3(vt, 0, -vn));
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    record_impact(sys, [&] { return R - sys.sphere_position(0).z(); });
    const double dvt = mu * 2.0 * vn;
    char name[80];
    std::snprintf(name, sizeof name, "dem/oblique_sliding/%g_deg/", deg);
    const char* src = "rigid-body impulse theory, gross sliding (Chung & Ooi 2011 tests 4, 5)";
    out.push_back(verify::relative(std::string(name) + "tangential_velocity", src, vt - dvt,
                                   sys.body_velocity(0).x(), 0.01, "m/s"));
    out.push_back(verify::relative(std::string(name) + "angular_velocity", src,
                                   5.0 * dvt / (2.0 * R), sys.body_angular_velocity(0).y(), 0.01, "rad/s"));
  }
  return out;
}

// --- oblique and spinning impacts through stick and slip (Chung & Ooi 2011, tests 4–8) ------
// Sphere 1 falls on sphere 2 (or on the plane z = 0 when r2 = 0) in the x–z plane, spinning
// about y; both of one elastic material. The DEM's rebound is compared with the continuous-time
// solution of the same contact law (impact_reference.h), which the sweeps take through sticking,
// stick–slip and gross sliding (this law has no microslip: a contact sticks or slides).
struct Elastic {
  const char* name;
  double youngs, poisson, density;
};
constexpr Elastic kAlumina{"alumina", 3.8e11, 0.23, 4000.0};
constexpr Elastic kAluminiumAlloy{"aluminium_alloy", 7.0e10, 0.33, 2699.0};
constexpr Elastic kNylon{"nylon", 2.5e9, 0.4, 1000.0};
constexpr double kDemStepsPerContact = 2000.0;  // DEM steps over the reference's contact time

struct Sphere2d {
  double r;       // radius (0: the plane)
  Vec3 v, w;      // velocity and angular velocity
};
struct Rebound {
  Sphere2d a, b;
  double peak_tangential_force = 0.0;  // N
};
Sphere2d kPlane() { return {0.0, Vec3::Zero(), Vec3::Zero()}; }
using ImpactCase = std::pair<Sphere2d, Sphere2d>;  // sphere 1, and sphere 2 or the plane

double sphere_mass(const Elastic& m, double r) { return m.density * 4.0 / 3.0 * kPi * r * r * r; }

// Velocity of the contact point of sphere 1 relative to sphere 2: x the slip, z the approach.
Vec3 contact_velocity(const Sphere2d& a, const Sphere2d& b) {
  return {a.v.x() - a.r * a.w.y() - b.v.x() - b.r * b.w.y(), 0.0, b.v.z() - a.v.z()};
}

// The DEM places the contact point at the middle of the overlap, and so does the reference here.
ImpactOutcome reference_outcome(const Elastic& m, double mu, double e, const Sphere2d& a, const Sphere2d& b,
                                double stick_margin = 0.0) {
  auto body = [&](const Sphere2d& s) {
    if (s.r == 0.0) return ImpactBody{};
    const double mass = sphere_mass(m, s.r);
    return ImpactBody{1.0 / mass, 1.0 / (0.4 * mass * s.r * s.r), s.r, s.v.x(), s.w.y()};
  };
  ObliqueImpact p;
  p.e_star = m.youngs / (2.0 * (1.0 - m.poisson * m.poisson));
  p.g_star = m.youngs / (2.0 * (1.0 + m.poisson)) / (2.0 * (2.0 - m.poisson));
  p.r_star = b.r > 0.0 ? a.r * b.r / (a.r + b.r) : a.r;
  p.mu = mu;
  p.a = body(a);
  p.b = body(b);
  p.vn = b.v.z() - a.v.z();
  p.arm_at_mid_overlap = true;
  p.beta = e < 1.0 ? restitution_beta(e) : 0.0;
  p.stick_margin = stick_margin;
  return solve_oblique_impact(p);
}

// The bodies after the reference impact `o` of a and b.
Rebound reference_rebound(const Elastic& m, const Sphere2d& a, const Sphere2d& b, const ImpactOutcome& o) {
  Rebound r{a, b, o.peak_tangential_force};
  r.a.v.x() = o.a.v;
  r.a.w.y() = o.a.w;
  r.a.v.z() += o.normal_impulse / sphere_mass(m, a.r);
  if (b.r > 0.0) {
    r.b.v.x() = o.b.v;
    r.b.w.y() = o.b.w;
    r.b.v.z() -= o.normal_impulse / sphere_mass(m, b.r);
  }
  return r;
}

Rebound dem_rebound(const Elastic& m, double mu, double e, const Sphere2d& a, const Sphere2d& b, double dt) {
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = dt;
  DemSystem sys(one_material(m.youngs, m.poisson, m.density, pair_properties(e, mu, 0.0)), s);
  const double gap = 1e-4 * a.r;
  sys.add_sphere(Vec3(0, 0, b.r + a.r + gap), a.r, 0, a.v, a.w);
  if (b.r > 0.0)
    sys.add_sphere(Vec3::Zero(), b.r, 0, b.v, b.w);
  else
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  double peak = 0.0;
  record_impact(
      sys,
      [&] {
        return b.r > 0.0 ? a.r + b.r - (sys.sphere_position(0) - sys.sphere_position(1)).norm()
                         : a.r - sys.sphere_position(0).z();
      },
      [&] {  // the force on sphere 1 less its part along the current normal
        const Vec3 n = b.r > 0.0 ? Vec3((sys.sphere_position(0) - sys.sphere_position(1)).normalized()) : Vec3(0, 0, 1);
        const Vec3 f = sys.body_force(0);
        peak = std::max(peak, (f - f.dot(n) * n).norm());
      });
  Rebound r{a, b, peak};
  r.a.v = sys.body_velocity(0);
  r.a.w = sys.body_angular_velocity(0);
  if (b.r > 0.0) {
    r.b.v = sys.body_velocity(1);
    r.b.w = sys.body_angular_velocity(1);
  }
  return r;
}

// Sweeps the given impacts; reports the worst error over the sweep of each rebound velocity
// (centre velocity along x, surface speed R ω_y, of each sphere), divided by the impact speed
// (the contact point's velocity at first touch, slip included), and of the largest tangential
// force during the contact, relative. The force is what decides the impacts that stick from
// first touch: there the oscillating force leaves the velocities nearly as they came, within
// the velocity tolerance even without any tangential force. The planar reference keeps the
// normal along z; between two spheres the line of centres turns by about 1e-3 rad during the
// contact as they gain opposite x velocities, which the reference does not follow.
// Damped (e < 1), the rebound's normal velocity is compared too, and impacts whose reference is
// not decided (it moves by more than 1e-5 of the impact speed when its runs of stick–slip
// switches are cut earlier, impact_reference.h) are counted and left unchecked.
std::vector<Result> impact_sweep(const std::string& name, const std::string& what, const Elastic& m,
                                 double mu, double e, const std::vector<ImpactCase>& cases) {
  double worst_v = 0.0, worst_w = 0.0, worst_f = 0.0, worst_n = 0.0;
  int sticking = 0, sliding = 0, unchecked = 0;
  for (const auto& [a, b] : cases) {
    const ImpactOutcome o = reference_outcome(m, mu, e, a, b);
    const double speed = contact_velocity(a, b).norm();
    if (e < 1.0) {  // decided? the same impact with its runs of switches cut earlier
      const ImpactOutcome cut = reference_outcome(m, mu, e, a, b, 1e-9);
      if (std::abs(cut.a.v - o.a.v) > 1e-5 * speed || a.r * std::abs(cut.a.w - o.a.w) > 1e-5 * speed) {
        ++unchecked;
        continue;
      }
    }
    sticking += o.stuck;
    sliding += o.slid;
    const Rebound ref = reference_rebound(m, a, b, o), dem = dem_rebound(m, mu, e, a, b, o.duration / kDemStepsPerContact);
    worst_n = std::max(worst_n, std::abs(dem.a.v.z() - ref.a.v.z()) / speed);
    worst_f = std::max(worst_f, std::abs(dem.peak_tangential_force - ref.peak_tangential_force) / ref.peak_tangential_force);
    worst_v = std::max(worst_v, std::abs(dem.a.v.x() - ref.a.v.x()) / speed);
    worst_w = std::max(worst_w, a.r * std::abs(dem.a.w.y() - ref.a.w.y()) / speed);
    if (b.r > 0.0) {
      worst_v = std::max(worst_v, std::abs(dem.b.v.x() - ref.b.v.x()) / speed);
      worst_w = std::max(worst_w, b.r * std::abs(dem.b.w.y() - ref.b.w.y()) / speed);
    }
  }
  const std::string src = what + ", " + m.name + ", μ " + std::to_string(mu).substr(0, 5) +
                          (e < 1.0 ? ", e " + std::to_string(e).substr(0, 4) : std::string()) + ": " +
                          std::to_string(cases.size() - unchecked) + " impacts (" + std::to_string(sticking) +
                          " stick at some time, " + std::to_string(sliding) +
                          " slide at some time" +
                          (unchecked > 0 ? "; " + std::to_string(unchecked) + " more not decided by the reference, unchecked" : std::string()) +
                          ") against the continuous-time Hertz–Mindlin solution (contact point at mid-overlap); worst of the sweep";
  std::vector<Result> out{
      verify::absolute(name + "/" + m.name + "/tangential_velocity", src + " (velocity error / impact speed)", 0.0, worst_v, 5e-4),
      verify::absolute(name + "/" + m.name + "/surface_speed_of_spin", src + " (velocity error / impact speed)", 0.0, worst_w, 5e-4),
      verify::absolute(name + "/" + m.name + "/peak_tangential_force", src + " (relative error of the largest |F_t|)", 0.0, worst_f, 2e-3)};
  if (e < 1.0)
    out.push_back(verify::absolute(name + "/" + m.name + "/normal_velocity", src + " (velocity error / impact speed)", 0.0, worst_n, 5e-4));
  return out;
}

// A sweep of Chung & Ooi (2011): the impact made from each value, in each material.
struct ChungOoiTest {
  const char* name;
  const char* what;
  std::vector<Elastic> materials;
  double mu;
  std::vector<double> values;
  std::function<ImpactCase(double)> make;
  double restitution = 1.0;  // < 1: with EDEM's damping, normal and tangential
};

Sphere2d falling_spinning(double w) { return {0.1, Vec3(0, 0, -0.2), Vec3(0, w, 0)}; }

const std::vector<ChungOoiTest>& chung_ooi_tests() {
  static const std::vector<double> spins{0.175, 0.35, 0.7, 1.3, 2.0, 3.0, 5.0, 9.0, 21.0};  // rad/s
  static const std::vector<ChungOoiTest> tests{
      // Test 4: R = 2.55 mm at 3.9 m/s, incidence 2–80° from the normal.
      {"dem/chung_ooi_4", "sphere on a plane at 3.9 m/s, incidence 2–80° (Chung & Ooi 2011 test 4)",
       {kAlumina, kAluminiumAlloy}, 0.092, {2, 5, 10, 15, 20, 25, 30, 40, 60, 80},
       [](double deg) {
         const double th = deg * kPi / 180.0;
         return ImpactCase{{2.55e-3, Vec3(3.9 * std::sin(th), 0, -3.9 * std::cos(th)), Vec3::Zero()}, kPlane()};
       }},
      // Test 5: normal velocity 5 m/s, tangential velocity 0.1–10 m/s.
      {"dem/chung_ooi_5", "sphere on a plane, v_n 5 m/s, v_t 0.1–10 m/s (Chung & Ooi 2011 test 5)",
       {kAlumina, kAluminiumAlloy}, 0.092, {0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0},
       [](double vt) { return ImpactCase{{2.55e-3, Vec3(vt, 0, -5.0), Vec3::Zero()}, kPlane()}; }},
      // Test 6: R = 0.1 m at 0.2 m/s normal to the plane, spinning at 0.175–21 rad/s.
      {"dem/chung_ooi_6", "spinning sphere on a plane, v_n 0.2 m/s, ω 0.175–21 rad/s (Chung & Ooi 2011 test 6)",
       {kAluminiumAlloy, kNylon}, 0.4, spins, [](double w) { return ImpactCase{falling_spinning(w), kPlane()}; }},
      // Test 7: two identical spheres, R = 0.1 m, meeting at 0.2 m/s each, both spinning at ω in
      // the same sense (the contact slips at 2 R ω).
      {"dem/chung_ooi_7", "two identical spinning spheres, 0.2 m/s each, ω 0.175–21 rad/s (Chung & Ooi 2011 test 7)",
       {kAluminiumAlloy, kNylon}, 0.4, spins,
       [](double w) { return ImpactCase{falling_spinning(w), {0.1, Vec3(0, 0, 0.2), Vec3(0, w, 0)}}; }},
      // Test 8: a spinning sphere of R = 0.1 m at 0.2 m/s onto a resting sphere five times its radius.
      {"dem/chung_ooi_8", "spinning sphere onto a resting one of 5× its radius, 0.2 m/s, ω 0.175–21 rad/s (Chung & Ooi 2011 test 8)",
       {kAluminiumAlloy, kNylon}, 0.4, spins,
       [](double w) { return ImpactCase{falling_spinning(w), {0.5, Vec3::Zero(), Vec3::Zero()}}; }},
      // The same impacts damped (e = 0.5, our addition to the benchmark): the normal and
      // tangential dashpots and the trial force's cap.
      {"dem/chung_ooi_4_damped", "sphere on a plane at 3.9 m/s, incidence 2–80°, e 0.5 (Chung & Ooi 2011 test 4, damped)",
       {kAlumina, kAluminiumAlloy}, 0.092, {2, 5, 10, 15, 20, 25, 30, 40, 60, 80},
       [](double deg) {
         const double th = deg * kPi / 180.0;
         return ImpactCase{{2.55e-3, Vec3(3.9 * std::sin(th), 0, -3.9 * std::cos(th)), Vec3::Zero()}, kPlane()};
       },
       0.5},
      {"dem/chung_ooi_6_damped", "spinning sphere on a plane, v_n 0.2 m/s, ω 0.175–21 rad/s, e 0.5 (Chung & Ooi 2011 test 6, damped)",
       {kAluminiumAlloy, kNylon}, 0.4, spins, [](double w) { return ImpactCase{falling_spinning(w), kPlane()}; }, 0.5},
      {"dem/chung_ooi_7_damped", "two identical spinning spheres, 0.2 m/s each, ω 0.175–21 rad/s, e 0.5 (Chung & Ooi 2011 test 7, damped)",
       {kAluminiumAlloy, kNylon}, 0.4, spins,
       [](double w) { return ImpactCase{falling_spinning(w), {0.1, Vec3(0, 0, 0.2), Vec3(0, w, 0)}}; }, 0.5},
  };
  return tests;
}

std::vector<Result> chung_ooi(int k) {
  const ChungOoiTest& t = chung_ooi_tests()[static_cast<std::size_t>(k)];
  std::vector<Result> out;
  for (const Elastic& m : t.materials) {
    std::vector<ImpactCase> cases;
    for (double v : t.values) cases.push_back(t.make(v));
    for (auto& r : impact_sweep(t.name, t.what, m, t.mu, t.restitution, cases)) out.push_back(std::move(r));
  }
  return out;
}

// The rebound slip against the incident one, both over the normal speed, as Maw, Barber &
// Fawcett (1976) and Chung & Ooi plot them: v_t' / v_n' against v_t / v_n of the contact point,
// signed so that the incident slip is positive.
std::pair<double, double> normalised_slip(const Rebound& before, const Rebound& after) {
  const Vec3 in = contact_velocity(before.a, before.b), out = contact_velocity(after.a, after.b);
  const double sign = in.x() < 0.0 ? -1.0 : 1.0;
  return {sign * in.x() / in.z(), sign * out.x() / -out.z()};
}

// Flat four-sphere clump on a plane with gravity tilted by θ.
std::vector<Result> incline() {
  std::vector<Result> out;
  const double mu = 0.5, r = 0.01, g = 9.81;
  const ClumpShape block = make_clump_shape(
      "block", {Vec3(-r, -r, 0), Vec3(r, -r, 0), Vec3(-r, r, 0), Vec3(r, r, 0)}, {r, r, r, r});
  for (double deg : {20.0, 35.0}) {
    PairProperties p;
    p.restitution = 0.3;
    p.sliding_friction = mu;
    p.rolling_friction = 0.0;
    Settings s;
    const double th = deg * kPi / 180.0;
    s.gravity = Vec3(g * std::sin(th), 0, -g * std::cos(th));
    s.dt = 2e-6;
    DemSystem sys(one_material(1e8, 0.25, 2700, p), s);
    sys.add_clump(block, 0, Vec3(0, 0, r - 2e-6));
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    sys.run(50'000);  // 0.1 s: transients die out
    const double x0 = sys.body_position(0).x(), v0 = sys.body_velocity(0).x();
    sys.run(100'000);  // 0.2 s
    const double x1 = sys.body_position(0).x(), v1 = sys.body_velocity(0).x();
    char name[64];
    if (std::tan(th) < mu) {
      std::snprintf(name, sizeof name, "dem/incline/%g_deg/sticks", deg);
      out.push_back(verify::absolute(name, "static friction holds below tan θ = μ_s (Coulomb)", 0.0,
                                     x1 - x0, 1e-5, "m"));
    } else {
      std::snprintf(name, sizeof name, "dem/incline/%g_deg/acceleration", deg);
      out.push_back(verify::relative(name, "a = g (sin θ − μ_s cos θ) (Coulomb sliding)",
                                     g * (std::sin(th) - mu * std::cos(th)), (v1 - v0) / 0.2, 0.01,
                                     "m/s²"));
    }
  }
  return out;
}

std::vector<Result> rolling_friction() {
  std::vector<Result> out;
  for (RollingModel model : {RollingModel::kConstantTorque, RollingModel::kEpsd}) {
    const double r = 0.01, mu_r = 0.05, g = 9.81, v = 1.0;
    PairProperties p;
    p.restitution = 0.3;
    p.sliding_friction = 0.5;
    p.rolling_friction = mu_r;
    p.rolling = model;
    Settings s;
    s.gravity = Vec3(0, 0, -g);
    s.dt = 2e-6;
    DemSystem sys(one_material(1e8, 0.25, 2700, p), s);
    const double rest = r - std::pow(3.0 * 2700 * 4.0 / 3.0 * kPi * r * r * r * g /
                                         (4.0 * 1e8 / (2 * (1 - 0.0625)) * std::sqrt(r)), 2.0 / 3.0);
    sys.add_sphere(Vec3(0, 0, rest), r, 0, Vec3(v, 0, 0), Vec3(0, v / r, 0));
    sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    sys.run(25'000);
    const double v0 = sys.body_velocity(0).x();
    sys.run(100'000);  // 0.2 s
    const double v1 = sys.body_velocity(0).x();
    out.push_back(verify::relative(std::string("dem/rolling_friction/") + to_string(model),
                                   "rolling deceleration 5/7 μ_r g (sphere, EDEM rolling model)",
                                   5.0 / 7.0 * mu_r * g, (v0 - v1) / 0.2, 0.02, "m/s²"));
  }
  return out;
}

std::vector<Result> two_sphere_clump() {
  // Union of two spheres of radius r at distance d: V = 2·4/3πr³ − π(4r+d)(2r−d)²/12;
  // axial inertia = 2·8/15 π r⁵ − 2 I_cap, I_cap = π h³(20r² − 15rh + 3h²)/30, h = r − d/2.
  const double r = 0.01, d = 0.012;
  const ClumpShape c = make_clump_shape("pair", {Vec3(0, 0, -d / 2), Vec3(0, 0, d / 2)}, {r, r});
  const double h = r - d / 2;
  const double vol = 2 * 4.0 / 3.0 * kPi * r * r * r - kPi * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12;
  const double icap = kPi * h * h * h * (20 * r * r - 15 * r * h + 3 * h * h) / 30;
  const double iax = 2 * 8.0 / 15.0 * kPi * std::pow(r, 5) - 2 * icap;
  const char* src = "analytic union of two spheres (sphere minus lens)";
  return {verify::relative("dem/clump_two_sphere/volume", src, vol, c.volume, 0.002, "m³"),
          verify::relative("dem/clump_two_sphere/axial_inertia", src, iax, c.principal_inertia.minCoeff(), 0.002, "m⁵")};
}

std::vector<Result> free_rotation() {
  std::vector<Result> out;
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 1e-5;
  PairProperties p = frictionless(1.0);
  {
    // Asymmetric clump, torque-free: L exact, energy bounded.
    const ClumpShape c = make_clump_shape(
        "asym", {Vec3(0, 0, 0), Vec3(0.012, 0, 0), Vec3(0, 0.007, 0.003)}, {0.01, 0.006, 0.004});
    DemSystem sys(one_material(1e8, 0.25, 2700, p), s);
    const int b = sys.add_clump(c, 0, Vec3::Zero(), Quat::Identity(), Vec3::Zero(), Vec3(3, 20, 7));
    const Vec3 l0 = sys.body_angular_momentum(b);
    const double e0 = sys.energy().kinetic_rotational;
    sys.run(100'000);
    out.push_back(verify::absolute("dem/free_clump/angular_momentum_drift",
                                   "torque-free rigid body conserves L (relative drift)", 0.0,
                                   (sys.body_angular_momentum(b) - l0).norm() / l0.norm(), 1e-12));
    out.push_back(verify::absolute("dem/free_clump/energy_drift",
                                   "torque-free rigid body conserves kinetic energy (relative drift, 1e5 steps)",
                                   0.0, std::abs(sys.energy().kinetic_rotational - e0) / e0, 1e-4));
  }
  {
    // Symmetric top (three collinear spheres): the axis precesses about L at Ω = |L| / I_t.
    const double r = 0.01;
    const ClumpShape c = make_clump_shape(
        "rod", {Vec3(-1.5 * r, 0, 0), Vec3(0, 0, 0), Vec3(1.5 * r, 0, 0)}, {r, r, r});
    DemSystem sys(one_material(1e8, 0.25, 2700, p), s);
    const int b = sys.add_clump(c, 0, Vec3::Zero(), Quat::Identity(), Vec3::Zero(), Vec3(15, 4, 0));
    const Vec3 l = sys.body_angular_momentum(b);
    const double it = c.principal_inertia.maxCoeff() * 2700;
    const double rate = l.norm() / it;
    // axis of symmetry = the principal axis with the smallest moment
    int ax = 0;
    c.principal_inertia.minCoeff(&ax);
    auto axis_now = [&] { return Vec3(sys.body_orientation(b).toRotationMatrix().col(ax)); };
    const Vec3 lhat = l.normalized();
    auto perp = [&](Vec3 a) { return Vec3(a - a.dot(lhat) * lhat).normalized(); };
    const Vec3 a0 = perp(axis_now());
    const std::int64_t steps = static_cast<std::int64_t>(1.0 / rate / s.dt);  // ~1 rad
    sys.run(steps);
    const Vec3 a1 = perp(axis_now());
    const double angle = std::atan2(a0.cross(a1).dot(lhat), a0.dot(a1));
    out.push_back(verify::relative("dem/free_clump/precession_angle",
                                   "symmetric top: precession rate |L|/I_t (Euler equations)",
                                   rate * steps * s.dt, angle, 0.002, "rad"));
  }
  return out;
}

std::vector<Result> elastic_gas() {
  // 125 frictionless elastic spheres in a closed box, no gravity: total energy is conserved.
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 1e-5;
  DemSystem sys(one_material(1e7, 0.25, 2600, frictionless(1.0)), s);
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double L = 0.2, r = 0.01;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k)
        sys.add_sphere(Vec3(0.02 + 0.04 * i, 0.02 + 0.04 * j, 0.02 + 0.04 * k), r, 0,
                       Vec3(u(rng), u(rng), u(rng)));
  for (int a = 0; a < 3; ++a) {
    Vec3 n = Vec3::Zero();
    n[a] = 1;
    sys.add_plane(Vec3::Zero(), n, 0);
    sys.add_plane(L * n, -n, 0);
  }
  const double e0 = sys.energy().total();
  double worst = 0.0;
  for (int k = 0; k < 100; ++k) {
    sys.run(1000);
    worst = std::max(worst, std::abs(sys.energy().total() - e0) / e0);
  }
  return {verify::absolute("dem/elastic_gas/energy_drift",
                           "elastic frictionless gas conserves energy (max relative error over 1e5 steps)",
                           0.0, worst, 2e-3)};
}

std::vector<Result> energy_balance() {
  // Spheres poured onto a floor with damping, sliding and rolling friction: the energy the
  // bookkeeping says was dissipated closes the balance.
  Settings s;
  s.dt = 1e-5;
  DemSystem sys(one_material(1e7, 0.25, 2600, pair_properties(0.5, 0.5, 0.05)), s);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      for (int k = 0; k < 6; ++k)
        sys.add_sphere(Vec3(0.015 + 0.025 * i, 0.015 + 0.025 * j, 0.015 + 0.025 * k),
                       0.01 * (1.0 + 0.1 * u(rng)), 0, Vec3(u(rng), u(rng), u(rng)));
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  sys.add_plane(Vec3::Zero(), Vec3(1, 0, 0), 0);
  sys.add_plane(Vec3::Zero(), Vec3(0, 1, 0), 0);
  sys.add_plane(Vec3(0.15, 0, 0), Vec3(-1, 0, 0), 0);
  sys.add_plane(Vec3(0, 0.15, 0), Vec3(0, -1, 0), 0);
  const EnergyReport e0 = sys.energy();
  sys.run(50'000);
  const EnergyReport e1 = sys.energy();
  return {verify::absolute("dem/energy_balance/closure",
                           "kinetic + potential + elastic + dissipated is constant (error / energy dissipated)",
                           0.0, std::abs(e1.total() - e0.total()) / e1.dissipated, 0.01)};
}

std::vector<Result> periodic_impact() {
  // Test 1 again, but the two spheres meet across a periodic boundary at x = 0 ≡ 0.1 m.
  const double E = 4.8e10, nu = 0.2, rho = 2800.0, R = 0.01, v = 10.0, L = 0.1;
  Settings s;
  s.gravity = Vec3::Zero();
  s.dt = 2e-8;
  DemSystem sys(one_material(E, nu, rho, frictionless(1.0)), s);
  sys.set_periodic(0, 0.0, L);
  sys.add_sphere(Vec3(R + 1e-5, 0, 0), R, 0, Vec3(-v, 0, 0));
  sys.add_sphere(Vec3(L - R - 1e-5, 0, 0), R, 0, Vec3(v, 0, 0));
  const auto rec = record_impact(sys, [&] {
    Vec3 d = sys.sphere_position(0) - sys.sphere_position(1);
    d.x() -= L * std::nearbyint(d.x() / L);
    return 2 * R - d.norm();
  });
  const double m = rho * 4.0 / 3.0 * kPi * R * R * R;
  const HertzImpact th = hertz_theory(E / (2 * (1 - nu * nu)), R / 2, m / 2, 2 * v);
  const std::string src = std::string(kHertzSource) + "1, across a periodic boundary";
  return {verify::relative("dem/periodic_impact/max_force", src, th.force, rec.max_force, 0.01, "N"),
          verify::relative("dem/periodic_impact/duration", src, th.duration, rec.duration, 0.01, "s"),
          verify::relative("dem/periodic_impact/rebound_speed", "elastic: speed after = speed before", v,
                           std::abs(sys.body_velocity(0).x()), 0.001, "m/s")};
}

std::vector<Result> clump_mesh_vs_plane() {
  // The same clump dropped, tumbling, on a plane and on a 40×40-square triangulated floor.
  PairProperties p;
  p.restitution = 0.5;
  p.sliding_friction = 0.6;
  p.rolling_friction = 0.02;
  Settings s;
  s.dt = 2e-6;
  const ClumpShape stone = make_clump_shape(
      "stone", {Vec3(0, 0, 0), Vec3(0.008, 0.003, 0.001), Vec3(-0.004, 0.006, 0.005), Vec3(0.002, -0.006, 0.004)},
      {0.006, 0.005, 0.004, 0.0045});
  DemSystem plane(one_material(1e8, 0.25, 2700, p), s), mesh(one_material(1e8, 0.25, 2700, p), s);
  const Quat q = Quat(Eigen::AngleAxisd(0.7, Vec3(1, 2, 0.5).normalized()));
  for (DemSystem* sys : {&plane, &mesh}) sys->add_clump(stone, 0, Vec3(0.0013, 0.0021, 0.03), q, Vec3(0.3, 0.1, -0.5), Vec3(10, -5, 3));
  plane.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  mesh.add_mesh(make_grid_mesh(-0.2, 0.2, -0.2, 0.2, 0, 40, 40), 0);
  double worst = 0.0;
  for (int k = 0; k < 100; ++k) {
    plane.run(1000);
    mesh.run(1000);
    worst = std::max(worst, (plane.body_position(0) - mesh.body_position(0)).norm());
  }
  return {verify::absolute("dem/clump_mesh_vs_plane/position_difference",
                           "clump on a plane (same clump, same start): largest distance over 0.2 s", 0.0,
                           worst, 1e-9, "m")};
}

std::vector<Result> rotating_plate() {
  // A three-sphere stone (it cannot roll) set at rest 0.1 m off the axis of a triangulated plate
  // turning at 2 rad/s about z: friction (μ 0.5) drags it until it sticks; ω²r = 0.4 m/s² is far
  // below μg, so it then turns with the plate (v = ω × r, its own spin ω), and the plate's work
  // is what the stone gained plus what the slip dissipated.
  Settings s;
  s.dt = 1e-5;
  const double a = 0.015, w = 2.0;
  const ClumpShape tri = make_clump_shape(
      "tripod", {Vec3(a, 0, 0), Vec3(-0.5 * a, 0.866 * a, 0), Vec3(-0.5 * a, -0.866 * a, 0)}, {0.01, 0.01, 0.01});
  DemSystem sys(one_material(1e8, 0.25, 2700, pair_properties(0.5, 0.5, 0.0)), s);
  const int m = sys.add_mesh(make_grid_mesh(-0.2, 0.2, -0.2, 0.2, 0, 8, 8), 0);
  sys.set_mesh_rotation(m, Vec3(0, 0, w), Vec3::Zero());
  sys.add_clump(tri, 0, Vec3(0.1, 0, 0.0101), Quat(tri.to_input));
  const double e0 = sys.energy().total();
  sys.run(100000);  // 1 s
  const Vec3 x = sys.body_position(0);
  const double r = std::hypot(x.x(), x.y());
  const Vec3 along = Vec3(0, 0, w).cross(Vec3(x.x(), x.y(), 0));
  const EnergyReport e = sys.energy();
  const std::string src = "stone sticking on a plate turning at 2 rad/s (rigid rotation)";
  return {verify::relative("dem/rotating_plate/speed", src + ": |v| = ω r", w * r, sys.body_velocity(0).norm(), 0.01, "m/s"),
          verify::absolute("dem/rotating_plate/velocity_direction", src + ": direction of v against that of ω × r, |v̂ − (ω × r)/|ω × r||", 0.0,
                           (sys.body_velocity(0).normalized() - along.normalized()).norm(), 0.01),
          verify::relative("dem/rotating_plate/spin", src + ": its own spin = ω", w, sys.body_angular_velocity(0).z(), 0.01, "rad/s"),
          verify::absolute("dem/rotating_plate/energy_balance",
                           "change of total energy / work of the plate (kinetic + slip = work)", 0.0,
                           (e.total() - e0) / e.external_work, 0.02)};
}

}  // namespace

std::vector<verify::Case> verification_cases() {
  return {
      {"dem/hertz_sphere_sphere", hertz_sphere_sphere},
      {"dem/hertz_sphere_wall", hertz_sphere_wall},
      {"dem/restitution", restitution},
      {"dem/oblique_sliding", oblique_sliding},
      {"dem/chung_ooi_4", [] { return chung_ooi(0); }},
      {"dem/chung_ooi_5", [] { return chung_ooi(1); }},
      {"dem/chung_ooi_6", [] { return chung_ooi(2); }},
      {"dem/chung_ooi_7", [] { return chung_ooi(3); }},
      {"dem/chung_ooi_8", [] { return chung_ooi(4); }},
      {"dem/chung_ooi_4_damped", [] { return chung_ooi(5); }},
      {"dem/chung_ooi_6_damped", [] { return chung_ooi(6); }},
      {"dem/chung_ooi_7_damped", [] { return chung_ooi(7); }},
      {"dem/incline", incline},
      {"dem/rolling_friction", rolling_friction},
      {"dem/clump_two_sphere", two_sphere_clump},
      {"dem/free_clump", free_rotation},
      {"dem/elastic_gas", elastic_gas},
      {"dem/energy_balance", energy_balance},
      {"dem/clump_mesh_vs_plane", clump_mesh_vs_plane},
      {"dem/periodic_impact", periodic_impact},
      {"dem/rotating_plate", rotating_plate},
  };
}

std::vector<ImpactCurve> chung_ooi_curves(int points) {
  if (points < 2) throw std::invalid_argument("chung_ooi_curves: at least 2 reference points");
  std::vector<ImpactCurve> out;
  for (const ChungOoiTest& t : chung_ooi_tests()) {
    // The figure is the elastic benchmark's. Damped, a few impacts between the sweep's values
    // slide on a limit that closes faster than a sticking force can follow, where the
    // reference's alternation between stick and slip does not end (impact_reference.h).
    if (t.restitution < 1.0) continue;
    const double lo = t.values.front(), hi = t.values.back();
    const bool log_spaced = lo > 0 && hi / lo > 20;
    for (const Elastic& m : t.materials) {
      ImpactCurve c;
      c.test = t.name;
      c.what = t.what;
      c.material = m.name;
      for (int k = 0; k < points; ++k) {
        const double f = static_cast<double>(k) / (points - 1);
        const ImpactCase ic = t.make(log_spaced ? lo * std::pow(hi / lo, f) : lo + f * (hi - lo));
        const ImpactOutcome o = reference_outcome(m, t.mu, t.restitution, ic.first, ic.second);
        const auto [x, y] = normalised_slip({ic.first, ic.second}, reference_rebound(m, ic.first, ic.second, o));
        c.reference_x.push_back(x);
        c.reference_y.push_back(y);
      }
      for (double v : t.values) {
        const ImpactCase ic = t.make(v);
        const ImpactOutcome o = reference_outcome(m, t.mu, t.restitution, ic.first, ic.second);
        const Rebound before{ic.first, ic.second};
        const auto [x, y] = normalised_slip(before, dem_rebound(m, t.mu, t.restitution, ic.first, ic.second, o.duration / kDemStepsPerContact));
        c.dem_x.push_back(x);
        c.dem_y.push_back(y);
        c.reference_at_dem_y.push_back(normalised_slip(before, reference_rebound(m, ic.first, ic.second, o)).second);
      }
      out.push_back(std::move(c));
    }
  }
  return out;
}

}  // namespace bedtwin::dem
