// The continuous-time reference for oblique impacts (impact_reference.h) against closed forms:
// Hertz's normal impact, rigid-body sliding throughout, and the one sticking case that has a
// closed form.
#include "solver/dem/impact_reference.h"
#include "solver/dem/material.h"
#include "solver/dem/verification.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace {

using bedtwin::dem::ObliqueImpact;
using bedtwin::dem::solve_oblique_impact;

// An alumina sphere, R = 2.55 mm, on a rigid plane (Chung & Ooi 2011, test 4).
ObliqueImpact alumina(double vn, double vt) {
  const double e = 3.8e11, nu = 0.23, rho = 4000.0, r = 2.55e-3;
  const double m = rho * 4.0 / 3.0 * M_PI * r * r * r;
  ObliqueImpact p;
  p.e_star = e / (2.0 * (1.0 - nu * nu));
  p.g_star = e / (2.0 * (1.0 + nu)) / (2.0 * (2.0 - nu));
  p.r_star = r;
  p.mu = 0.092;
  p.a = {1.0 / m, 1.0 / (0.4 * m * r * r), r, vt, 0.0};  // the plane: b all zero
  p.vn = vn;
  return p;
}

// 1/m_t = 1/m + R²/I = 3.5/m for a solid sphere on a plane.
double tangential_mass(const ObliqueImpact& p) { return p.normal_mass() / 3.5; }

TEST(ImpactReference, NormalImpactIsHertzs) {
  const ObliqueImpact p = alumina(3.9, 0.0);
  const auto r = solve_oblique_impact(p);
  const double d = std::pow(15.0 * p.normal_mass() * p.vn * p.vn / (16.0 * p.e_star * std::sqrt(p.r_star)), 0.4);
  // t_c = k δ_max / v with k = 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx = 0.8 Γ(2/5) Γ(1/2) / Γ(9/10)
  // (Johnson 1985, §11.4).
  const double k = 0.8 * std::tgamma(0.4) * std::sqrt(M_PI) / std::tgamma(0.9);
  EXPECT_NEAR(r.duration, k * d / p.vn, 1e-7 * r.duration);
  EXPECT_NEAR(r.vn_after, p.vn, 1e-10 * p.vn);  // elastic
  EXPECT_EQ(r.vt_after, 0.0);
  EXPECT_EQ(r.switches, 0);
}

TEST(ImpactReference, SlidingThroughoutIsRigidBodyTheory) {
  // Gross sliding: F_t = −μ F_n at every instant, so J_t = −μ J_n and J_n = 2 m* v_n.
  const ObliqueImpact p = alumina(1.0, 3.0);
  const auto r = solve_oblique_impact(p);
  EXPECT_TRUE(r.slid);
  EXPECT_FALSE(r.stuck);
  EXPECT_NEAR(r.normal_impulse, 2.0 * p.normal_mass() * p.vn, 1e-10 * r.normal_impulse);
  EXPECT_NEAR(r.tangential_impulse, -p.mu * r.normal_impulse, 1e-10 * r.normal_impulse);
  EXPECT_NEAR(r.vt_after, p.slip() - 2.0 * p.mu * p.vn * 3.5, 1e-10 * p.slip());
}

TEST(ImpactReference, MatchedStiffnessSticksAndReversesTheSlip) {
  // With S_t/m_t = F_n/(δ m*), i.e. G* = E* m_t/(6 m*), the sticking history obeys the same
  // equation as the overlap with the same start, so ξ(t) = (v_t/v_n) δ(t): it stays inside the
  // cone when v_t/v_n < c = μ m*/m_t, and the slip leaves exactly reversed, v_t' = −v_t.
  ObliqueImpact p = alumina(2.0, 0.0);
  p.g_star = p.e_star * tangential_mass(p) / (6.0 * p.normal_mass());
  p.mu = 0.3;
  p.a.v = 0.5 * p.mu * 3.5 * p.vn;
  const auto r = solve_oblique_impact(p);
  EXPECT_TRUE(r.stuck);
  EXPECT_FALSE(r.slid);
  EXPECT_NEAR(r.vt_after, -p.a.v, 1e-9 * p.a.v);
  // Just outside the cone the contact slides at first touch and, in this case, throughout: the
  // margin s v_t − c δ̇ by which it slides has zero rate when S_t/m_t = F_n/(δ m*).
  p.a.v = 1.05 * p.mu * 3.5 * p.vn;
  const auto s = solve_oblique_impact(p);
  EXPECT_TRUE(s.slid);
  EXPECT_FALSE(s.stuck);
  EXPECT_NEAR(s.tangential_impulse, -p.mu * s.normal_impulse, 1e-9 * s.normal_impulse);
}

TEST(ImpactReference, SmallAnglesStickLargeOnesSlide) {
  // Alumina at 3.9 m/s: at 2.9° from the normal v_t/v_n = 0.05 is inside the cone c = 0.0705,
  // so the contact sticks, and slides only at the very end as the cone closes with the overlap;
  // at 69° it slides throughout and leaves as rigid-body theory says.
  const auto small = solve_oblique_impact(alumina(3.9 * std::cos(0.05), 3.9 * std::sin(0.05)));
  EXPECT_TRUE(small.stuck);
  EXPECT_EQ(small.switches, 1);
  const auto large = solve_oblique_impact(alumina(3.9 * std::cos(1.2), 3.9 * std::sin(1.2)));
  EXPECT_FALSE(large.stuck);
  EXPECT_NEAR(large.vt_after, 3.9 * std::sin(1.2) - 2.0 * 0.092 * 3.9 * std::cos(1.2) * 3.5, 1e-9);
}

TEST(ImpactReference, ConvergesWithTheStep) {
  // A case that slides, sticks and slides again: halving the step changes nothing that matters.
  const ObliqueImpact p = alumina(3.9 * std::cos(0.3), 3.9 * std::sin(0.3));
  const auto a = solve_oblique_impact(p, 20000), b = solve_oblique_impact(p, 40000);
  EXPECT_EQ(a.switches, 2);
  EXPECT_EQ(b.switches, 2);
  EXPECT_NEAR(a.peak_tangential_force, b.peak_tangential_force, 1e-6 * a.peak_tangential_force);
  EXPECT_NEAR(a.vt_after, b.vt_after, 1e-9 * 3.9);
  EXPECT_NEAR(a.duration, b.duration, 1e-9 * a.duration);
}

TEST(ImpactReference, RefusesImpossibleInput) {
  ObliqueImpact p = alumina(0.0, 1.0);
  try {
    solve_oblique_impact(p);
    FAIL() << "a zero approach speed was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("approach speed"), std::string::npos) << e.what();
  }
  p = alumina(1.0, 1.0);
  p.g_star = -1.0;
  EXPECT_THROW(solve_oblique_impact(p), std::invalid_argument);
}

}  // namespace

namespace {

TEST(ImpactCurves, TheDemFollowsTheReferenceAcrossEverySweepAndTheSlipReversesInBetween) {
  // The figure `bedtwin verify --plots DIR` draws: per test and material the rebound slip ratio
  // against the incident one. The DEM's points lie on the reference (to 2e-3 of the largest
  // ratio of the curve); between sticking (small slips) and gross sliding (large) the slip
  // leaves reversed, as in Maw, Barber & Fawcett's (1976) curves.
  const auto curves = bedtwin::dem::chung_ooi_curves(30);
  ASSERT_EQ(curves.size(), 10u);  // tests 4–8, two materials each (elastic)
  for (const auto& c : curves) {
    SCOPED_TRACE(c.test + " " + c.material);
    ASSERT_EQ(c.reference_x.size(), 30u);
    ASSERT_EQ(c.dem_x.size(), c.reference_at_dem_y.size());
    double scale = 0.0, lowest = 0.0;
    for (std::size_t k = 0; k < c.reference_y.size(); ++k) {
      scale = std::max(scale, std::abs(c.reference_y[k]));
      lowest = std::min(lowest, c.reference_y[k]);
      if (k > 0) {
        EXPECT_GT(c.reference_x[k], c.reference_x[k - 1]);
      }
    }
    for (std::size_t k = 0; k < c.dem_x.size(); ++k)
      EXPECT_NEAR(c.dem_y[k], c.reference_at_dem_y[k], 2e-3 * scale) << "at v_t/v_n = " << c.dem_x[k];
    EXPECT_LT(lowest, -0.1);                 // reversed in the stick–slip range
    EXPECT_GT(c.reference_y.front(), 0.0);  // kept when it sticks nearly throughout
    EXPECT_GT(c.reference_y.back(), 1.0);   // kept, and large, when it slides throughout
  }
}

}  // namespace

namespace {

using bedtwin::dem::ObliqueImpact;
using bedtwin::dem::solve_oblique_impact;

ObliqueImpact damped_alumina(double vn, double vt, double e) {
  ObliqueImpact p = alumina(vn, vt);
  p.beta = bedtwin::dem::restitution_beta(e);
  return p;
}

TEST(ImpactReference, DampedRestitutionDoesNotDependOnTheImpactSpeed) {
  // With the dashpot ∝ √(S_n m*) ∝ δ^{1/4} the equation of the normal motion scales out the
  // impact speed (Tsuji, Tanaka & Ishida 1992), so the rebound ratio is the same at 0.2 and
  // 5 m/s; and it is EDEM's target e to the 2 % the DEM's restitution case allows.
  const auto slow = solve_oblique_impact(damped_alumina(0.2, 0.0, 0.5));
  const auto fast = solve_oblique_impact(damped_alumina(5.0, 0.0, 0.5));
  EXPECT_NEAR(slow.vn_after / 0.2, fast.vn_after / 5.0, 1e-7);
  EXPECT_NEAR(fast.vn_after / 5.0, 0.5, 0.02 * 0.5);
  // The force turns attractive before the overlap closes: the compressive impulse exceeds the
  // net one, by 1.3 % here.
  EXPECT_GT(fast.compressive_impulse, 1.005 * fast.normal_impulse);
  EXPECT_LT(fast.compressive_impulse, 1.05 * fast.normal_impulse);
}

TEST(ImpactReference, DampedSlidingThroughoutTakesMuOfTheCompressiveImpulse) {
  // Gross sliding with damping: F_t = −μ max(F_n, 0) throughout, so J_t = −μ ∫F_n⁺ dt, and the
  // slip falls by 3.5 J_t/m for a solid sphere on a plane.
  const ObliqueImpact p = damped_alumina(1.0, 3.0, 0.5);
  const auto r = solve_oblique_impact(p);
  EXPECT_TRUE(r.slid_at_touch);
  EXPECT_FALSE(r.stuck);
  EXPECT_NEAR(r.tangential_impulse, -p.mu * r.compressive_impulse, 1e-9 * r.compressive_impulse);
  EXPECT_NEAR(r.vt_after, p.slip() + 3.5 * r.tangential_impulse * p.a.inverse_mass, 1e-9 * p.slip());
}

TEST(ImpactReference, DampedContactSlidesAtTouchAboveItsLimitRatio) {
  // At first touch both the dashpot's trial force γ_t v_t and the limit μ γ_n v_n grow as
  // δ^{1/4}: the contact slides at once when v_t/v_n > μ/√(S_t/S_n) = μ √(E*/(4 G*)).
  const ObliqueImpact base = damped_alumina(3.9, 0.0, 0.5);
  const double ratio = base.mu * std::sqrt(base.e_star / (4.0 * base.g_star));
  const auto below = solve_oblique_impact(damped_alumina(3.9, 0.97 * ratio * 3.9, 0.5));
  const auto above = solve_oblique_impact(damped_alumina(3.9, 1.03 * ratio * 3.9, 0.5));
  EXPECT_FALSE(below.slid_at_touch);
  EXPECT_TRUE(above.slid_at_touch);
  EXPECT_FALSE(above.stuck && above.switches == 0);
}

TEST(ImpactReference, DampedConvergesWithTheStep) {
  // The dashpot's δ^{1/4} is not smooth at touch and separation, so Runge–Kutta converges there
  // at a lower order than 4: halving the step moves the rebound by 2e-7 of the impact speed
  // (measured; checked to 1e-6), far below the DEM sweeps' tolerance of 5e-4.
  const ObliqueImpact p = damped_alumina(3.9 * std::cos(0.3), 3.9 * std::sin(0.3), 0.5);
  const auto a = solve_oblique_impact(p, 20000), b = solve_oblique_impact(p, 40000);
  EXPECT_EQ(a.switches, b.switches);
  EXPECT_NEAR(a.vt_after, b.vt_after, 1e-6 * 3.9);
  EXPECT_NEAR(a.vn_after, b.vn_after, 1e-6 * 3.9);
  EXPECT_NEAR(a.peak_tangential_force, b.peak_tangential_force, 1e-6 * a.peak_tangential_force);
}

TEST(ImpactReference, DampedRefusesABetaOutOfRange) {
  ObliqueImpact p = damped_alumina(1.0, 1.0, 0.5);
  p.beta = 0.1;
  EXPECT_THROW(solve_oblique_impact(p), std::invalid_argument);
}

}  // namespace

namespace {

TEST(ImpactReference, DampedRunsOfSwitchesAreNotDecidedToTheLastDigits) {
  // At 25° alumina (damped) slides on a limit that closes faster than a sticking force can
  // follow, and stick and slip alternate: cutting that run earlier moves the rebound spin by
  // about 5e-4 of the impact speed. At 20° there is no such run and the cut changes nothing.
  auto spin_change = [](double deg) {
    const double th = deg * M_PI / 180.0;
    ObliqueImpact p = damped_alumina(3.9 * std::cos(th), 3.9 * std::sin(th), 0.5);
    p.arm_at_mid_overlap = true;
    const auto a = solve_oblique_impact(p);
    p.stick_margin = 1e-9;
    const auto b = solve_oblique_impact(p);
    return p.a.radius * std::abs(a.a.w - b.a.w) / 3.9;
  };
  EXPECT_GT(spin_change(25.0), 1e-4);
  EXPECT_LT(spin_change(20.0), 1e-7);
}

}  // namespace
