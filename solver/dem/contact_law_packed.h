#pragma once
// The sphere–sphere contact law with constant-torque rolling (the composed parts of
// contact_law.h: Hertz, restitution damping, Mindlin with its history turned onto the tangent
// plane and the Coulomb cap, EDEM's constant directional torque, and the energy terms) written
// on packed vectors for the hot loop of DemSystem, in two pieces:
//  - pair_roots: the square roots and divisions of many pairs at once, four to a vector
//    instruction (a vector root costs the processor what a scalar one does);
//  - cdt_sphere_pair: the rest of one pair's law, from those roots.
// tests/dem/test_contact_law.cpp holds them to the composed parts.
#include <algorithm>
#include <cmath>

#include "solver/dem/material.h"
#include "solver/dem/packed_vec3.h"

namespace bedtwin::dem::packed {

// For each pair k < n4 (a multiple of four; lanes past the last pair must hold harmless values,
// such as d2 = 1, rs = 2, mag2 = c2 = 0), from |d|², r_i + r_j, the history's |ξ|² and
// |ξ × d|²: 1/|d|, the overlap δ, √δ, δ^{1/4}, and ξ's turn factor |ξ| |d| / |ξ × d|
// (project_onto_tangent_plane_dir), or −1 where ξ lies too near d for it (within 1e-10 rad, or
// ξ = 0): the law then takes the factor from the turned vector.
inline void pair_roots(const double* __restrict__ d2, const double* __restrict__ rs,
                       const double* __restrict__ mag2, const double* __restrict__ c2,
                       double* __restrict__ inv, double* __restrict__ ov, double* __restrict__ sd,
                       double* __restrict__ q, double* __restrict__ tf, int n4) {
#ifdef BEDTWIN_PACKED_VEC3_AVX2
  const __m256d tiny = _mm256_set1_pd(1e-300), eps = _mm256_set1_pd(1e-20),
                one = _mm256_set1_pd(1.0), none = _mm256_set1_pd(-1.0);
  for (int k = 0; k < n4; k += 4) {
    const __m256d vd2 = _mm256_loadu_pd(d2 + k), vc2 = _mm256_loadu_pd(c2 + k);
    const __m256d dist = _mm256_sqrt_pd(vd2);
    _mm256_storeu_pd(inv + k, _mm256_div_pd(one, dist));
    const __m256d o = _mm256_sub_pd(_mm256_loadu_pd(rs + k), dist);
    _mm256_storeu_pd(ov + k, o);
    const __m256d s = _mm256_sqrt_pd(o);
    _mm256_storeu_pd(sd + k, s);
    _mm256_storeu_pd(q + k, _mm256_sqrt_pd(s));
    const __m256d md = _mm256_mul_pd(_mm256_loadu_pd(mag2 + k), vd2);
    const __m256d f = _mm256_sqrt_pd(_mm256_div_pd(md, _mm256_max_pd(vc2, tiny)));
    const __m256d ok = _mm256_cmp_pd(vc2, _mm256_mul_pd(eps, md), _CMP_GT_OQ);
    _mm256_storeu_pd(tf + k, _mm256_blendv_pd(none, f, ok));
  }
#else
  for (int k = 0; k < n4; ++k) {
    const double dist = std::sqrt(d2[k]);
    inv[k] = 1.0 / dist;
    const double o = rs[k] - dist;
    ov[k] = o;
    const double s = std::sqrt(o);
    sd[k] = s;
    q[k] = std::sqrt(s);
    const double md = mag2[k] * d2[k];
    tf[k] = c2[k] > 1e-20 * md ? std::sqrt(md / c2[k]) : -1.0;
  }
#endif
}

// One touching sphere pair: d = x_i − x_j, the roots above, the spheres' radii and motion, and
// the pair's constants kn = 2E*√R* and gn = −2√(5/6)β√(kn m*) (S_n = kn √δ, normal dashpot
// gn δ^{1/4}).
struct CdtPair {
  P3 d;
  double d2, hd;  // |d|², ξ·d
  double mag2, turn, inv, overlap, sqrt_d, quart_d;
  double r_i, r_j;
  P3 v_i, v_j, w_i, w_j, wu_i, wu_j;  // ω̂ = ω/|ω| (zero at rest)
  double kn, gn;
};
struct CdtPairResult {
  P3 f;         // force on i (−f on j)
  P3 t_i, t_j;  // torques on i and on j
  double dissipated, model_work;
};

// xi and st_old: the pair's tangential history and stiffness of the last step (updated).
[[gnu::always_inline]] inline CdtPairResult cdt_sphere_pair(const CdtPair& c, const PairLaw& law,
                                                            double dt, Vec3& xi_hist,
                                                            double& st_old) {
  // The history turned onto the new tangent plane, its magnitude kept.
  P3 xi = fnmadd(c.hd / c.d2, c.d, load(xi_hist));
  if (c.turn >= 0.0) {
    xi = c.turn * xi;
  } else if (c.mag2 != 0.0) {
    const double new2 = squared_norm(xi);
    if (new2 > 0.0) xi = std::sqrt(c.mag2 / new2) * xi;
  }
  const P3 n = c.inv * c.d;
  const double arm_i = c.r_i - 0.5 * c.overlap, arm_j = c.r_j - 0.5 * c.overlap;
  const P3 vrel = (c.v_i - c.v_j) - cross(fmadd(arm_j, c.w_j, arm_i * c.w_i), n);
  const double vn = dot(vrel, n);
  // Hertz with the restitution dashpot.
  const double sn = c.kn * c.sqrt_d;
  const double gn = c.gn * c.quart_d;
  const double fn = 2.0 / 3.0 * sn * c.overlap - gn * vn;
  double diss = gn * vn * vn * dt;
  const double fn_pos = std::max(fn, 0.0);
  // Mindlin's spring and dashpot, capped by Coulomb (mindlin_tangential_in_plane).
  const P3 vt = fnmadd(vn, n, vrel);
  const double st = sn * law.st_over_sn;
  const double gt = gn * law.sqrt_st_over_sn;
  const double xi2_old = squared_norm(xi);
  const double u_old = 0.5 * st * xi2_old;
  xi = fmadd(dt, vt, xi);
  P3 ft = fnmadd(gt, vt, (-st) * xi);
  const double f2 = squared_norm(ft);
  const double cap = law.mu_s * fn_pos;
  if (f2 > cap * cap) {  // sliding: the spring alone carries the capped force
    ft = (cap / std::sqrt(f2)) * ft;
    xi = st > 0.0 ? (-1.0 / st) * ft : zero();
  }
  const double u_new = 0.5 * st * squared_norm(xi);
  diss += -dot(ft, vt) * dt - (u_new - u_old);
  CdtPairResult r;
  r.model_work = 0.5 * (st - st_old) * xi2_old;
  st_old = st;
  store(xi_hist, xi);
  // Torques of the tangential force and the constant directional rolling torque −μ_r F_n R ω̂.
  const P3 nxf = cross(n, ft);
  const double ci = -law.mu_r * fn_pos * arm_i, cj = -law.mu_r * fn_pos * arm_j;
  r.f = fmadd(fn, n, ft);
  r.t_i = fmadd(ci, c.wu_i, (-arm_i) * nxf);
  r.t_j = fmadd(cj, c.wu_j, (-arm_j) * nxf);
  r.dissipated = diss - (ci * dot(c.wu_i, c.w_i) + cj * dot(c.wu_j, c.w_j)) * dt;
  return r;
}

}  // namespace bedtwin::dem::packed
