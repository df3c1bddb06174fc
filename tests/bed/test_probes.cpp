// The study's probes on a DEM system (solver/probes).
#include <gtest/gtest.h>

#include "solver/probes/probes.h"

using namespace bedtwin;
using dem::Vec3;

TEST(Probes, ForcesByDepthInAColumnCarryTheWeightAbove) {
  // Five equal spheres stacked on the floor, at rest: the contact under the k-th sphere from the
  // top carries k m g. Binned in 2r layers from the column's top, layer k (k = 1–4) holds that
  // one contact; layer 0 holds none; the floor contact (a wall) is not counted.
  dem::PairProperties p;
  p.restitution = 0.3;
  p.sliding_friction = 0.5;
  dem::MaterialTable t;
  t.set_default_pair(p);
  t.add({"granite", 5e8, 0.25, 2700});
  dem::Settings s;
  s.dt = 1e-6;
  dem::DemSystem sys(t, s);
  sys.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  const double r = 0.01;
  for (int k = 0; k < 5; ++k) sys.add_sphere(Vec3(0, 0, r + 2 * r * k + 1e-6 * k), r, 0);
  sys.run(200000);
  const double mg = sys.body_mass(0) * 9.81;
  const auto layers = probes::forces_by_depth(sys, -0.05, 0.05, -0.05, 0.05, 10 * r, 10 * r, 5);
  ASSERT_EQ(layers.size(), 5u);
  EXPECT_EQ(layers[0].contacts, 0);
  for (int k = 1; k < 5; ++k) {
    EXPECT_EQ(layers[k].contacts, 1) << "layer " << k;
    EXPECT_NEAR(layers[k].mean_N, k * mg, 1e-3 * k * mg) << "layer " << k;
    EXPECT_EQ(layers[k].max_N, layers[k].mean_N);
    EXPECT_NEAR(layers[k].depth_lo, 2 * r * k, 1e-15);
  }
  // Outside the footprint nothing is counted.
  const auto none = probes::forces_by_depth(sys, 0.02, 0.05, -0.05, 0.05, 10 * r, 10 * r, 5);
  for (const auto& l : none) EXPECT_EQ(l.contacts, 0);
  EXPECT_THROW(probes::forces_by_depth(sys, 0, 1, 0, 1, 0, 0.0, 5), std::invalid_argument);
}
