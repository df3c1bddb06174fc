// The stones a flexible sleeper on a saved bed takes out of the bed (solver/coupling/set_aside.h),
// on stones placed by hand against a rigid box and the taller surface (sleeper and pad) that
// replaces it: which are taken out does not depend on a packing.
#include <gtest/gtest.h>

#include "solver/coupling/set_aside.h"
#include "solver/dem/clump.h"

using namespace bedtwin;
using dem::Vec3;

namespace {
dem::TriangleMesh box(const Vec3& lo, const Vec3& hi) {
  dem::TriangleMesh m;
  m.name = "box";
  for (int k = 0; k < 8; ++k) m.vertices.emplace_back(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
  // Two triangles a face, wound outward.
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}
}  // namespace

TEST(SetAside, StonesInTheTallerSurfacesWayAreTakenOutAndOnlyThose) {
  dem::MaterialTable t;
  dem::PairProperties p;
  p.restitution = 0.6;
  p.sliding_friction = 0.6;
  t.set_default_pair(p);
  t.add({"granite", 5e8, 0.25, 2700});
  dem::Settings s;
  s.dt = 1e-6;
  dem::DemSystem sys(t, s);
  const double r = 0.01;
  // The rigid sleeper's box, bottom at z = 0.10 and top at 0.20; the new surface over the same
  // footprint, 10 mm taller (a pad under the sleeper).
  const int rigid = sys.add_mesh(box(Vec3(-0.1, -0.05, 0.10), Vec3(0.1, 0.05, 0.20)), 0);
  const int taller = sys.add_mesh(box(Vec3(-0.1, -0.05, 0.10), Vec3(0.1, 0.05, 0.21)), 0);
  const int under = sys.add_sphere(Vec3(0.0, 0.0, 0.095), r, 0);     // under the bottom: never moved
  const int side = sys.add_sphere(Vec3(0.105, 0.0, 0.15), r, 0);     // against the side: as deep in both
  const int edge = sys.add_sphere(Vec3(0.105, 0.0, 0.205), r, 0);    // beside the old top: 2.1 mm deeper
  const int shallow = sys.add_sphere(Vec3(0.109, 0.0, 0.2015), r, 0);  // 0.12 mm deeper: under 2 % of r
  const int deeper = sys.add_sphere(Vec3(0.109, 0.0, 0.203), r, 0);    // 0.49 mm deeper: over 2 % of r
  const int inside = sys.add_sphere(Vec3(0.05, 0.0, 0.15), r, 0);    // inside, touching no face
  const dem::ClumpShape pair = dem::make_clump_shape("pair", {Vec3(-0.012, 0, 0), Vec3(0.012, 0, 0)}, {r, r});
  const int clump = sys.add_clump(pair, 0, Vec3(-0.117, 0.0, 0.205));  // one sphere at the other end's edge
  for (int k = 0; k < 4; ++k) sys.add_sphere(Vec3(-0.6 + 0.4 * k, 0.4, 0.05), r, 0);  // the rest of the bed
  const auto box_overlap = coupling::mesh_overlaps(sys, rigid, 0.10);
  EXPECT_NEAR(box_overlap[static_cast<std::size_t>(side)], 0.005, 1e-12);
  EXPECT_NEAR(box_overlap[static_cast<std::size_t>(edge)], r - std::sqrt(2.0) * 0.005, 1e-12);
  EXPECT_EQ(box_overlap[static_cast<std::size_t>(under)], 0.0);  // centre below the bottom: not counted
  const std::vector<int> way = coupling::bodies_in_the_way(sys, taller, 0.10, box_overlap);
  std::vector<int> expected{sys.sphere_body(edge), sys.sphere_body(deeper), sys.sphere_body(inside), clump};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(way, expected);
  for (int kept : {under, side, shallow}) EXPECT_EQ(std::count(way.begin(), way.end(), sys.sphere_body(kept)), 0) << "sphere " << kept;

  // Set aside: frozen, above the bed by 0.3 m or more, 0.15 m or more apart; the rest unmoved.
  double top = 0.0;
  for (int sp = 0; sp < sys.sphere_count(); ++sp) top = std::max(top, sys.sphere_position(sp).z() + sys.sphere_radius(sp));
  const Vec3 under_at = sys.sphere_position(under);
  coupling::set_aside(sys, way);
  for (std::size_t a = 0; a < way.size(); ++a) {
    EXPECT_TRUE(sys.body_frozen(way[a]));
    EXPECT_GE(sys.body_position(way[a]).z(), top + 0.3 - 1e-12);
    for (std::size_t b = 0; b < a; ++b)
      EXPECT_GE((sys.body_position(way[a]) - sys.body_position(way[b])).norm(), 0.15 - 1e-9);
  }
  EXPECT_EQ(sys.sphere_position(under), under_at);
  EXPECT_FALSE(sys.body_frozen(sys.sphere_body(side)));
}
