// Each part of the contact law alone, against its formula.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "solver/dem/contact_law.h"
#include "solver/dem/contact_law_packed.h"
#include "solver/dem/material.h"

using namespace bedtwin::dem;

TEST(ContactLaw, HertzForceMatchesClosedForm) {
  const double e = 1e9, r = 0.01, d = 1e-4;
  EXPECT_NEAR(hertz_force(e, r, d), 4.0 / 3.0 * e * std::sqrt(r) * std::pow(d, 1.5), 1e-9);
  EXPECT_NEAR(hertz_energy(e, r, d), 8.0 / 15.0 * e * std::sqrt(r) * std::pow(d, 2.5), 1e-12);
}

TEST(ContactLaw, RestitutionBetaIsEdemFormula) {
  EXPECT_DOUBLE_EQ(restitution_beta(1.0), 0.0);
  const double le = std::log(0.6);
  EXPECT_NEAR(restitution_beta(0.6), le / std::sqrt(le * le + std::numbers::pi * std::numbers::pi), 1e-15);
  EXPECT_THROW(restitution_beta(0.0), std::invalid_argument);
  EXPECT_THROW(restitution_beta(1.2), std::invalid_argument);
}

TEST(ContactLaw, DampingCoefficientIsPositiveAndScales) {
  const double b = restitution_beta(0.5);
  const double c = restitution_damping(b, 4e5, 0.01);
  EXPECT_NEAR(c, 2.0 * std::sqrt(5.0 / 6.0) * -b * std::sqrt(4e5 * 0.01), 1e-12);
  EXPECT_GT(c, 0.0);
}

TEST(ContactLaw, EffectiveModuliFollowHertzMindlin) {
  MaterialTable t;
  t.add({"a", 7e10, 0.3, 2700});
  t.add({"b", 2e11, 0.25, 7800});
  const auto& l = t.law(0, 1);
  EXPECT_NEAR(l.e_star, 1.0 / ((1 - 0.09) / 7e10 + (1 - 0.0625) / 2e11), 1.0);
  const double ga = 7e10 / 2.6, gb = 2e11 / 2.5;
  EXPECT_NEAR(l.g_star, 1.0 / ((2 - 0.3) / ga + (2 - 0.25) / gb), 1.0);
}

TEST(ContactLaw, PairTableKeepsPairsApart) {
  MaterialTable t;
  t.add({"ballast", 5e8, 0.25, 2700});
  t.add({"sleeper", 3.6e10, 0.2, 2500});
  t.add({"pad", 5e6, 0.45, 1100});
  PairProperties bs;
  bs.sliding_friction = 0.7;
  t.set_pair(0, 1, bs);
  PairProperties bp;
  bp.sliding_friction = 0.9;
  t.set_pair(0, 2, bp);
  EXPECT_DOUBLE_EQ(t.law(1, 0).mu_s, 0.7);
  EXPECT_DOUBLE_EQ(t.law(2, 0).mu_s, 0.9);
  EXPECT_DOUBLE_EQ(t.law(0, 0).mu_s, PairProperties{}.sliding_friction);
  t.add({"base", 3e10, 0.2, 0});  // adding a material keeps explicit pairs
  EXPECT_DOUBLE_EQ(t.law(0, 2).mu_s, 0.9);
}

TEST(ContactLaw, TangentialSticksBelowCoulombLimit) {
  Vec3 xi = Vec3::Zero();
  const Vec3 n(0, 0, 1), vt(0.01, 0, 0);
  const auto r = mindlin_tangential(xi, n, vt, 1e-4, 1e5, 1e5, 0.0, 10.0);
  EXPECT_NEAR(xi.x(), 1e-6, 1e-18);
  EXPECT_NEAR(r.force.x(), -0.1, 1e-12);
}

TEST(ContactLaw, TangentialSlidesAtCoulombLimit) {
  Vec3 xi(1e-3, 0, 0);
  const Vec3 n(0, 0, 1), vt(0.01, 0.0, 0);
  const auto r = mindlin_tangential(xi, n, vt, 1e-4, 1e5, 1e5, 50.0, 2.0);
  EXPECT_NEAR(r.force.norm(), 2.0, 1e-12);
  EXPECT_NEAR((-1e5 * xi - r.force).norm(), 0.0, 1e-12);  // spring alone carries the cap
  EXPECT_GT(r.dissipated, 0.0);
}

TEST(ContactLaw, HistoryRotatesOntoTangentPlaneKeepingMagnitude) {
  Vec3 h(1.0, 0.0, 0.0);
  const Vec3 n = Vec3(0.3, 0.0, 1.0).normalized();
  project_onto_tangent_plane(h, n);
  EXPECT_NEAR(h.dot(n), 0.0, 1e-15);
  EXPECT_NEAR(h.norm(), 1.0, 1e-15);
}

// The turn from an unnormalised centre difference (the sphere pairs' form) is the same turn:
// in the plane, magnitude kept, and equal to the unit-normal form to rounding, for histories
// from nearly in the plane to nearly along the normal and for centre distances of 1 mm to 1 m.
TEST(ContactLaw, HistoryTurnFromCentreDifferenceMatchesUnitNormalForm) {
  const double tilts[] = {1e-6, 1e-3, 0.1, 0.7, 1.4};  // angle of h out of the plane, rad
  const double scales[] = {1e-3, 0.05, 1.0};
  for (double tilt : tilts)
    for (double s : scales) {
      const Vec3 d = s * Vec3(0.3, -0.2, 0.9);
      const Vec3 n = d.normalized();
      const Vec3 t = n.cross(Vec3(1.0, 0.0, 0.0)).normalized();
      const Vec3 h0 = 2e-5 * (std::cos(tilt) * t + std::sin(tilt) * n);
      Vec3 a = h0, b = h0;
      project_onto_tangent_plane(a, n);
      project_onto_tangent_plane_dir(b, d, d.squaredNorm());
      EXPECT_NEAR(b.dot(n) / h0.norm(), 0.0, 1e-15) << "tilt " << tilt << ", |d| " << s;
      EXPECT_NEAR(b.norm() / h0.norm(), 1.0, 1e-14) << "tilt " << tilt << ", |d| " << s;
      EXPECT_NEAR((b - a).norm() / h0.norm(), 0.0, 1e-14) << "tilt " << tilt << ", |d| " << s;
    }
  // Nearly along d (1e-3 and 1e-12 rad off it): the subtraction cancels, the magnitude is still
  // kept (to about 1e-16 over the angle, and from the computed vector below 1e-10 rad). At
  // 1e-12 rad what is left in the plane is rounding, as with the unit-normal form: only its
  // magnitude is checked.
  const double offs[] = {1e-3, 1e-12};
  for (double off : offs) {
    const Vec3 d(0.3, -0.2, 0.9), n = d.normalized();
    const Vec3 t = n.cross(Vec3(1.0, 0.0, 0.0)).normalized();
    Vec3 h = 2e-5 * (std::sin(off) * t + std::cos(off) * n);
    project_onto_tangent_plane_dir(h, d, d.squaredNorm());
    EXPECT_NEAR(h.norm() / 2e-5, 1.0, 1e-12) << "off " << off;
    if (off > 1e-10) {
      EXPECT_NEAR(h.dot(n) / 2e-5, 0.0, 1e-12) << "off " << off;
    }
  }
  Vec3 zero = Vec3::Zero();
  project_onto_tangent_plane_dir(zero, Vec3(0.0, 0.0, 0.01), 1e-4);
  EXPECT_EQ(zero, Vec3::Zero());
}

TEST(ContactLaw, ConstantTorqueRollingOpposesSpin) {
  const Vec3 w_unit(0, 1, 0);
  const Vec3 t = rolling_cdt(0.03, 10.0, 0.01, w_unit);
  EXPECT_NEAR(t.y(), -0.03 * 10.0 * 0.01, 1e-15);
  EXPECT_EQ(rolling_cdt(0.03, 10.0, 0.01, Vec3::Zero()), Vec3::Zero());
}

TEST(ContactLaw, EpsdTorqueIsCappedAtMuRRFn) {
  Vec3 mr = Vec3::Zero();
  double diss = 0, work = 0;
  const Vec3 n(0, 0, 1), wr(0, 100, 0);
  Vec3 m = Vec3::Zero();
  for (int k = 0; k < 1000; ++k) m = rolling_epsd(mr, n, wr, 1e-4, 50.0, 50.0, 0.0, 0.003, diss, work);
  EXPECT_NEAR(m.norm(), 0.003, 1e-15);
  EXPECT_LT(m.y(), 0.0);
  EXPECT_GT(diss, 0.0);
}

TEST(ContactLaw, KernelStiffnessRatiosFollowFromTheParts) {
  // The kernel takes S_t = S_n · 4G*/E* and the tangential dashpot = normal · √(S_t/S_n).
  MaterialTable t;
  t.add({"a", 5e8, 0.25, 2700});
  t.add({"b", 3e10, 0.2, 2500});
  const PairLaw& l = t.law(0, 1);
  const double r = 0.007, d = 3e-5, m = 0.02;
  const double sn = hertz_stiffness(l.e_star, r, d), st = mindlin_stiffness(l.g_star, r, d);
  EXPECT_NEAR(st, sn * l.st_over_sn, 1e-9 * st);
  EXPECT_NEAR(restitution_damping(l.beta, st, m), restitution_damping(l.beta, sn, m) * l.sqrt_st_over_sn, 1e-12);
}

// The sphere-pair law of the force loop on four pairs at once (contact_law_packed.h) against
// the composed parts above, on random touching pairs of ballast-size spheres, four different
// ones to a call: forces, torques and the turned history within 1e-11 of their magnitude, the
// energy terms within 1e-9 of the energy the step moves. Both the sticking and the sliding
// branch, and fresh contacts (no history), occur, mixed within the calls.
TEST(ContactLaw, FourLaneSpherePairLawMatchesTheComposedParts) {
  using packed::load;
  MaterialTable t;
  t.add({"ballast", 5e8, 0.25, 2700});
  PairProperties pp;
  pp.restitution = 0.6;
  pp.sliding_friction = 0.4;
  pp.rolling_friction = 0.03;
  pp.rolling = RollingModel::kConstantTorque;
  t.set_default_pair(pp);
  const PairLaw& law = t.law(0, 0);
  const double dt = 1.4e-5;
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  auto vec = [&](double scale) -> Vec3 { return Vec3(u(rng), u(rng), u(rng)) * scale; };
  auto unit = [&] {
    Vec3 v;
    do v = vec(1.0);
    while (v.squaredNorm() < 0.01 || v.squaredNorm() > 1.0);
    return Vec3(v.normalized());
  };
  struct Case {
    double ri, rj, overlap, m_i, m_j, r_star, m_star, st_old;
    Vec3 n, d, vi, vj, wi, wj, xi;
  };
  int sliding = 0, sticking = 0, fresh = 0;
  for (int call = 0; call < 1000; ++call) {
    Case cs[4];
    for (int l = 0; l < 4; ++l) {
      Case& c = cs[l];
      c.ri = 0.0056 + 0.0056 * u01(rng);
      c.rj = 0.0056 + 0.0056 * u01(rng);
      c.overlap = std::pow(10.0, -7.0 + 3.0 * u01(rng));
      c.n = unit();
      c.d = (c.ri + c.rj - c.overlap) * c.n;
      c.m_i = 2700.0 * 4.0 / 3.0 * std::numbers::pi * c.ri * c.ri * c.ri;
      c.m_j = 2700.0 * 4.0 / 3.0 * std::numbers::pi * c.rj * c.rj * c.rj;
      c.r_star = c.ri * c.rj / (c.ri + c.rj);
      c.m_star = c.m_i * c.m_j / (c.m_i + c.m_j);
      c.vi = vec(0.05);
      c.vj = vec(0.05);
      c.wi = vec(5.0);
      c.wj = vec(5.0);
      // A history from the last step: tangent to a normal tilted by up to 0.01 rad, or none.
      c.xi = Vec3::Zero();
      if ((4 * call + l) % 8 != 0) {
        const Vec3 n_old = (c.n + vec(0.01)).normalized();
        c.xi = vec(std::pow(10.0, -7.0 + 2.0 * u01(rng)));
        c.xi -= c.xi.dot(n_old) * n_old;
      } else {
        ++fresh;
      }
      c.st_old = mindlin_stiffness(law.g_star, c.r_star, c.overlap * (0.5 + u01(rng)));
    }
    // Four lanes, one case each.
    packed::CdtPairs4 in;
    const auto lanes3 = [&](auto get) {
      return packed::from_rows(load(get(cs[0])), load(get(cs[1])), load(get(cs[2])), load(get(cs[3])));
    };
    const auto lanes1 = [&](auto get) { return packed::lanes(get(cs[0]), get(cs[1]), get(cs[2]), get(cs[3])); };
    in.d = lanes3([](const Case& c) { return c.d; });
    in.d2 = lanes1([](const Case& c) { return c.d.squaredNorm(); });
    in.xi = lanes3([](const Case& c) { return c.xi; });
    in.st_old = lanes1([](const Case& c) { return c.st_old; });
    in.r_i = lanes1([](const Case& c) { return c.ri; });
    in.r_j = lanes1([](const Case& c) { return c.rj; });
    in.dv = lanes3([](const Case& c) { return Vec3(c.vi - c.vj); });
    in.w_i = lanes3([](const Case& c) { return c.wi; });
    in.w_j = lanes3([](const Case& c) { return c.wj; });
    in.wu_i = lanes3([](const Case& c) { return Vec3(c.wi.normalized()); });
    in.wu_j = lanes3([](const Case& c) { return Vec3(c.wj.normalized()); });
    in.m_i = lanes1([](const Case& c) { return c.m_i; });
    in.m_j = lanes1([](const Case& c) { return c.m_j; });
    const packed::CdtPairs4Result r = packed::cdt_sphere_pairs4(in, packed::cdt_law4(law, law, law, law), dt);
    packed::P3 f4[4], ti4[4], tj4[4], xi4[4];
    packed::to_rows(r.f, f4);
    packed::to_rows(r.t_i, ti4);
    packed::to_rows(r.t_j, tj4);
    packed::to_rows(r.xi, xi4);

    for (int l = 0; l < 4; ++l) {
      const Case& c = cs[l];
      // Composed parts, from the overlap as the centres give it.
      const double ri = c.ri, rj = c.rj;
      const Vec3& n = c.n;
      const double ov_d = (ri + rj) - c.d.norm();
      Vec3 xi_ref = c.xi;
      project_onto_tangent_plane(xi_ref, n);
      const double arm_i = ri - 0.5 * ov_d, arm_j = rj - 0.5 * ov_d;
      const Vec3 vrel = c.vi - c.vj - (arm_i * c.wi + arm_j * c.wj).cross(n);
      const double vn = vrel.dot(n);
      const double sn = hertz_stiffness(law.e_star, c.r_star, ov_d);
      const double gn = restitution_damping(law.beta, sn, c.m_star);
      const double fn = hertz_force(law.e_star, c.r_star, ov_d) - gn * vn;
      const double fn_pos = std::max(fn, 0.0);
      const Vec3 vt = vrel - vn * n;
      const double st = mindlin_stiffness(law.g_star, c.r_star, ov_d);
      const double gt = restitution_damping(law.beta, st, c.m_star);
      const double xi_turned2 = xi_ref.squaredNorm();
      const TangentialResult tr =
          mindlin_tangential_in_plane(xi_ref, vt, dt, st, c.st_old, gt, law.mu_s * fn_pos);
      const bool slides = (-st * (xi_ref - vt * dt) - gt * vt).norm() > law.mu_s * fn_pos;
      (slides ? sliding : sticking) += 1;
      const Vec3 roll_i = rolling_cdt(law.mu_r, fn_pos, arm_i, c.wi.normalized());
      const Vec3 roll_j = rolling_cdt(law.mu_r, fn_pos, arm_j, c.wj.normalized());
      const Vec3 f_ref = fn * n + tr.force;
      const Vec3 ti_ref = -arm_i * n.cross(tr.force) + roll_i;
      const Vec3 tj_ref = -arm_j * n.cross(tr.force) + roll_j;
      const double diss_ref =
          gn * vn * vn * dt + tr.dissipated - roll_i.dot(c.wi) * dt - roll_j.dot(c.wj) * dt;

      Vec3 f, ti, tj, xi_p;
      packed::store(f, f4[l]);
      packed::store(ti, ti4[l]);
      packed::store(tj, tj4[l]);
      packed::store(xi_p, xi4[l]);
      SCOPED_TRACE("call " + std::to_string(call) + " lane " + std::to_string(l));
      EXPECT_NEAR(packed::lane(r.overlap, l), c.overlap, 1e-12 * (ri + rj));
      EXPECT_LE((f - f_ref).norm(), 1e-11 * f_ref.norm());
      EXPECT_LE((ti - ti_ref).norm(), 1e-11 * ti_ref.norm() + 1e-13 * f_ref.norm() * ri);
      EXPECT_LE((tj - tj_ref).norm(), 1e-11 * tj_ref.norm() + 1e-13 * f_ref.norm() * rj);
      EXPECT_LE((xi_p - xi_ref).norm(), 1e-11 * xi_ref.norm() + 1e-22);
      EXPECT_NEAR(packed::lane(r.st, l), st, 1e-12 * st);
      const double moved = f_ref.norm() * (vrel.norm() + c.wi.norm() * ri + c.wj.norm() * rj) * dt +
                           0.5 * st * (xi_turned2 + xi_ref.squaredNorm());
      EXPECT_NEAR(packed::lane(r.dissipated, l), diss_ref, 1e-9 * moved);
      EXPECT_NEAR(packed::lane(r.model_work, l), tr.model_work, 1e-9 * moved);
    }
  }
  EXPECT_GT(sliding, 200);
  EXPECT_GT(sticking, 200);
  EXPECT_GT(fresh, 200);
}

// The history's turn in the four-lane law, at rest (no slip, so the history out is the turned
// one): its magnitude kept and its direction in the tangent plane, for histories 0.3 rad, 1e-9
// rad and 1e-12 rad off the normal (the last below 1e-10 rad, where the factor is taken from the
// turned vector, as project_onto_tangent_plane_dir does) and for none, within what the
// subtraction's cancellation leaves.
TEST(ContactLaw, FourLaneLawTurnsTheHistoryKeepingItsMagnitude) {
  using packed::load;
  MaterialTable t;
  t.add({"ballast", 5e8, 0.25, 2700});
  PairProperties pp;
  pp.rolling = RollingModel::kConstantTorque;
  t.set_default_pair(pp);
  const PairLaw& law = t.law(0, 0);
  const Vec3 d(0.003, -0.011, 0.0072);
  const Vec3 side = d.cross(Vec3(0.0, 0.0, 1.0)).normalized();
  const Vec3 along = d.normalized();
  const double tilt[4] = {0.3, -1.0, 1e-12, 1e-9};  // −1: no history
  Vec3 h[4];
  for (int k = 0; k < 4; ++k)
    h[k] = tilt[k] < 0.0 ? Vec3::Zero()
                         : Vec3(2e-9 * (std::cos(tilt[k]) * along + std::sin(tilt[k]) * side));
  packed::CdtPairs4 in;
  const packed::D4 zero = packed::set1(0.0);
  const packed::V4x3 still{zero, zero, zero};
  in.d = packed::from_rows(load(d), load(d), load(d), load(d));
  in.d2 = packed::set1(d.squaredNorm());
  in.xi = packed::from_rows(load(h[0]), load(h[1]), load(h[2]), load(h[3]));
  in.st_old = packed::set1(1e6);
  in.r_i = in.r_j = packed::set1(0.5 * d.norm() + 5e-6);  // an overlap of 10 µm
  in.dv = in.w_i = in.w_j = in.wu_i = in.wu_j = still;
  in.m_i = in.m_j = packed::set1(0.01);
  const packed::CdtPairs4Result r = packed::cdt_sphere_pairs4(in, packed::cdt_law4(law, law, law, law), 1e-5);
  packed::P3 xi4[4];
  packed::to_rows(r.xi, xi4);
  for (int k = 0; k < 4; ++k) {
    SCOPED_TRACE("lane " + std::to_string(k));
    Vec3 xi;
    packed::store(xi, xi4[k]);
    // h − (h·d/d²) d cancels to about 1e-16 |h| in each component, which the turn then scales
    // by 1/sin(tilt); the vector form (lane 2) sets the magnitude from the computed vector.
    const double s = k == 1 ? 1.0 : std::sin(tilt[k]);
    const double mag_tol = k == 2 ? 1e-14 : std::max(1e-14, 1e-15 / s);
    EXPECT_NEAR(xi.norm(), h[k].norm(), mag_tol * h[k].norm());
    EXPECT_LE(std::abs(xi.dot(along)), 4e-16 / s * h[k].norm());
    EXPECT_NEAR(packed::lane(r.overlap, k), 1e-5, 1e-17);
  }
  EXPECT_EQ(packed::lane(r.dissipated, 1), 0.0);
}
