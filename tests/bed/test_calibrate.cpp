// Calibration virtual tests (solver/bed/calibrate): the harness against closed forms, then the
// search against the study's targets.
#include <gtest/gtest.h>

#include <cmath>

#include "solver/bed/calibrate.h"

namespace bb = bedtwin::bed;

namespace {
const std::vector<bedtwin::dem::ClumpShape>& stones() {
  static const auto s = bb::calibration_stones(30);
  return s;
}
}  // namespace

TEST(Calibration, TiltMeasuresCoulombFrictionOfStonesThatSlide) {
  // Coulomb: a block on a plane slides when tan θ = μ_s. Stones that rock first are excluded
  // (and counted); the rest must give μ_s within 1.5 % (detection at 5°/s).
  for (double mu : {0.5}) {
    bb::CalibrationParams p;
    p.sliding_friction = mu;
    const auto r = bb::tilt_test(p, stones());
    EXPECT_NEAR(r.value, mu, 0.015 * mu) << "mu_s " << mu;
    EXPECT_GE(r.detail["slid"].get<int>(), 8) << "mu_s " << mu;  // of 32 trials
  }
}

TEST(Calibration, DropOfOneSphereReturnsTheContactRestitution) {
  // A sphere dropped on a plate rebounds with the restitution of the Hertz contact with EDEM's
  // damping (the harness measures e = √(h/H) of the centroid): within 2 %, as the free-impact
  // case of `bedtwin verify` (Chung & Ooi 2011 test 3), with the impact resolved by a step of
  // 5 % of the Rayleigh time.
  const auto ball = bedtwin::dem::make_clump_shape("ball", {Eigen::Vector3d::Zero()}, {0.02});
  for (double e : {0.3, 0.6, 0.9}) {
    bb::CalibrationParams p;
    p.restitution = e;
    p.dt_fraction = 0.05;
    const auto r = bb::drop_test(p, {ball}, 1);
    EXPECT_NEAR(r.value, e, 0.02 * e) << "e " << e;
  }
}

TEST(Calibration, StonesReboundLessThanTheirContactRestitutionWhateverTheStiffness) {
  // Irregular stones turn part of the impact into rotation: the measured rebound is below the
  // contact's e. The reduced modulus barely matters (four times stiffer: within 0.05).
  bb::CalibrationParams p;
  const auto r = bb::drop_test(p, stones(), 10);
  EXPECT_LT(r.value, 0.9 * p.restitution);
  EXPECT_GT(r.value, 0.1);
  EXPECT_LT(std::abs(r.detail["stiffness_check"]["change"].get<double>()), 0.05);
}

TEST(Calibration, TrialsDoNotDependOnTheThreadCount) {
  bb::CalibrationParams one, two;
  one.threads = 1;
  two.threads = 2;
  EXPECT_EQ(bb::roll_test(one, stones(), 2).trials, bb::roll_test(two, stones(), 2).trials);
  EXPECT_EQ(bb::drop_test(one, stones(), 4).trials, bb::drop_test(two, stones(), 4).trials);
}

TEST(Calibration, MoreRollingFrictionStopsStonesSooner) {
  bb::CalibrationParams low, high;
  low.rolling_friction = 0.01;
  high.rolling_friction = 0.3;
  EXPECT_GT(bb::roll_test(low, stones()).value, bb::roll_test(high, stones()).value);
}

// The search against the study's targets and the tilt at the study's μ_s run as verification
// cases (bed/calibration/*), in `bedtwin verify` and in the suite's Verification tests.
