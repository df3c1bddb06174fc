// The DEM ⇄ MFBD interface: surface extraction, Eq. 9 force transfer, and a sleeper resting on
// a sphere bed under a static load (the bed carries load + weight).
#include <gtest/gtest.h>

#include <random>

#include "solver/coupling/coupled.h"
#include "solver/mfbd/mesh.h"

namespace bedtwin::coupling {
namespace {

using mfbd::Vec3;

TEST(Surface, BoxFacesPointOutward) {
  const HexMesh m = mfbd::box_mesh(2.0, 0.4, 0.3, 4, 2, 2);
  const Surface s = extract_surface(m, [](const Vec3&, const Vec3&) { return true; });
  EXPECT_EQ(s.mesh.triangles.size(), static_cast<std::size_t>(2 * 2 * (4 * 2 + 2 * 2 + 4 * 2)));
  const Vec3 c(1.0, 0.0, 0.15);
  for (std::size_t t = 0; t < s.mesh.triangles.size(); ++t) {
    const auto& tr = s.mesh.triangles[t];
    const Vec3 a = s.mesh.vertices[tr[0]], b = s.mesh.vertices[tr[1]], d = s.mesh.vertices[tr[2]];
    EXPECT_GT((b - a).cross(d - a).dot((a + b + d) / 3.0 - c), 0.0) << t;
  }
  // Only the bottom: one quad per bottom element.
  const Surface bottom = extract_surface(m, [](const Vec3&, const Vec3& n) { return n.z() < -0.9; });
  EXPECT_EQ(bottom.mesh.triangles.size(), 2u * 4 * 2);
}

TEST(Transfer, ForceAndMomentAreKeptExactly) {
  mfbd::SleeperGeometry g;
  g.nx = 12;
  g.ny = 3;
  g.nz = 2;
  const HexMesh m = mfbd::sleeper_mesh(g);
  const Surface s = extract_surface(m, [](const Vec3&, const Vec3& n) { return n.z() < 0.5; });
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> tri(0, static_cast<int>(s.mesh.triangles.size()) - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0), f(-500.0, 500.0);
  Vec disp = Vec::Zero(3 * static_cast<int>(m.nodes.size()));
  for (int i = 0; i < disp.size(); ++i) disp(i) = 1e-4 * (u(rng) - 0.5);  // a deformed body
  std::vector<dem::DemSystem::MeshLoad> loads;
  Vec3 F = Vec3::Zero(), M = Vec3::Zero();
  for (int k = 0; k < 300; ++k) {
    const int t = tri(rng);
    double a = u(rng), b = u(rng);
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    const auto& tr = s.mesh.triangles[t];
    auto x = [&](int v) { return Vec3(m.nodes[s.nodes[v]] + disp.segment<3>(3 * s.nodes[v])); };
    const Vec3 p = (1 - a - b) * x(tr[0]) + a * x(tr[1]) + b * x(tr[2]);
    const Vec3 force(f(rng), f(rng), f(rng));
    loads.push_back({t, p, force, Vec3(1 - a - b, a, b)});
    F += force;
    M += p.cross(force);
  }
  const Vec nodal = nodal_forces(m, s, disp, loads);
  Vec3 Fn = Vec3::Zero(), Mn = Vec3::Zero();
  for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
    const Vec3 fi = nodal.segment<3>(3 * i);
    Fn += fi;
    Mn += (m.nodes[i] + disp.segment<3>(3 * i)).cross(fi);
  }
  EXPECT_LT((Fn - F).norm(), 1e-9 * F.norm() + 1e-9);
  EXPECT_LT((Mn - M).norm(), 1e-9 * M.norm() + 1e-9);
}

// A full-size type III sleeper (coarse mesh) resting on a single layer of 20 mm spheres on a
// rigid floor, under 20 kN plus its weight: at rest, the bed carries the load and the weight.
TEST(Coupled, SleeperOnASphereBedCarriesLoadPlusWeight) {
  dem::MaterialTable mt;
  dem::PairProperties p;
  p.restitution = 0.3;
  p.sliding_friction = 0.8;
  mt.set_default_pair(p);
  const int granite = mt.add({"granite", 5e8, 0.25, 2700});
  const int concrete = mt.add({"concrete", 3.6e10, 0.2, 2500});
  dem::Settings st;
  st.dt = 2e-6;
  st.threads = 1;
  dem::DemSystem dem(mt, st);
  const double r = 0.02;
  dem.add_plane(dem::Vec3::Zero(), dem::Vec3(0, 0, 1), concrete);
  for (int i = 0; i < 64; ++i)
    for (int j = 0; j < 7; ++j) dem.add_sphere(dem::Vec3(-1.26 + 0.04 * i, -0.12 + 0.04 * j, r), r, granite);
  mfbd::SleeperGeometry g;
  g.nx = 20;
  g.ny = 3;
  g.nz = 2;
  HexMesh m = mfbd::sleeper_mesh(g);
  for (auto& x : m.nodes) x.z() += 2 * r;
  const int n = 3 * static_cast<int>(m.nodes.size());
  std::vector<char> fixed(n, 0);
  for (int i = 0; i < n; i += 3) fixed[i] = fixed[i + 1] = 1;  // guided: vertical motion only (the study)
  CouplingOptions o;
  o.substeps = 10;
  o.rayleigh_alpha = 300.0;  // damps the bounce on the bed so the test reaches rest quickly
  o.dem_material = concrete;
  CoupledBody body(dem, m, {mfbd::Elastic{36e9, 0.2, 2500}}, fixed, [](const Vec3&, const Vec3& nrm) { return nrm.z() < 0.5; }, o);
  const double P = 2e4;
  const auto top = m.nodes_where([&](const Vec3& x) { return x.z() > 2 * r + 0.18 && std::abs(x.y()) < 0.2; });
  std::vector<int> top_nodes;
  for (int i : top)
    if (std::abs(m.nodes[i].z() - (2 * r + mfbd::sleeper_section(g, m.nodes[i].x()).height)) < 1e-9) top_nodes.push_back(i);
  body.set_load([&](double t) {
    Vec F = Vec::Zero(n);
    const double ramp = std::min(1.0, t / 0.01);  // 10 ms ramp
    for (int i : top_nodes) F(3 * i + 2) = -ramp * P / static_cast<double>(top_nodes.size());
    return F;
  });
  double rmin = 1e300, rmax = -1e300;
  for (int k = 0; k < 2500; ++k) {
    body.step();
    if (k >= 2000) {  // the last 5 ms, at rest: the force ripple
      rmin = std::min(rmin, body.dem_resultant().z());
      rmax = std::max(rmax, body.dem_resultant().z());
    }
  }
  const double weight = body.mass() * 9.81;
  EXPECT_NEAR(body.mass(), 354.0, 10.0);
  EXPECT_NEAR(body.dem_resultant().z(), P + weight, 0.002 * (P + weight)) << "t = " << body.time();
  // No chatter: at rest the sub-cycle-averaged contact force is steady.
  EXPECT_LT(rmax - rmin, 0.005 * (P + weight));
  // At rest the sleeper sits a little lower than where it started, evenly.
  double uz = 0;
  for (int i = 2; i < n; i += 3) uz += body.u()(i) / (n / 3);
  EXPECT_LT(uz, 0.0);
  EXPECT_GT(uz, -0.005);
  // Interface energy: the two sides' work agree (the lag of the staggered scheme is small).
  EXPECT_NEAR(body.work_fe(), body.work_dem(), 0.02 * std::abs(body.work_dem()));
  RecordProperty("reaction_N", std::to_string(body.dem_resultant().z()));
  std::printf("reaction %.1f N vs load + weight %.1f N (ripple %.2f N); work DEM %.4g J, MFBD %.4g J; wall DEM %.2f s, MFBD %.3f s, transfer %.3f s\n",
              body.dem_resultant().z(), P + weight, rmax - rmin, body.work_dem(), body.work_fe(), body.wall_dem_s(), body.wall_fe_s(),
              body.wall_transfer_s());
}

}  // namespace
}  // namespace bedtwin::coupling
