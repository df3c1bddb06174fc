#pragma once
// The sphere–sphere contact law with constant-torque rolling (the composed parts of
// contact_law.h: Hertz, restitution damping, Mindlin with its history turned onto the tangent
// plane and the Coulomb cap, EDEM's constant directional torque, and the energy terms) written
// for the hot loop of DemSystem on four pairs at once, one to a lane of the vector registers
// (packed_lanes.h): cdt_sphere_pairs4. The square roots and divisions of four pairs then cost
// what one pair's do (a vector root costs the processor what a scalar one does), and the dot
// products need no horizontal sums.
// tests/dem/test_contact_law.cpp holds it to the composed parts.
#include <algorithm>
#include <cmath>

#include "solver/dem/contact_law.h"
#include "solver/dem/material.h"
#include "solver/dem/packed_lanes.h"

namespace bedtwin::dem::packed {

// Four touching sphere pairs, one to a lane: d = x_i − x_j and |d|² (as the touch test took
// it), the tangential history ξ and stiffness S_t of the last step, the spheres' radii, masses
// and motion.
struct CdtPairs4 {
  V4x3 d;
  D4 d2;
  V4x3 xi;
  D4 st_old;
  D4 r_i, r_j;
  V4x3 dv;                      // v_i − v_j
  V4x3 w_i, w_j, wu_i, wu_j;    // ω and ω̂ = ω/|ω| (zero at rest)
  D4 m_i, m_j;
};
// The laws of the four pairs, lane by lane (PairLaw's fields of the same names), and the factors
// of the normal stiffness and dashpot: S_n = (2E*) √(R* δ), g_n = (−2√(5/6)β) √(S_n m*).
struct CdtLaw4 {
  D4 mu_s, mu_r, st_over_sn, sqrt_st_over_sn;
  D4 two_e_star, damping;
};
inline CdtLaw4 cdt_law4(const PairLaw& a, const PairLaw& b, const PairLaw& c, const PairLaw& d) {
  const auto two_e = [](const PairLaw& l) { return 2.0 * l.e_star; };
  const auto damping = [](const PairLaw& l) { return -kTwoSqrtFiveSixths * l.beta; };
  if (&a == &b && &a == &c && &a == &d)
    return {set1(a.mu_s), set1(a.mu_r), set1(a.st_over_sn), set1(a.sqrt_st_over_sn), set1(two_e(a)),
            set1(damping(a))};
  return {lanes(a.mu_s, b.mu_s, c.mu_s, d.mu_s),
          lanes(a.mu_r, b.mu_r, c.mu_r, d.mu_r),
          lanes(a.st_over_sn, b.st_over_sn, c.st_over_sn, d.st_over_sn),
          lanes(a.sqrt_st_over_sn, b.sqrt_st_over_sn, c.sqrt_st_over_sn, d.sqrt_st_over_sn),
          lanes(two_e(a), two_e(b), two_e(c), two_e(d)),
          lanes(damping(a), damping(b), damping(c), damping(d))};
}
struct CdtPairs4Result {
  V4x3 f;         // force on i (−f on j)
  V4x3 t_i, t_j;  // torques on i and on j
  V4x3 xi;        // the history after the step, and its stiffness
  D4 st;
  D4 overlap;
  D4 dissipated, model_work;
};

// The law of four pairs at once.
[[gnu::always_inline]] inline CdtPairs4Result cdt_sphere_pairs4(const CdtPairs4& c, const CdtLaw4& law, double dt_s) {
  const D4 dt = set1(dt_s), half = set1(0.5), zero4 = set1(0.0);
  CdtPairs4Result r;
  // The distance and the overlap.
  const D4 dist = sqrt(c.d2);
  const D4 inv = set1(1.0) / dist;
  const D4 overlap = (c.r_i + c.r_j) - dist;
  r.overlap = overlap;
  // The history turned onto the new tangent plane, its magnitude kept
  // (project_onto_tangent_plane_dir: the factor |ξ| |d| / |ξ × d|, or from the turned vector
  // where ξ lies within 1e-10 rad of d).
  const D4 mag2 = squared_norm(c.xi), hd = dot(c.xi, c.d);
  const D4 c2 = squared_norm(cross(c.xi, c.d));
  V4x3 xi = fnmadd(hd / c.d2, c.d, c.xi);
  const D4 md = mag2 * c.d2;
  const M4 by_cross = c2 > set1(1e-20) * md;
  D4 factor = select(by_cross, sqrt(md / max(c2, set1(1e-300))), set1(1.0));
  const M4 from_vector = and_not(mag2 != zero4, by_cross);
  if (any(from_vector)) {
    const D4 new2 = squared_norm(xi);
    const M4 ok = from_vector & (new2 > zero4);
    factor = select(ok, sqrt(mag2 / select(ok, new2, set1(1.0))), factor);
  }
  xi = factor * xi;
  const V4x3 n = inv * c.d;
  const D4 arm_i = fnmadd(half, overlap, c.r_i), arm_j = fnmadd(half, overlap, c.r_j);
  const V4x3 vrel = c.dv - cross(fmadd(arm_j, c.w_j, arm_i * c.w_i), n);
  const D4 vn = dot(vrel, n);
  // Hertz with the restitution dashpot (hertz_stiffness, restitution_damping).
  const D4 r_star = c.r_i * c.r_j / (c.r_i + c.r_j), m_star = c.m_i * c.m_j / (c.m_i + c.m_j);
  const D4 sn = law.two_e_star * sqrt(r_star * overlap);
  const D4 gn = law.damping * sqrt(sn * m_star);
  const D4 fn = fnmadd(gn, vn, set1(2.0 / 3.0) * sn * overlap);
  D4 diss = gn * vn * vn * dt;
  const D4 fn_pos = max(fn, zero4);
  // Mindlin's spring and dashpot, capped by Coulomb (mindlin_tangential_in_plane).
  const V4x3 vt = fnmadd(vn, n, vrel);
  const D4 st = sn * law.st_over_sn;
  const D4 gt = gn * law.sqrt_st_over_sn;
  const D4 xi2_old = squared_norm(xi);
  const D4 u_old = half * st * xi2_old;
  xi = fmadd(dt, vt, xi);
  V4x3 ft = fnmadd(gt, vt, (-st) * xi);
  const D4 f2 = squared_norm(ft);
  const D4 cap = law.mu_s * fn_pos;
  const M4 sliding = f2 > cap * cap;
  if (any(sliding)) {  // the spring alone carries the capped force
    ft = select(sliding, (cap / sqrt(f2)) * ft, ft);
    const V4x3 xi_slide = select(st > zero4, (set1(-1.0) / st) * ft, V4x3{zero4, zero4, zero4});
    xi = select(sliding, xi_slide, xi);
  }
  const D4 u_new = half * st * squared_norm(xi);
  diss = diss - dot(ft, vt) * dt - (u_new - u_old);
  r.model_work = half * (st - c.st_old) * xi2_old;
  r.st = st;
  r.xi = xi;
  // Torques of the tangential force and the constant directional rolling torque −μ_r F_n R ω̂.
  const V4x3 nxf = cross(n, ft);
  const D4 roll = law.mu_r * fn_pos;
  const D4 ci = -(roll * arm_i), cj = -(roll * arm_j);
  r.f = fmadd(fn, n, ft);
  r.t_i = fnmadd(arm_i, nxf, ci * c.wu_i);
  r.t_j = fnmadd(arm_j, nxf, cj * c.wu_j);
  r.dissipated = diss - fmadd(ci, dot(c.wu_i, c.w_i), cj * dot(c.wu_j, c.w_j)) * dt;
  return r;
}

}  // namespace bedtwin::dem::packed
