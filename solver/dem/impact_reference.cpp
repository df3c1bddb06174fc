#include "solver/dem/impact_reference.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::dem {

namespace {

constexpr int kN = 7;
using State = std::array<double, kN>;  // δ, δ̇, ξ, v₁, ω₁, v₂, ω₂
enum { kOverlap, kRate, kHistory, kV1, kW1, kV2, kW2 };

struct Mode {
  bool slip = false;
  double s = 0.0;  // sliding direction of ξ (±1) while slipping
};

struct Model {
  const ObliqueImpact& p;
  double cone;  // c = μ E*/(6 G*): |ξ| ≤ c δ
  double tiny;  // overlaps below this are the separation's rounding, not a cone to slide on

  double normal_force(double d) const {
    const double o = std::max(d, 0.0);
    return 4.0 / 3.0 * p.e_star * std::sqrt(p.r_star) * o * std::sqrt(o);
  }
  double arm(const ImpactBody& b, double d) const {
    return p.arm_at_mid_overlap && b.radius > 0.0 ? b.radius - 0.5 * std::max(d, 0.0) : b.radius;
  }
  double slip(const State& y) const {
    return y[kV1] - arm(p.a, y[kOverlap]) * y[kW1] - y[kV2] - arm(p.b, y[kOverlap]) * y[kW2];
  }
  double tangential_force(const State& y, const Mode& m) const {
    if (m.slip) return -m.s * p.mu * normal_force(y[kOverlap]);
    return -8.0 * p.g_star * std::sqrt(p.r_star * std::max(y[kOverlap], 0.0)) * y[kHistory];
  }
  State rate(const State& y, const Mode& m) const {
    const double d = y[kOverlap], fn = normal_force(d);
    const double ft = tangential_force(y, m);
    const double history_rate = m.slip ? m.s * cone * y[kRate] : slip(y);
    return {y[kRate],
            -fn * (p.a.inverse_mass + p.b.inverse_mass),
            history_rate,
            ft * p.a.inverse_mass,
            -arm(p.a, d) * ft * p.a.inverse_inertia,
            -ft * p.b.inverse_mass,
            -arm(p.b, d) * ft * p.b.inverse_inertia};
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
  // The mode in force ends: a sticking contact reaches the cone, a sliding one falls behind it.
  bool mode_ends(const State& y, const Mode& m) const {
    if (m.slip) return m.s * slip(y) < cone * y[kRate];
    return std::abs(y[kHistory]) > cone * y[kOverlap] && y[kOverlap] > tiny;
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
  State y{0.0, p.vn, 0.0, p.a.v, p.a.w, p.b.v, p.b.w};
  // At first touch the cone has zero width: the contact slides at once when |v_t| > c v_n.
  const double vt = p.slip();
  Mode mode;
  if (std::abs(vt) > model.cone * p.vn) mode = {true, vt > 0.0 ? 1.0 : -1.0};
  (mode.slip ? out.slid : out.stuck) = true;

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
    // Switch: a sticking contact starts sliding in the direction of its history; a sliding one
    // sticks with the history it has.
    // Either way the history lies on the cone at the switch; it is put there exactly, so that
    // the bisection's last digit does not re-trigger the switch.
    const double s = mode.slip ? mode.s : (y[kHistory] > 0.0 ? 1.0 : -1.0);
    if (mode.slip) {
      mode = {};
      out.stuck = true;
    } else {
      mode = {true, s};
      out.slid = true;
    }
    y[kHistory] = s * model.cone * y[kOverlap];
    if (++out.switches > 1000) throw std::runtime_error("oblique impact: the contact chatters between stick and slip");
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
  out.tangential_impulse = (y[kV1] - p.a.v) / p.a.inverse_mass;
  out.duration = t;
  return out;
}

}  // namespace bedtwin::dem
