// Each part of the contact law alone, against its formula.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "solver/dem/contact_law.h"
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
