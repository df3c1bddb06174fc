// Calibration virtual tests (solver/bed/calibrate): the harness against closed forms, then the
// search against the study's targets.
#include <gtest/gtest.h>

#include <algorithm>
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

#include "solver/bed/deposit.h"

TEST(Deposition, RainInLayersPlacesEveryStoneWithShortDrops) {
  // 60 stones of 20 mm on a 0.1 m square: several layers, each placed just above what settled,
  // so every stone is placed and no stone falls further than a layer (overlaps stay small).
  const auto shapes = bb::calibration_stones(8, 0.020);
  bb::CalibrationParams p;
  bedtwin::dem::MaterialTable mt;
  mt.add({"ballast", p.youngs_modulus, p.poisson_ratio, p.density});
  mt.add({"wall", p.youngs_modulus, p.poisson_ratio, 0.0});
  bedtwin::dem::Settings s;
  double rmin = 1e300;
  for (const auto& sh : shapes) rmin = std::min(rmin, sh.min_radius);
  s.dt = 0.2 * 3.14159265358979 * rmin * std::sqrt(p.density / (p.youngs_modulus / 2.5)) / (0.1631 * 0.25 + 0.8766);
  s.threads = 2;
  bedtwin::dem::DemSystem sys(mt, s);
  sys.add_plane(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 1), 1);
  for (int a = 0; a < 2; ++a) {
    sys.add_plane(Eigen::Vector3d::Zero(), Eigen::Vector3d::Unit(a), 1);
    sys.add_plane(0.1 * Eigen::Vector3d::Unit(a), -Eigen::Vector3d::Unit(a), 1);
  }
  std::vector<bedtwin::dem::PackItem> items;
  for (int k = 0; k < 60; ++k) items.push_back({&shapes[k % shapes.size()], 0.0, 0});
  bb::RainOptions o;
  o.lo = Eigen::Vector2d(0, 0);
  o.hi = Eigen::Vector2d(0.1, 0.1);
  o.layer_height = 0.04;
  o.settle_s = 0.05;
  bedtwin::dem::Rng rng(5);
  const auto r = bb::rain_in_layers(sys, items, o, rng);
  EXPECT_EQ(r.placed, 60);
  EXPECT_EQ(sys.body_count(), 60);
  EXPECT_GE(r.layers, 3);
  EXPECT_LT(sys.contact_stats().max_overlap_fraction, 0.1);
  // Everything came down inside the box.
  for (int b = 0; b < sys.body_count(); ++b) {
    EXPECT_GT(sys.body_position(b).z(), 0.0);
    EXPECT_LT(sys.body_position(b).z(), bb::top_of_spheres(sys) + 1e-9);
  }
}

TEST(Calibration, ReposeOverHeapsIsTheMeanOfHeapsOfSuccessiveSeeds) {
  // Small heaps (20 stones of 2 spheres: too few for a cone, so their angle means nothing here):
  // three heaps are the single heaps of seeds 5, 6, 7, bit for bit, and the result their mean.
  bb::CalibrationParams p;
  p.threads = 1;
  bb::ReposeOptions o;
  o.stones = 20;
  o.spheres = 2;
  o.seed = 5;
  o.heaps = 3;
  const auto r = bb::repose_test(p, o);
  ASSERT_EQ(r.trials.size(), 3u);
  ASSERT_EQ(r.detail["heaps"].size(), 3u);
  bb::ReposeOptions one = o;
  one.heaps = 1;
  one.seed = 6;
  const auto second = bb::repose_test(p, one);
  const auto& heaps = r.detail["heaps"];
  EXPECT_EQ(heaps[1]["seed"], 6);
  EXPECT_EQ(heaps[1]["heap_height_mm"].get<double>(), second.detail["heap_height_mm"].get<double>());
  EXPECT_EQ(heaps[1]["profile_mm"], second.detail["profile_mm"]);
  EXPECT_NE(heaps[0]["heap_height_mm"].get<double>(), heaps[1]["heap_height_mm"].get<double>());  // the seeds differ
  EXPECT_EQ(r.quantity.find("mean of heaps") != std::string::npos, true);
  o.heaps = 0;
  EXPECT_THROW(bb::repose_test(p, o), std::invalid_argument);
}
