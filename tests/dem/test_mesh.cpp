// Triangle-mesh walls: file readers, closest-point features, and a finely triangulated floor
// that must act exactly like a plane (static force, sliding with history across triangles,
// a clump landing), moving meshes and restart.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <memory>

#include "solver/dem/mesh.h"
#include "solver/dem/system.h"

using namespace bedtwin::dem;

namespace {
MaterialTable rock(double mu = 0.5, double mur = 0.0, double restitution = 0.5) {
  PairProperties p;
  p.restitution = restitution;
  p.sliding_friction = mu;
  p.rolling_friction = mur;
  MaterialTable t;
  t.set_default_pair(p);
  t.add({"rock", 1e8, 0.25, 2700});
  return t;
}
std::string tmp(const std::string& name) { return ::testing::TempDir() + "/" + name; }
}  // namespace

TEST(Mesh, AsciiStlRoundTripWeldsVertices) {
  const TriangleMesh g = make_grid_mesh(0, 1, 0, 1, 0, 4, 3);
  write_stl_ascii(g, tmp("grid.stl"));
  const TriangleMesh r = read_mesh_file(tmp("grid.stl"));
  EXPECT_EQ(r.triangles.size(), 24u);
  EXPECT_EQ(r.vertices.size(), 20u);  // (4+1)(3+1): shared corners welded
  int interior = 0;
  for (const auto& et : r.edge_tris) interior += et[1] >= 0;
  EXPECT_EQ(interior, static_cast<int>(r.edge_tris.size()) - 2 * (4 + 3));  // boundary edges = perimeter
}

TEST(Mesh, BinaryStlIsRead) {
  std::string data(80, ' ');
  const std::uint32_t n = 2;
  data.append(reinterpret_cast<const char*>(&n), 4);
  const float tris[2][12] = {{0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 0}};
  for (const auto& t : tris) {
    data.append(reinterpret_cast<const char*>(t), sizeof t);
    data.append(2, '\0');
  }
  std::ofstream(tmp("two.stl"), std::ios::binary) << data;
  const TriangleMesh m = read_stl(tmp("two.stl"));
  EXPECT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.vertices.size(), 4u);
}

TEST(Mesh, ObjPolygonsAreFannedAndErrorsNameTheLine) {
  std::ofstream(tmp("quad.obj")) << "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  EXPECT_EQ(read_obj(tmp("quad.obj")).triangles.size(), 2u);
  std::ofstream(tmp("bad.obj")) << "v 0 0 0\nv 1 0 0\nf 1 2 9\n";
  try {
    read_obj(tmp("bad.obj"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.obj:3"), std::string::npos) << e.what();
  }
}

TEST(Mesh, ClosestPointFeatures) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  auto cp = closest_point_on_triangle(Vec3(0.2, 0.2, 1), a, b, c);
  EXPECT_EQ(cp.feature, Feature::kFace);
  EXPECT_NEAR((cp.point - Vec3(0.2, 0.2, 0)).norm(), 0, 1e-15);
  cp = closest_point_on_triangle(Vec3(0.5, -1, 1), a, b, c);
  EXPECT_EQ(cp.feature, Feature::kEdge);
  EXPECT_EQ(cp.index, 0);
  cp = closest_point_on_triangle(Vec3(-1, -1, 0), a, b, c);
  EXPECT_EQ(cp.feature, Feature::kVertex);
  EXPECT_EQ(cp.index, 0);
  EXPECT_NEAR(cp.u + cp.v + cp.w, 1.0, 1e-15);
}

TEST(Mesh, RestingSphereFeelsThePlaneForceAnywhereOnAFineFloor) {
  // Over a face, exactly over an edge, and exactly over a vertex of a 20×20 grid.
  for (const Vec3& where : {Vec3(0.0123, 0.0311, 0), Vec3(0.01, 0.0137, 0), Vec3(0.01, 0.02, 0),
                           Vec3(0.0125, 0.0125, 0)}) {
    Settings s;
    s.gravity = Vec3::Zero();
    s.dt = 1e-6;
    DemSystem plane(rock(), s), mesh(rock(), s);
    const Vec3 x = where + Vec3(0, 0, 0.0099);
    plane.add_sphere(x, 0.01, 0);
    plane.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    mesh.add_sphere(x, 0.01, 0);
    mesh.add_mesh(make_grid_mesh(-0.1, 0.1, -0.1, 0.1, 0, 20, 20), 0);
    plane.step();
    mesh.step();
    EXPECT_NEAR(mesh.body_force(0).z(), plane.body_force(0).z(), 1e-12 * plane.body_force(0).z())
        << "at " << where.transpose();
    EXPECT_NEAR((mesh.mesh_force(0) + mesh.body_force(0)).norm(), 0.0, 1e-9);
  }
}

TEST(Mesh, SlidingAcrossTrianglesMatchesThePlane) {
  // A spinning sphere slides and rolls across many triangles; friction history must follow.
  Settings s;
  s.dt = 2e-6;
  DemSystem plane(rock(0.3, 0.02), s), mesh(rock(0.3, 0.02), s);
  for (DemSystem* sys : {&plane, &mesh}) sys->add_sphere(Vec3(0.001, 0.002, 0.00999), 0.01, 0, Vec3(0.8, 0.3, 0), Vec3(5, -20, 3));
  plane.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
  mesh.add_mesh(make_grid_mesh(-0.5, 0.5, -0.5, 0.5, 0, 100, 100), 0);
  for (int k = 0; k < 100; ++k) {
    plane.run(1000);
    mesh.run(1000);
    ASSERT_LT((plane.body_position(0) - mesh.body_position(0)).norm(), 1e-9) << "after " << (k + 1) * 1000 << " steps";
  }
  EXPECT_GT((plane.body_position(0) - Vec3(0.001, 0.002, 0.00999)).norm(), 0.05);  // crossed many triangles
  EXPECT_NEAR((plane.body_velocity(0) - mesh.body_velocity(0)).norm(), 0.0, 1e-7);
  EXPECT_NEAR(plane.energy().dissipated, mesh.energy().dissipated, 1e-9 * plane.energy().dissipated);
}

// The tangents a mesh load reports (for an implicit coupling) against finite differences of
// the force on the mesh: a sphere pressed 0.1 mm into a floor takes one step at rest, then one
// more with the floor shifted or moving a little. Along the normal dF/du = −S_n and
// dF/dv = −c_n; across it, while sticking, dF/dv = −(S_t Δt + c_t) (the spring grows by the
// step's slip; checked with e = 1, no dashpot, and with e = 0.5); a sliding contact reports none,
// and its force does not answer the motion.
TEST(Mesh, LoadTangentsMatchFiniteDifferences) {
  Settings s;
  s.dt = 1e-6;
  s.gravity = Vec3::Zero();
  const double r = 0.01, depth = 1e-4;
  auto force = [&](const MaterialTable& mt, double shift, const Vec3& v, DemSystem::MeshLoad* out = nullptr) {
    DemSystem sys(mt, s);
    sys.add_sphere(Vec3(0.0011, 0.0023, r - depth), r, 0);
    const TriangleMesh g = make_grid_mesh(-0.05, 0.05, -0.05, 0.05, 0, 10, 10);
    const int m = sys.add_mesh(g, 0);
    sys.step();  // at rest: the same first step for every variant
    std::vector<Vec3> x = g.vertices, xv(g.vertices.size(), v);
    for (auto& p : x) p.z() += shift;
    sys.set_mesh_vertices(m, x, xv);
    sys.step();
    const auto loads = sys.mesh_loads(m);
    EXPECT_EQ(loads.size(), 1u);
    if (out && !loads.empty()) *out = loads[0];
    return loads.empty() ? Vec3(Vec3::Zero()) : loads[0].force;
  };
  const double h = 1e-8, dv = 1e-3;
  for (const double e : {0.5, 1.0}) {
    const MaterialTable mt = rock(0.5, 0.0, e);
    DemSystem::MeshLoad l;
    const Vec3 f0 = force(mt, 0.0, Vec3::Zero(), &l);
    ASSERT_GT(l.stiffness, 0.0);
    const double kz = -(force(mt, h, Vec3::Zero()).z() - f0.z()) / h;
    EXPECT_NEAR(kz, l.stiffness, 1e-3 * l.stiffness) << "e = " << e;
    const double cz = -(force(mt, 0.0, Vec3(0, 0, dv)).z() - f0.z()) / dv;
    EXPECT_NEAR(cz, l.damping, 1e-3 * l.damping + 1e-9) << "e = " << e;
    ASSERT_GT(l.tangent_stiffness, 0.0);
    const double ct = -(force(mt, 0.0, Vec3(dv, 0, 0)).x() - f0.x()) / dv;
    const double expect_t = l.tangent_stiffness * s.dt + l.tangent_damping;
    EXPECT_NEAR(ct, expect_t, 1e-3 * expect_t) << "e = " << e;
    if (e == 1.0) {
      EXPECT_EQ(l.tangent_damping, 0.0);
    }
  }
  // Sliding: pushed sideways fast enough to pass μ_s F_n at once.
  const MaterialTable slippery = rock(0.05);
  DemSystem::MeshLoad slide;
  const Vec3 fs = force(slippery, 0.0, Vec3(1.0, 0, 0), &slide);
  EXPECT_EQ(slide.tangent_stiffness, 0.0);
  EXPECT_EQ(slide.tangent_damping, 0.0);
  EXPECT_NEAR(std::abs(fs.x()), 0.05 * std::abs(fs.z()), 1e-9 * std::abs(fs.z()));
  const double cs = -(force(slippery, 0.0, Vec3(1.0 + dv, 0, 0)).x() - fs.x()) / dv;
  EXPECT_LT(std::abs(cs), 1e-3);
}

TEST(Mesh, MovingMeshPushesAndRestartsBitwise) {
  Settings s;
  s.dt = 2e-6;
  auto build = [&] {
    DemSystem sys(rock(), s);
    sys.add_sphere(Vec3(0.003, 0.004, 0.012), 0.01, 0);
    sys.add_sphere(Vec3(0.03, 0.004, 0.012), 0.008, 0);
    const int m = sys.add_mesh(make_grid_mesh(-0.1, 0.1, -0.1, 0.1, 0, 10, 10), 0);
    sys.set_mesh_velocity(m, Vec3(0, 0, 0.2));
    return sys;
  };
  DemSystem full = build(), part = build();
  full.run(20000);
  part.run(9000);
  const std::string path = tmp("mesh.ckpt");
  part.write_checkpoint(path);
  DemSystem resumed = build();
  resumed.read_checkpoint(path);
  resumed.run(11000);
  EXPECT_EQ(resumed.body_position(0), full.body_position(0));
  EXPECT_EQ(resumed.body_velocity(1), full.body_velocity(1));
  EXPECT_GT(full.body_velocity(0).z(), 0.1);  // lifted by the rising floor
  // Energy balance with the mesh's work on the spheres.
  const auto e = full.energy();
  EXPECT_GT(e.external_work, 0.0);
}

TEST(Mesh, ARetiredMeshLetsGoAndKeepsTheCheckpointLayout) {
  // A sphere resting on a mesh floor 50 mm above a plane: the floor retired, it falls freely
  // (z drops ½ g t² in 0.05 s, before it reaches the plane) and lands on the plane; a system
  // built the same way and retired reads the checkpoint and continues bit for bit.
  Settings s;
  s.dt = 1e-6;
  auto make = [&] {
    auto sys = std::make_unique<DemSystem>(rock(), s);
    sys->add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    sys->add_sphere(Vec3(0.0123, 0.0311, 0.06), 0.01, 0);
    sys->add_mesh(make_grid_mesh(-0.1, 0.1, -0.1, 0.1, 0.05, 20, 20), 0);
    return sys;
  };
  auto a = make();
  a->run(200000);  // at rest on the floor
  const double z0 = a->body_position(0).z();
  EXPECT_NEAR(a->mesh_force(0).z(), -a->body_mass(0) * 9.81, 1e-3 * a->body_mass(0) * 9.81);
  a->retire_mesh(0);
  EXPECT_EQ(a->mesh_count(), 1);
  const int n = 50000;
  a->run(n);
  const double t = n * s.dt;
  EXPECT_NEAR(a->body_position(0).z(), z0 - 0.5 * 9.81 * t * t, 1e-6);
  EXPECT_EQ(a->mesh_force(0), Vec3::Zero());
  const std::string path = tmp("retired.ckpt");
  a->write_checkpoint(path);
  auto b = make();
  b->retire_mesh(0);
  b->read_checkpoint(path);
  a->run(400000);
  b->run(400000);
  EXPECT_EQ(a->body_position(0), b->body_position(0));
  EXPECT_NEAR(a->body_position(0).z(), 0.01, 1e-4);  // come to rest on the plane
}

TEST(Mesh, ASeamOfCoincidentVerticesActsAsOneSurface) {
  // One mesh of two floors side by side whose vertices along x = 0 are separate copies (as a
  // sprung pad's side meets the sleeper's): a sphere pressed on it just beside the seam feels the
  // plane's force, not a face contact plus an edge contact on the other side.
  TriangleMesh left = make_grid_mesh(-0.1, 0.0, -0.1, 0.1, 0, 10, 20), right = make_grid_mesh(0.0, 0.1, -0.1, 0.1, 0, 10, 20);
  TriangleMesh both = left;
  const int offset = static_cast<int>(left.vertices.size());
  both.vertices.insert(both.vertices.end(), right.vertices.begin(), right.vertices.end());
  for (auto t : right.triangles) both.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  both.tri_edges.clear();
  for (const double x : {0.0005, 0.002, 0.0}) {
    Settings s;
    s.gravity = Vec3::Zero();
    s.dt = 1e-6;
    DemSystem plane(rock(), s), mesh(rock(), s);
    const Vec3 c(x, 0.0037, 0.0099);
    plane.add_sphere(c, 0.01, 0);
    plane.add_plane(Vec3::Zero(), Vec3(0, 0, 1), 0);
    mesh.add_sphere(c, 0.01, 0);
    mesh.add_mesh(both, 0);
    EXPECT_FALSE(mesh.mesh(0).vertex_rep.empty());
    plane.step();
    mesh.step();
    EXPECT_NEAR(mesh.body_force(0).z(), plane.body_force(0).z(), 1e-9 * plane.body_force(0).z()) << "at x = " << x;
    EXPECT_NEAR(mesh.body_force(0).x(), 0.0, 1e-9 * plane.body_force(0).z()) << "at x = " << x;
  }
}

TEST(Mesh, ARotatingMeshFollowsTheExactRotationAndRestartsBitwise) {
  // The stone on the turning plate of the verification case dem/rotating_plate (which checks its
  // physics): the vertices are the exact rotation of where they started, a checkpoint continues
  // bit for bit, and a system given another rotation refuses it.
  Settings s;
  s.dt = 1e-5;
  const double a = 0.015;
  const ClumpShape tri = make_clump_shape(
      "tripod", {Vec3(a, 0, 0), Vec3(-0.5 * a, 0.866 * a, 0), Vec3(-0.5 * a, -0.866 * a, 0)}, {0.01, 0.01, 0.01});
  auto build = [&](const Vec3& w) {
    auto sys = std::make_unique<DemSystem>(rock(0.5), s);
    const int m = sys->add_mesh(make_grid_mesh(-0.2, 0.2, -0.2, 0.2, 0, 8, 8), 0);
    sys->set_mesh_rotation(m, w, Vec3(0.01, 0, 0));
    sys->add_clump(tri, 0, Vec3(0.1, 0, 0.0101), Quat(tri.to_input));
    return sys;
  };
  const Vec3 omega(0, 0, 2.0);
  auto full = build(omega);
  const Vec3 v0 = full->mesh(0).vertices[5];
  full->run(50000);
  const double t = full->time();
  const Vec3 c(0.01, 0, 0);
  const Vec3 expect = c + Eigen::AngleAxisd(2.0 * t, Vec3::UnitZ()) * (v0 - c);
  EXPECT_LT((full->mesh(0).vertices[5] - expect).norm(), 1e-12);
  EXPECT_LT((full->mesh(0).vertex_velocities[5] - omega.cross(expect - c)).norm(), 1e-12);
  EXPECT_GT(full->body_velocity(0).norm(), 0.1);  // carried round
  auto part = build(omega);
  part->run(20000);
  const std::string path = tmp("spin.ckpt");
  part->write_checkpoint(path);
  auto resumed = build(omega);
  resumed->read_checkpoint(path);
  resumed->run(30000);
  EXPECT_EQ(resumed->body_position(0), full->body_position(0));
  EXPECT_EQ(resumed->body_velocity(0), full->body_velocity(0));
  EXPECT_EQ(resumed->mesh(0).vertices[5], full->mesh(0).vertices[5]);
  auto other = build(Vec3(0, 0, 2.5));
  EXPECT_THROW(other->read_checkpoint(path), std::runtime_error);
  // Turning while translating, then a change of velocity: the rotation goes on about the centre
  // where it was at the change.
  DemSystem sys(rock(0.5), s);
  const int m = sys.add_mesh(make_grid_mesh(-0.2, 0.2, -0.2, 0.2, 0, 4, 4), 0);
  const Vec3 x0 = sys.mesh(m).vertices[3], vel(0.05, 0, 0.01), vel2(0, -0.02, 0);
  sys.set_mesh_velocity(m, vel);
  sys.set_mesh_rotation(m, omega, c);
  sys.run(1000);
  const double t1 = sys.time();
  const Vec3 c1 = c + t1 * vel;
  const Vec3 x1 = c1 + Eigen::AngleAxisd(2.0 * t1, Vec3::UnitZ()) * (x0 - c);
  EXPECT_LT((sys.mesh(m).vertices[3] - x1).norm(), 1e-12);
  EXPECT_LT((sys.mesh(m).vertex_velocities[3] - (vel + omega.cross(x1 - c1))).norm(), 1e-12);
  sys.set_mesh_velocity(m, vel2);
  sys.run(1000);
  const double t2 = sys.time() - t1;
  const Vec3 c2 = c1 + t2 * vel2;
  const Vec3 x2 = c2 + Eigen::AngleAxisd(2.0 * t2, Vec3::UnitZ()) * (x1 - c1);
  EXPECT_LT((sys.mesh(m).vertices[3] - x2).norm(), 1e-12);
  EXPECT_LT((sys.mesh(m).vertex_velocities[3] - (vel2 + omega.cross(x2 - c2))).norm(), 1e-12);
}
