#pragma once
// Hertz–Mindlin (no-slip) contact law, split into parts that are each a pure function of
// the contact state: normal (Hertz), damping (EDEM restitution damping), tangential
// (Mindlin spring with history and Coulomb limit) and rolling (constant torque or EPSD).
//
// Sources:
//  - Hertz: F_n = 4/3 E* √R* δ^{3/2};  S_n = 2 E* √(R* δ)  (Johnson, Contact Mechanics, 1985).
//  - Damping: F_d = −2 √(5/6) β √(S m*) v, β = ln e/√(ln²e + π²)  (EDEM theory reference;
//    Tsuji et al. 1992 form). With this damping a Hertz contact reaches the target e exactly
//    when the normal force is allowed to become slightly attractive at the end of the impact,
//    as EDEM and LIGGGHTS do; the Coulomb limit uses max(F_n, 0).
//  - Mindlin: S_t = 8 G* √(R* δ) (Mindlin 1949, no-slip). The tangential displacement ξ is kept
//    per contact, rotated onto the current tangent plane (magnitude preserved) every step.
//  - Coulomb limit, our choice: the trial tangential force (spring plus dashpot) is compared
//    with μ_s max(F_n, 0); when it exceeds it the contact slides, ξ is rescaled so that the
//    spring alone equals the capped force and the dashpot is off (Luding 2008, MercuryDPM).
//    LIGGGHTS instead keeps spring plus dashpot equal to the cap; both give the same sliding
//    force, ours keeps the stored spring energy consistent with the force.
//  - Rolling CDT (EDEM standard): τ_i = −μ_r F_n R_i ω̂_i with the body's own angular velocity.
//  - Rolling EPSD (Ai, Chen, Rotter & Ooi 2011, Powder Technol. 206, model C):
//    k_r = 2.25 S_n μ_r² R*², incremental spring torque capped at μ_r R* F_n, optional dashpot
//    C_r = 2 η_r √(I_r k_r) active only below the cap.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross
#include <cmath>

#include "solver/dem/material.h"

namespace bedtwin::dem {

using Vec3 = Eigen::Vector3d;

inline constexpr double kTwoSqrtFiveSixths = 1.8257418583505538;  // 2 √(5/6)

// --- normal --------------------------------------------------------------------------------
inline double hertz_stiffness(double e_star, double r_star, double overlap) {
  return 2.0 * e_star * std::sqrt(r_star * overlap);
}
inline double hertz_force(double e_star, double r_star, double overlap) {
  return 2.0 / 3.0 * hertz_stiffness(e_star, r_star, overlap) * overlap;
}
// Elastic energy stored in a Hertz contact: ∫F dδ = 8/15 E* √R* δ^{5/2}.
inline double hertz_energy(double e_star, double r_star, double overlap) {
  return 0.4 * hertz_force(e_star, r_star, overlap) * overlap;
}

// --- damping -------------------------------------------------------------------------------
// Dashpot coefficient (>= 0) for a spring of tangent stiffness `stiffness`.
inline double restitution_damping(double beta, double stiffness, double m_star) {
  return -kTwoSqrtFiveSixths * beta * std::sqrt(stiffness * m_star);
}

// --- tangential ----------------------------------------------------------------------------
inline double mindlin_stiffness(double g_star, double r_star, double overlap) {
  return 8.0 * g_star * std::sqrt(r_star * overlap);
}

// Keeps a history vector in the tangent plane of normal n, preserving its magnitude.
inline void project_onto_tangent_plane(Vec3& h, const Vec3& n) {
  const double mag2 = h.squaredNorm();
  if (mag2 == 0.0) return;
  h -= h.dot(n) * n;
  const double new2 = h.squaredNorm();
  if (new2 > 0.0) h *= std::sqrt(mag2 / new2);
}

// The same for a normal given by an unnormalised direction d with |d|² = d2: h − (h·d/d2) d,
// scaled by |h| |d| / |h × d| (Lagrange's identity: |h × d|² = |h|²|d|² − (h·d)², the factor
// taken without cancellation). It needs neither |d| nor n, so it does not wait on the square
// root and the division that make n: a sphere pair's history turns while its distance is being
// taken. The subtraction itself cancels when h lies nearly along d: the kept magnitude is then
// off by about 1e-16 over the angle between them, so below 1e-10 rad (never in a contact that
// turns smoothly) the factor is taken from the computed vector instead, as the unit-normal form
// does.
inline void project_onto_tangent_plane_dir(Vec3& h, const Vec3& d, double d2) {
  const double mag2 = h.squaredNorm();
  if (mag2 == 0.0) return;
  const double hd = h.dot(d);
  const double cross2 = h.cross(d).squaredNorm();
  h -= (hd / d2) * d;
  if (cross2 > 1e-20 * mag2 * d2) {
    h *= std::sqrt(mag2 * d2 / cross2);
  } else {
    const double new2 = h.squaredNorm();
    if (new2 > 0.0) h *= std::sqrt(mag2 / new2);
  }
}

struct TangentialResult {
  Vec3 force;          // on body i
  double dissipated;   // energy dissipated this step (dashpot + slip), J
  double model_work;   // ½ (S_t − S_t,old) |ξ|²: energy the stiffness change puts into the spring
};

// ξ: tangential displacement history (updated), vt: tangential relative velocity of i w.r.t. j.
// The energy dissipated is what the force takes from the bodies, −F_t·v_t dt, less what the
// spring stores, ½ S_t (|ξ_new|² − |ξ_old|²), so the dashpot and slip are both counted.
// Mindlin's stiffness grows with the overlap, so a loaded spring gains ½ ΔS_t |ξ|² without work
// from the bodies: the no-slip model is not conservative. That term is reported on its own
// (`model_work`) so the energy balance closes. `st_old` is the stiffness of the previous step.
// `mindlin_tangential_in_plane` takes ξ already turned onto the tangent plane.
inline TangentialResult mindlin_tangential_in_plane(Vec3& xi, const Vec3& vt, double dt, double st,
                                                    double st_old, double gt,
                                                    double coulomb_limit) {
  const double xi2_old = xi.squaredNorm();
  const double u_old = 0.5 * st * xi2_old;
  xi += vt * dt;
  Vec3 ft = -st * xi - gt * vt;
  const double f2 = ft.squaredNorm();
  if (f2 > coulomb_limit * coulomb_limit) {
    // Sliding: the spring alone carries the capped force; the dashpot is off.
    ft *= coulomb_limit / std::sqrt(f2);
    xi = st > 0.0 ? Vec3(-ft / st) : Vec3::Zero();
  }
  const double u_new = 0.5 * st * xi.squaredNorm();
  return {ft, -ft.dot(vt) * dt - (u_new - u_old), 0.5 * (st - st_old) * xi2_old};
}
inline TangentialResult mindlin_tangential(Vec3& xi, const Vec3& n, const Vec3& vt, double dt,
                                           double st, double st_old, double gt,
                                           double coulomb_limit) {
  project_onto_tangent_plane(xi, n);
  return mindlin_tangential_in_plane(xi, vt, dt, st, st_old, gt, coulomb_limit);
}

// --- rolling -------------------------------------------------------------------------------
// EDEM constant directional torque on one body: −μ_r F_n R ω̂ (ω̂ = ω/|ω|, zero at rest).
inline Vec3 rolling_cdt(double mu_r, double fn, double arm, const Vec3& omega_unit) {
  return (-mu_r * fn * arm) * omega_unit;
}

// EPSD rolling torque on body i; mr is the spring torque history (updated), wr = ω_i − ω_j
// projected on the tangent plane.
// `dissipated` receives −M·ω_r dt less the change of the spring energy ½|M|²/k_r, and
// `model_work` the change of that energy caused by k_r following the overlap.
inline Vec3 rolling_epsd(Vec3& mr, const Vec3& n, const Vec3& wr, double dt, double kr,
                         double kr_old, double cr, double limit, double& dissipated,
                         double& model_work) {
  project_onto_tangent_plane(mr, n);
  const double u_old = kr > 0.0 ? 0.5 * mr.squaredNorm() / kr : 0.0;
  if (kr > 0.0 && kr_old > 0.0) model_work += 0.5 * mr.squaredNorm() * (1.0 / kr - 1.0 / kr_old);
  mr -= kr * dt * wr;
  Vec3 m = mr;
  const double m2 = mr.squaredNorm();
  if (m2 > limit * limit) {
    mr *= limit / std::sqrt(m2);
    m = mr;  // full mobilisation: dashpot off
  } else {
    m -= cr * wr;
  }
  const double u_new = kr > 0.0 ? 0.5 * mr.squaredNorm() / kr : 0.0;
  dissipated += -m.dot(wr) * dt - (u_new - u_old);
  return m;
}

}  // namespace bedtwin::dem
