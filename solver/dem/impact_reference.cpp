#include "solver/dem/impact_reference.h"

#include "solver/dem/contact_law.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::dem {

namespace {

constexpr int kN = 8;
using State = std::array<double, kN>;  // δ, δ̇, ξ, v₁, ω₁, v₂, ω₂, ∫F_n⁺ dt
enum { kOverlap, kRate, kHistory, kV1, kW1, kV2, kW2, kCompressive };

struct Mode {
  bool slip = false;
  double s = 0.0;  // sliding direction of ξ (±1) while slipping
};

struct Model {
  const ObliqueImpact& p;
  double cone;  // c = μ E*/(6 G*): |ξ| ≤ c δ (elastic)
  double tiny;  // overlaps below this are the separation's rounding, not a cone to slide on

  bool damped() const { return p.beta < 0.0; }
  double normal_stiffness(double d) const { return 2.0 * p.e_star * std::sqrt(p.r_star * std::max(d, 0.0)); }
  double tangential_stiffness(double d) const { return 8.0 * p.g_star * std::sqrt(p.r_star * std::max(d, 0.0)); }
  double normal_dashpot(double d) const { return restitution_damping(p.beta, normal_stiffness(d), p.normal_mass()); }
  double tangential_dashpot(double d) const { return normal_dashpot(d) * std::sqrt(4.0 * p.g_star / p.e_star); }
  double hertz(double d) const {
    const double o = std::max(d, 0.0);
    return 4.0 / 3.0 * p.e_star * std::sqrt(p.r_star) * o * std::sqrt(o);
  }
  double normal_force(const State& y) const {  // signed: the dashpot may pull at the end
    return damped() ? hertz(y[kOverlap]) + normal_dashpot(y[kOverlap]) * y[kRate] : hertz(y[kOverlap]);
  }
  double limit(const State& y) const { return p.mu * std::max(normal_force(y), 0.0); }
  double arm(const ImpactBody& b, double d) const {
    return p.arm_at_mid_overlap && b.radius > 0.0 ? b.radius - 0.5 * std::max(d, 0.0) : b.radius;
  }
  double slip(const State& y) const {
    return y[kV1] - arm(p.a, y[kOverlap]) * y[kW1] - y[kV2] - arm(p.b, y[kOverlap]) * y[kW2];
  }
  // The spring and dashpot force on body 1 while sticking: −S_t ξ − γ_t v_t.
  double trial_force(const State& y) const {
    const double d = y[kOverlap];
    return -tangential_stiffness(d) * y[kHistory] - (damped() ? tangential_dashpot(d) * slip(y) : 0.0);
  }
  double tangential_force(const State& y, const Mode& m) const {
    return m.slip ? -m.s * limit(y) : trial_force(y);
  }
  // The history on the limit while sliding in direction s (the spring alone carries it).
  double history_on_limit(const State& y, double s) const {
    if (!damped()) return s * cone * y[kOverlap];
    const double st = tangential_stiffness(y[kOverlap]);
    return st > 0.0 ? s * limit(y) / st : 0.0;
  }
  State rate(const State& y, const Mode& m) const {
    const double d = y[kOverlap], fn = normal_force(y);
    const double ft = tangential_force(y, m);
    // Sliding, the elastic history rides the cone; the damped one is set from the state when
    // the contact sticks again.
    const double history_rate = m.slip ? (damped() ? 0.0 : m.s * cone * y[kRate]) : slip(y);
    return {y[kRate],
            -fn * (p.a.inverse_mass + p.b.inverse_mass),
            history_rate,
            ft * p.a.inverse_mass,
            -arm(p.a, d) * ft * p.a.inverse_inertia,
            -ft * p.b.inverse_mass,
            -arm(p.b, d) * ft * p.b.inverse_inertia,
            std::max(fn, 0.0)};
  }
  State step(const State& y, double h, const Mode& m) const {
    auto axpy = [](const State& a, double f, const State& b) {
      State r;
      for (int i = 0; i < kN; ++i) r[i] = a[i] + f * b[i];
      return r;
    };
    const State k1 = rate(y, m);
    const State k2 = rate(axpy(y, 0.5 * h, k1), m);
    const State k3 = rate(axpy(y, 0.5 * h, k2), m);
    const State k4 = rate(axpy(y, h, k3), m);
    State out;
    for (int i = 0; i < kN; ++i) out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return out;
  }
  bool separated(const State& y) const { return y[kOverlap] < 0.0 && y[kRate] < 0.0; }
  // A damped contact sliding in direction s sticks again once the slip has reversed while the
  // limit is open. Where the limit closes faster than a sticking force can follow, the contact
  // then alternates between sliding for no time and sticking for ever shorter times, and where
  // such a run is cut decides digits of the rebound (impact_reference.h).
  bool sticks_again(const State& y, double s) const {
    const double v = slip(y), lim = limit(y);
    return s * v < 0.0 && lim > 0.0 && tangential_dashpot(y[kOverlap]) * std::abs(v) >= p.stick_margin * lim;
  }
  // The mode in force ends: a sticking contact reaches the limit, a sliding one falls behind
  // it (elastic: the slip falls below the cone's growth; damped: the slip reverses).
  bool mode_ends(const State& y, const Mode& m) const {
    if (m.slip) return damped() ? sticks_again(y, m.s) : m.s * slip(y) < cone * y[kRate];
    if (!(y[kOverlap] > tiny)) return false;
    return damped() ? std::abs(trial_force(y)) > limit(y) : std::abs(y[kHistory]) > cone * y[kOverlap];
  }
};

void check(const ObliqueImpact& p) {
  auto positive = [](double v, const char* what) {
    if (!(std::isfinite(v) && v > 0.0))
      throw std::invalid_argument(std::string("oblique impact: ") + what + " must be positive, got " + std::to_string(v));
  };
  positive(p.e_star, "E*");
  positive(p.g_star, "G*");
  positive(p.r_star, "R*");
  positive(p.a.inverse_mass, "1/m of body 1");
  positive(p.a.radius, "the radius of body 1");
  positive(p.vn, "the approach speed");
  for (const ImpactBody* b : {&p.a, &p.b})
    if (!(std::isfinite(b->inverse_mass) && b->inverse_mass >= 0.0 && std::isfinite(b->inverse_inertia) &&
          b->inverse_inertia >= 0.0 && std::isfinite(b->radius) && b->radius >= 0.0 && std::isfinite(b->v) &&
          std::isfinite(b->w)))
      throw std::invalid_argument("oblique impact: a body's mass, inertia, radius, velocity or spin is not valid");
  if (!(std::isfinite(p.mu) && p.mu >= 0.0)) throw std::invalid_argument("oblique impact: μ must be >= 0");
  if (!(std::isfinite(p.stick_margin) && p.stick_margin >= 0.0 && p.stick_margin < 1.0))
    throw std::invalid_argument("oblique impact: the stick margin must be in [0, 1)");
  if (!(std::isfinite(p.beta) && p.beta <= 0.0 && p.beta > -1.0))
    throw std::invalid_argument("oblique impact: the damping β must be in (−1, 0], got " + std::to_string(p.beta));
}

}  // namespace

ImpactOutcome solve_oblique_impact(const ObliqueImpact& p, int steps) {
  check(p);
  if (steps < 100) throw std::invalid_argument("oblique impact: at least 100 steps per contact time");
  // Hertz contact time (Johnson 1985, §11.4) sets the step.
  const double d_max = std::pow(15.0 * p.normal_mass() * p.vn * p.vn / (16.0 * p.e_star * std::sqrt(p.r_star)), 0.4);
  const Model model{p, p.mu * p.e_star / (6.0 * p.g_star), 1e-12 * d_max};
  const double t_hertz = 2.94328 * d_max / p.vn;
  const double h = t_hertz / steps;

  ImpactOutcome out;
  State y{0.0, p.vn, 0.0, p.a.v, p.a.w, p.b.v, p.b.w, 0.0};
  // At first touch the cone has zero width: the contact slides at once when |v_t| > c v_n
  // (elastic), or when |v_t| √(S_t/S_n) > μ v_n (damped: both forces grow as δ^{1/4}).
  const double vt = p.slip();
  const double touch_limit = model.damped() ? p.mu * p.vn / std::sqrt(4.0 * p.g_star / p.e_star) : model.cone * p.vn;
  Mode mode;
  if (std::abs(vt) > touch_limit) mode = {true, vt > 0.0 ? 1.0 : -1.0};
  (mode.slip ? out.slid : out.stuck) = true;
  out.slid_at_touch = mode.slip;

  double t = 0.0;
  auto event = [&](const State& z) { return model.separated(z) || model.mode_ends(z, mode); };
  while (true) {
    if (t > 4.0 * t_hertz) throw std::runtime_error("oblique impact: no separation within four Hertz contact times");
    State next = model.step(y, h, mode);
    if (!event(next)) {
      y = next;
      t += h;
      out.peak_tangential_force = std::max(out.peak_tangential_force, std::abs(model.tangential_force(y, mode)));
      continue;
    }
    // Bisect for the first time within the step at which an event holds.
    double lo = 0.0, hi = h;
    for (int k = 0; k < 60; ++k) {
      const double mid = 0.5 * (lo + hi);
      if (event(model.step(y, mid, mode)))
        hi = mid;
      else
        lo = mid;
    }
    y = model.step(y, hi, mode);
    t += hi;
    if (model.separated(y)) break;
    out.peak_tangential_force = std::max(out.peak_tangential_force, std::abs(model.tangential_force(y, mode)));
    // Switch: a sticking contact slides against its trial force, a sliding one sticks. Either
    // way the history is put on the limit exactly (the spring alone carries it, as the DEM's
    // step sets it), so that the bisection's last digit does not re-trigger the switch. A damped
    // contact that reaches the limit while its slip runs back slides for no time and sticks on
    // with its force less by γ_t |v_t|: the DEM's step does the same.
    const double s = mode.slip ? mode.s : (model.trial_force(y) < 0.0 ? 1.0 : -1.0);
    y[kHistory] = model.history_on_limit(y, s);
    if (mode.slip) {
      mode = {};
      out.stuck = true;
    } else {
      mode = {true, s};
      out.slid = true;
    }
    if (++out.switches > 100000) throw std::runtime_error("oblique impact: more than 100 000 switches between stick and slip");
  }
  out.vn_after = -y[kRate];
  out.vt_after = model.slip(y);
  out.a = p.a;
  out.a.v = y[kV1];
  out.a.w = y[kW1];
  out.b = p.b;
  out.b.v = y[kV2];
  out.b.w = y[kW2];
  out.normal_impulse = p.normal_mass() * (p.vn - y[kRate]);
  out.compressive_impulse = y[kCompressive];
  out.tangential_impulse = (y[kV1] - p.a.v) / p.a.inverse_mass;
  out.duration = t;
  return out;
}

}  // namespace bedtwin::dem
