// The DEM ⇄ MFBD interface: surface extraction, Eq. 9 force transfer, and a sleeper resting on
// a sphere bed under a static load (the bed carries load + weight).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <string>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "solver/common/atomic_file.h"
#include "solver/coupling/coupled.h"
#include "solver/coupling/scene.h"
#include "solver/mfbd/mesh.h"
#include "solver/mfbd/pad.h"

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

// The suite's coarse type III sleeper (12 × 3 × 2), its faces that do not face up, and random
// points on them.
struct CoarseSleeper {
  HexMesh m;
  Surface s;
  CoarseSleeper() {
    mfbd::SleeperGeometry g;
    g.nx = 12;
    g.ny = 3;
    g.nz = 2;
    m = mfbd::sleeper_mesh(g);
    s = extract_surface(m, [](const Vec3&, const Vec3& n) { return n.z() < 0.5; });
  }
  // A uniformly random point of a random surface triangle, on the body displaced by `disp`.
  dem::DemSystem::MeshLoad random_point(std::mt19937& rng, const Vec& disp) const {
    std::uniform_int_distribution<int> tri(0, static_cast<int>(s.mesh.triangles.size()) - 1);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int t = tri(rng);
    double a = u(rng), b = u(rng);
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    const auto& tr = s.mesh.triangles[t];
    auto x = [&](int v) { return Vec3(m.nodes[s.nodes[v]] + disp.segment<3>(3 * s.nodes[v])); };
    dem::DemSystem::MeshLoad l{t, (1 - a - b) * x(tr[0]) + a * x(tr[1]) + b * x(tr[2]), Vec3::Zero(), Vec3(1 - a - b, a, b)};
    l.normal = (x(tr[1]) - x(tr[0])).cross(x(tr[2]) - x(tr[0])).normalized();
    return l;
  }
};

TEST(Transfer, ForceAndMomentAreKeptExactly) {
  const CoarseSleeper body;
  const HexMesh& m = body.m;
  const Surface& s = body.s;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0), f(-500.0, 500.0);
  Vec disp = Vec::Zero(3 * static_cast<int>(m.nodes.size()));
  for (int i = 0; i < disp.size(); ++i) disp(i) = 1e-4 * (u(rng) - 0.5);  // a deformed body
  std::vector<dem::DemSystem::MeshLoad> loads;
  Vec3 F = Vec3::Zero(), M = Vec3::Zero();
  for (int k = 0; k < 300; ++k) {
    auto l = body.random_point(rng, disp);
    l.force = Vec3(f(rng), f(rng), f(rng));
    loads.push_back(l);
    F += l.force;
    M += l.point.cross(l.force);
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

// A contact's stiffness and dashpots go on the diagonal of the four nodes of the face it
// touches, with the face's bilinear weights at the point (≥ 0, summing to one): random contacts
// on a deformed sleeper's bottom and sides, each alone, against S_n n nᵀ + S_t (I − n nᵀ)'s
// diagonal to 1e-12, with nothing on the nodes behind the face.
TEST(Transfer, StiffnessIsLumpedOnTheTouchedFace) {
  const CoarseSleeper body;
  const HexMesh& m = body.m;
  const Surface& s = body.s;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vec disp = Vec::Zero(3 * static_cast<int>(m.nodes.size()));
  for (int i = 0; i < disp.size(); ++i) disp(i) = 1e-4 * (u(rng) - 0.5);
  for (int k = 0; k < 200; ++k) {
    auto l = body.random_point(rng, disp);
    const int t = l.tri;
    const auto& tr = s.mesh.triangles[t];
    l.stiffness = 3e7 * (1 + u(rng));
    l.tangent_stiffness = 1e7 * u(rng);
    const Vec kd = interface_stiffness(m, s, disp, {l});
    const Vec3 nn = l.normal.cwiseProduct(l.normal);
    const Vec3 expected = l.stiffness * nn + l.tangent_stiffness * (Vec3::Ones() - nn);
    Vec3 sum = Vec3::Zero();
    std::set<int> face;  // the nodes of the triangle's face (its two triangles share them)
    for (int v : tr) face.insert(s.nodes[v]);
    const int other = (t % 2 == 0) ? t + 1 : t - 1;
    for (int v : s.mesh.triangles[other]) face.insert(s.nodes[v]);
    ASSERT_EQ(face.size(), 4u) << t;
    for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
      const Vec3 ki = kd.segment<3>(3 * i);
      EXPECT_GE(ki.minCoeff(), 0.0) << i;
      if (!face.count(i)) {
        EXPECT_EQ(ki.norm(), 0.0) << "node " << i << " is not on the face of triangle " << t;
      }
      sum += ki;
    }
    EXPECT_LT((sum - expected).norm(), 1e-12 * expected.norm()) << t;
  }
}

// A full-size type III sleeper (coarse mesh) resting on a single layer of 20 mm spheres on a
// rigid floor, under 20 kN plus its weight: at rest, the bed carries the load and the weight.
struct StaticResult {
  double reaction = 0, expected = 0, ripple = 0, work_dem = 0, work_fe = 0, mean_uz = 0, mass = 0;
  double dem_time = 0, fe_time = 0;  // the DEM's and the body's time at the end
};

// Full-size sleepers (guided, as in the study), each on its own layer of 20 mm spheres (7 rows
// across it) and each under its load P ramped in 10 ms, run to rest on one DEM system; pad
// "none", "hex8" (bonded layer) or "springs" (the study's joint). `sleepers`: (y of the centre,
// P) per sleeper. Returns per sleeper the sub-cycle-averaged bed reaction at the end, its ripple
// over the last fifth, and the interface works.
std::vector<StaticResult> sleepers_on_spheres(const std::string& pad_model, int substeps, int steps,
                                              const std::vector<std::pair<double, double>>& sleepers, int modes = 0) {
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
  for (const auto& [y, P] : sleepers)
    for (int i = 0; i < 64; ++i)
      for (int j = 0; j < 7; ++j) dem.add_sphere(dem::Vec3(-1.26 + 0.04 * i, y - 0.12 + 0.04 * j, r), r, granite);
  mfbd::SleeperGeometry g;
  g.nx = 20;
  g.ny = 3;
  g.nz = 2;
  const mfbd::PadSpec pad;
  if (pad_model != "none") g.pad_thickness = pad.thickness;
  std::vector<std::unique_ptr<CoupledBody>> bodies;
  std::vector<CoupledBody*> all;
  const double base = 2 * r + g.pad_thickness;  // the sleepers' bottom
  for (const auto& [y, P] : sleepers) {
    HexMesh m = mfbd::sleeper_mesh(g);
    std::vector<mfbd::Elastic> mats = {mfbd::Elastic{36e9, 0.2, 2500}};
    std::optional<mfbd::SprungPad> sprung;
    if (pad_model == "hex8") mats.push_back(mfbd::calibrate_pad(g, pad).material);
    if (pad_model == "springs") {
      sprung = mfbd::split_pad(m, g, pad);
      mats.push_back(sprung->layer);
    }
    for (auto& x : m.nodes) x += Vec3(0, y, base);
    const int n = 3 * static_cast<int>(m.nodes.size());
    std::vector<char> fixed(n, 0);
    for (int i = 0; i < n; i += 3) fixed[i] = fixed[i + 1] = 1;  // guided: vertical motion only (the study)
    CouplingOptions o;
    o.substeps = substeps;
    o.modes = modes;
    o.rayleigh_alpha = 300.0;  // damps the bounce on the bed so the test reaches rest quickly
    o.dem_material = concrete;
    const bool hide = sprung.has_value();
    auto body = std::make_unique<CoupledBody>(
        dem, m, mats, fixed,
        [&](const Vec3& x, const Vec3& nrm) { return nrm.z() < 0.5 && !(hide && nrm.z() < -0.5 && std::abs(x.z() - base) < 1e-9); }, o);
    if (sprung) mfbd::add_pad_joints(body->stiffness(), *sprung);
    std::vector<int> top_nodes;
    for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i)
      if (std::abs(m.nodes[i].y() - y) < 0.2 &&
          std::abs(m.nodes[i].z() - (base + mfbd::sleeper_section(g, m.nodes[i].x()).height)) < 1e-9)
        top_nodes.push_back(i);
    body->set_load([n, top_nodes, P = P](double t) {
      Vec F = Vec::Zero(n);
      const double ramp = std::min(1.0, t / 0.01);  // 10 ms ramp
      for (int i : top_nodes) F(3 * i + 2) = -ramp * P / static_cast<double>(top_nodes.size());
      return F;
    });
    all.push_back(body.get());
    bodies.push_back(std::move(body));
  }
  std::vector<double> rmin(all.size(), 1e300), rmax(all.size(), -1e300);
  for (int k = 0; k < steps; ++k) {
    if (all.size() == 1) all[0]->step();
    else step_bodies(all);
    if (k >= steps - steps / 5)  // the last fifth, at rest: the force ripple
      for (std::size_t b = 0; b < all.size(); ++b) {
        rmin[b] = std::min(rmin[b], all[b]->dem_resultant().z());
        rmax[b] = std::max(rmax[b], all[b]->dem_resultant().z());
      }
  }
  std::vector<StaticResult> out;
  for (std::size_t b = 0; b < all.size(); ++b) {
    const CoupledBody& body = *all[b];
    StaticResult res;
    res.mass = body.mass();
    res.reaction = body.dem_resultant().z();
    res.expected = sleepers[b].second + res.mass * 9.81;
    res.ripple = rmax[b] - rmin[b];
    res.work_dem = body.work_dem();
    res.work_fe = body.work_fe();
    res.dem_time = dem.time();
    res.fe_time = body.time();
    const Eigen::Index n = body.u().size();
    for (Eigen::Index i = 2; i < n; i += 3) res.mean_uz += body.u()(i) / static_cast<double>(n / 3);
    std::printf("pad %s, sleeper %zu: reaction %.1f N vs load + weight %.1f N (ripple %.2f N); mean uz %.6g m; work DEM %.4g J, MFBD %.4g J; wall DEM %.2f s, MFBD %.3f s, transfer %.3f s\n",
                pad_model.c_str(), b, res.reaction, res.expected, res.ripple, res.mean_uz, res.work_dem, res.work_fe, body.wall_dem_s(), body.wall_fe_s(),
                body.wall_transfer_s());
    out.push_back(res);
  }
  return out;
}

StaticResult sleeper_on_spheres(const std::string& pad_model, int substeps, int steps, int modes = 0) {
  return sleepers_on_spheres(pad_model, substeps, steps, {{0.0, 2e4}}, modes).front();
}

TEST(Coupled, SleeperOnASphereBedCarriesLoadPlusWeight) {
  const StaticResult r = sleeper_on_spheres("none", 10, 2500);
  EXPECT_NEAR(r.mass, 354.0, 10.0);
  EXPECT_NEAR(r.reaction, r.expected, 0.002 * r.expected);
  // No chatter: at rest the sub-cycle-averaged contact force is steady.
  EXPECT_LT(r.ripple, 0.005 * r.expected);
  // At rest the sleeper sits a little lower than where it started, evenly.
  EXPECT_LT(r.mean_uz, 0.0);
  EXPECT_GT(r.mean_uz, -0.005);
  // Interface energy: the two sides' work agree (the lag of the staggered scheme is small).
  EXPECT_NEAR(r.work_fe, r.work_dem, 0.02 * std::abs(r.work_dem));
}

TEST(Coupled, SleeperWithAPadCarriesLoadPlusWeightEitherPadModel) {
  // The same with an 80 kN/mm pad, bonded (hex8) or joined by springs: its light nodes need one
  // DEM step per MFBD step. The bed carries load + weight (the pad's included) within 1 %, the
  // force is steady and the interface works agree within 5 %; the pad's compliance
  // (20 kN / 80 kN/mm = 0.25 mm more) lowers the sleeper compared with no pad.
  const StaticResult none = sleeper_on_spheres("none", 10, 2500);
  for (const char* model : {"hex8", "springs"}) {
    const StaticResult r = sleeper_on_spheres(model, 1, 25000);
    const mfbd::PadSpec pad;
    const double area = mfbd::calibrate_pad(mfbd::SleeperGeometry{}, pad).area;
    EXPECT_NEAR(r.mass - none.mass, pad.density * pad.thickness * area, 0.02 * pad.density * pad.thickness * area) << model;
    EXPECT_NEAR(r.reaction, r.expected, 0.01 * r.expected) << model;
    EXPECT_LT(r.ripple, 0.01 * r.expected) << model;
    EXPECT_NEAR(r.work_fe, r.work_dem, 0.05 * std::abs(r.work_dem)) << model;
    EXPECT_LT(r.mean_uz, none.mean_uz) << model;
  }
}

// The sleeper on the sprung pad reduced to 20 modes with the static correction: the bed carries
// load + weight within 1 %, steady, the interface works agree within 5 %, and it sits where the
// full body sits (its mean displacement within 1 % of the full body's). Its surface nodes have no
// inertia of their own, so it also runs at five DEM steps per MFBD step, to the same rest.
TEST(Coupled, AModalSleeperRestsWhereTheFullOneDoes) {
  const StaticResult full = sleeper_on_spheres("springs", 1, 25000);
  for (const int substeps : {1, 5}) {
    const StaticResult r = sleeper_on_spheres("springs", substeps, 25000 / substeps, 20);
    EXPECT_NEAR(r.mass, full.mass, 1e-9 * full.mass);
    EXPECT_NEAR(r.reaction, r.expected, 0.01 * r.expected) << substeps;
    EXPECT_LT(r.ripple, 0.01 * r.expected) << substeps;
    EXPECT_NEAR(r.work_fe, r.work_dem, 0.05 * std::abs(r.work_dem)) << substeps;
    EXPECT_NEAR(r.mean_uz, full.mean_uz, 0.01 * std::abs(full.mean_uz)) << substeps;
  }
}

// Two sleepers 0.6 m apart on one bed, stepped together (step_bodies), under different loads:
// each bed reaction is its own sleeper's load plus weight (0.2 %), steady, with the works agreeing,
// as for one sleeper alone. A body whose mesh is not placed, or whose loads are read off the other
// body's mesh, carries the wrong load.
TEST(Coupled, SleepersSteppedTogetherEachCarryTheirLoad) {
  const auto r = sleepers_on_spheres("none", 10, 2500, {{-0.3, 2e4}, {0.3, 1e4}});
  ASSERT_EQ(r.size(), 2u);
  for (std::size_t b = 0; b < r.size(); ++b) {
    // The DEM advanced once per sub-step, not once per body.
    EXPECT_NEAR(r[b].dem_time, r[b].fe_time, 1e-9) << b;
    EXPECT_NEAR(r[b].fe_time, 2500 * 10 * 2e-6, 1e-9) << b;
    EXPECT_NEAR(r[b].reaction, r[b].expected, 0.002 * r[b].expected) << b;
    EXPECT_LT(r[b].ripple, 0.005 * r[b].expected) << b;
    EXPECT_NEAR(r[b].work_fe, r[b].work_dem, 0.02 * std::abs(r[b].work_dem)) << b;
  }
  EXPECT_LT(r[0].mean_uz, r[1].mean_uz);  // the heavier load presses its sleeper deeper
}

// The rows of a series.csv by column name.
std::vector<std::map<std::string, double>> read_series(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::string line, c;
  std::getline(in, line);
  std::vector<std::string> names;
  for (std::stringstream hs(line); std::getline(hs, c, ',');) names.push_back(c);
  std::vector<std::map<std::string, double>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, double> row;
    std::stringstream ss(line);
    for (std::size_t k = 0; k < names.size() && std::getline(ss, c, ','); ++k) row[names[k]] = std::stod(c);
    rows.push_back(row);
  }
  return rows;
}

TEST(Coupled, ABedOnASubgradeCarriesTheSleeperDownWithItsBase) {
  // The suite's tiny scene (two layers of spheres under a sleeper with a hex8 pad, loaded to 10 kN
  // at 2 Hz) with and without a soft, damped subgrade under its base. At the same load the bed
  // is squeezed alike, so the subgrade lowers the sleeper by what its base sank; and the base,
  // on its spring and dashpot, carries the sleeper's load on the bed.
  namespace fs = std::filesystem;
  using nlohmann::json;
  json scene = json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/coupled/tiny.json"));
  scene["coupling"]["steps"] = 15000;
  scene["output"] = {{"every", 1000}, {"vtu", false}};
  // Two ballast displacement transducers of the scene's own: on the lower layer of stones (its
  // centres 60 mm below the pad) and on the upper one (20 mm below), at the rail seat.
  scene["points"] = {{{"name", "low"}, {"depth", 0.06}, {"radius", 0.03}}, {{"name", "high"}, {"depth", 0.02}, {"radius", 0.03}}};
  const double k = 20e6;
  json soft = scene;
  soft["subgrade"] = {{"stiffness", k}, {"damping", 2e5}, {"mass", 50.0}};
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-subgrade-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  CoupledRunOptions o;
  o.threads = 1;
  o.out_dir = (dir / "rigid").string();
  run_coupled_scene(scene, BEDTWIN_SOURCE_DIR, o);
  o.out_dir = (dir / "soft").string();
  const CoupledSummary sum = run_coupled_scene(soft, BEDTWIN_SOURCE_DIR, o);
  ASSERT_FALSE(sum.subgrade.is_null());
  EXPECT_EQ(sum.subgrade["base"]["stiffness_N_per_m"].get<double>(), k);  // one sleeper on the base
  const auto rigid_rows = read_series(dir / "rigid" / "series.csv"), soft_rows = read_series(dir / "soft" / "series.csv");
  ASSERT_EQ(rigid_rows.size(), soft_rows.size());
  ASSERT_FALSE(rigid_rows.back().count("base_displacement_m"));
  const auto &a = rigid_rows.back(), &b = soft_rows.back();
  const double sink = -b.at("base_displacement_m");
  EXPECT_GT(sink, 3e-4);
  EXPECT_NEAR(b.at("sleeper_settlement_m") - a.at("sleeper_settlement_m"), sink, 0.05 * sink);
  // The base at the end: k u = −(P − P₀) − c u̇ − m ü, P − P₀ the sleeper's load on the bed
  // (the bed's own weight is P₀); u̇ from the last two samples, the mass's inertia negligible.
  // Measured: 9437.7 N against 9421.0 N (0.18 % of the reaction).
  const auto& b0 = soft_rows[soft_rows.size() - 2];
  const double ub_dot = (b.at("base_displacement_m") - b0.at("base_displacement_m")) / (b.at("time_s") - b0.at("time_s"));
  const double spring = k * sink, expected = b.at("bed_reaction_N") + 2e5 * ub_dot;
  EXPECT_NEAR(spring, expected, 0.02 * b.at("bed_reaction_N"));
  // Engaged under the settled bed: its spring holds the stones' weight (1056 spheres of 20 mm),
  // to what the stones still move after the short settle (measured 1.1 %).
  const double density = scene["bed"]["materials"][0]["density"];
  const double weight = 1056 * 4.0 / 3.0 * M_PI * 0.02 * 0.02 * 0.02 * density * 9.81;
  EXPECT_NEAR(sum.subgrade["engaged_under_N"].get<double>(), weight, 0.03 * weight);
  EXPECT_NEAR(sum.subgrade["final_displacement_m"].get<double>(), -sink, 1e-12);
  // The transducers, zeroed where the run began: the bed is squeezed alike on both bases, so each
  // reads on the subgrade what it reads on the rigid base plus what the base sank. Measured:
  // lower layer 0.4834 mm against 0.0116 + 0.4719 mm, upper 0.5074 against 0.0360 + 0.4719 mm.
  ASSERT_EQ(sum.points.size(), 2u);
  // Each point's stones lie about it: their mean depth when the run began is the point's, to
  // within a third of the 30 mm radius (measured 61.0 mm for the lower), and some lie within the
  // radius (here two of each point's three; the nearest make up the three).
  for (const auto& p : sum.points) {
    EXPECT_NEAR(p["stones_depth_m"].get<double>(), p["depth_m"].get<double>(), 0.01) << p.dump();
    EXPECT_GE(p["stones_within_radius"].get<int>(), 1) << p.dump();
  }
  for (const char* p : {"pointlow_displacement_m", "pointhigh_displacement_m"})
    EXPECT_NEAR(b.at(p), a.at(p) + sink, 0.02 * sink) << p;
  // The lower stones stand on the base, the upper ones on them: the upper move more.
  EXPECT_LT(a.at("pointlow_displacement_m"), 0.5 * a.at("pointhigh_displacement_m"));
  // A bed without a base plane cannot stand on a subgrade.
  json walls = json::array();
  for (const auto& w : soft["bed"]["walls"])
    if (w["normal"][2] != 1) walls.push_back(w);
  walls.push_back({{"type", "plane"}, {"point", {0, 0, 1}}, {"normal", {0, 0, -1}}, {"material", "steel"}});  // a lid
  soft["bed"]["walls"] = walls;
  soft["bed"]["steps"] = 1;
  soft["coupling"]["steps"] = 1;
  o.out_dir = (dir / "nobase").string();
  try {
    run_coupled_scene(soft, BEDTWIN_SOURCE_DIR, o);
    ADD_FAILURE() << "a subgrade without a base plane was accepted";
  } catch (const CoupledSceneError& e) {
    EXPECT_NE(std::string(e.what()).find("subgrade"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

// With the implicit interface the stability limit is the stones' answer on the contacts,
// ω_s Δt_MFBD ≤ 0.5 with ω_s = √(k₁/m), k₁ = 2E*√(R δ) at δ = 1 % of R, unless the surface
// node's limit (the explicit interface's) is larger; with the bonded hex8 pad it stays the
// node's (docs/mfbd.md). The suite's tiny bed: 20 mm granite spheres (E = 2 GPa, ν = 0.25,
// 2700 kg/m³) under concrete (36 GPa, 0.2), a DEM step of 10 µs.
TEST(Coupled, TheStabilityLimitIsTheStonesWithTheImplicitInterface) {
  namespace fs = std::filesystem;
  using nlohmann::json;
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-stability-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  int run = 0;
  auto error_of = [&](const std::string& pad, int substeps, int modes = 0) {
    json s = json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/coupled/tiny.json"));
    s["sleeper"]["pad"]["model"] = pad;
    s["coupling"]["substeps"] = substeps;
    if (modes) s["coupling"]["modes"] = modes;
    s["coupling"]["steps"] = 1;
    s["output"] = {{"every", 1}, {"vtu", false}};
    CoupledRunOptions o;
    o.threads = 1;
    o.out_dir = (dir / std::to_string(run++)).string();
    try {
      run_coupled_scene(s, BEDTWIN_SOURCE_DIR, o);
    } catch (const CoupledSceneError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const double r = 0.02, pi = std::acos(-1.0);
  const double m = 2700.0 * 4.0 / 3.0 * pi * r * r * r;
  const double estar = 1.0 / ((1 - 0.25 * 0.25) / 2e9 + (1 - 0.2 * 0.2) / 36e9);
  const double k1 = 2.0 * estar * std::sqrt(r * 0.01 * r);
  const int most = static_cast<int>(std::floor(0.5 / std::sqrt(k1 / m) / 1e-5));
  ASSERT_GT(most, 1);
  const auto most_of = [](const std::string& e) {  // the N of "at most N:"
    const auto at = e.find("at most ");
    return at == std::string::npos ? -1 : std::atoi(e.c_str() + at + 8);
  };
  // The sprung pad's light layer: its nodes' limit is below the stones', which applies.
  const std::string springs = error_of("springs", 1000);
  EXPECT_NE(springs.find("at most " + std::to_string(most) + ": the stones' answer"), std::string::npos) << springs;
  EXPECT_EQ(error_of("springs", most), "");
  EXPECT_NE(error_of("springs", most + 1).find("coupling.substeps: " + std::to_string(most + 1)), std::string::npos);
  // Without a pad the sleeper's heavier nodes allow more: the larger limit, the node's.
  const std::string none = error_of("none", 1000);
  EXPECT_NE(none.find("the lightest surface node"), std::string::npos) << none;
  EXPECT_GT(most_of(none), most) << none;
  // The bonded pad keeps the node's limit, below the stones'.
  const std::string hex8 = error_of("hex8", 1000);
  EXPECT_NE(hex8.find("the lightest surface node"), std::string::npos) << hex8;
  EXPECT_LT(most_of(hex8), most) << hex8;
  // A modal body takes the same limit as the full one, for each pad.
  EXPECT_EQ(error_of("springs", 1000, 12), springs);
  EXPECT_EQ(error_of("none", 1000, 12), none);
  EXPECT_EQ(error_of("hex8", 1000, 12), hex8);
  EXPECT_EQ(error_of("springs", most, 12), "");
  // More modes than the guided sleeper has free DOFs (one per node).
  const std::string too_many = error_of("hex8", 1, 2000);
  EXPECT_NE(too_many.find("coupling.modes: 2000 modes, but the sleeper has"), std::string::npos) << too_many;
  fs::remove_all(dir);
}

// The error a dry run of the suite's tiny scene with `key` set to `value` gives (empty: none).
std::string tiny_scene_error(const std::string& key, const nlohmann::json& value) {
  nlohmann::json s = nlohmann::json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/coupled/tiny.json"));
  s[key] = value;
  CoupledRunOptions dry;
  dry.dry_run = true;
  try {
    run_coupled_scene(s, BEDTWIN_SOURCE_DIR, dry);
  } catch (const CoupledSceneError& e) {
    return e.what();
  }
  return {};
}

TEST(Coupled, ASubgradeIsChecked) {
  using nlohmann::json;
  auto error_of = [](const json& sg) { return tiny_scene_error("subgrade", sg); };
  EXPECT_EQ(error_of({{"stiffness", 3e7}, {"damping", 6e4}}), "");
  EXPECT_NE(error_of({{"damping", 6e4}}).find("subgrade.stiffness"), std::string::npos);
  EXPECT_NE(error_of({{"stiffness", 10.0}}).find("subgrade.stiffness"), std::string::npos);
  EXPECT_NE(error_of({{"stiffness", 3e7}, {"mass", -5.0}}).find("subgrade.mass"), std::string::npos);
  EXPECT_NE(error_of({{"stiffness", 3e7}, {"spring", 1}}).find("subgrade.spring"), std::string::npos);
  EXPECT_NE(error_of(json(5)).find("subgrade"), std::string::npos);
}

TEST(Coupled, MonitoringPointsAreChecked) {
  using nlohmann::json;
  auto error_of = [](const json& points) { return tiny_scene_error("points", points); };
  const json b4 = {{"name", "b4"}, {"depth", 0.015}};
  EXPECT_EQ(error_of({b4, {{"name", "deep"}, {"depth", 0.05}, {"along", 0.0}, {"across", 0.01}, {"radius", 0.03}}}), "");
  EXPECT_NE(error_of(json::array()).find("points"), std::string::npos);
  EXPECT_NE(error_of(b4).find("points"), std::string::npos);  // an object, not an array
  EXPECT_NE(error_of({b4, b4}).find("points[1].name"), std::string::npos);
  EXPECT_NE(error_of({{{"depth", 0.05}}}).find("points[0].name"), std::string::npos);
  EXPECT_NE(error_of({{{"name", "a,b"}, {"depth", 0.05}}}).find("points[0].name"), std::string::npos);
  EXPECT_NE(error_of({{{"name", "a"}}}).find("points[0].depth"), std::string::npos);
  EXPECT_NE(error_of({{{"name", "a"}, {"depth", -0.1}}}).find("points[0].depth"), std::string::npos);
  EXPECT_NE(error_of({{{"name", "a"}, {"depth", 0.1}, {"radius", 0}}}).find("points[0].radius"), std::string::npos);
  EXPECT_NE(error_of({{{"name", "a"}, {"depth", 0.1}, {"at", 0}}}).find("points[0].at"), std::string::npos);
}

TEST(Coupled, ASummaryWarnsWhenTheRunWasResumedByAnotherBuild) {
  CoupledSummary one;
  one.builds = {"0.1.0+aaaaaaaaaaaa"};
  for (const std::string& w : one.warnings()) EXPECT_EQ(w.find("build"), std::string::npos) << w;
  CoupledSummary two = one;
  two.builds.push_back("0.1.0+bbbbbbbbbbbb");
  const auto w = two.warnings();
  ASSERT_EQ(w.size(), one.warnings().size() + 1);
  EXPECT_NE(w.back().find("0.1.0+aaaaaaaaaaaa, 0.1.0+bbbbbbbbbbbb"), std::string::npos) << w.back();
  EXPECT_EQ(two.to_json().at("builds"), nlohmann::json::array({"0.1.0+aaaaaaaaaaaa", "0.1.0+bbbbbbbbbbbb"}));
  EXPECT_EQ(summary_warnings(two.to_json()), w);
}

TEST(Coupled, AModalBodyIsChecked) {
  using nlohmann::json;
  auto error_of = [](const json& coupling) {
    json c = json::parse(read_file(std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/coupled/tiny.json"))["coupling"];
    c.update(coupling);
    return tiny_scene_error("coupling", c);
  };
  EXPECT_EQ(error_of({{"modes", 12}}), "");
  EXPECT_EQ(error_of({{"modes", 0}}), "");  // the full body
  EXPECT_NE(error_of({{"modes", -1}}).find("coupling.modes"), std::string::npos);
  EXPECT_NE(error_of({{"modes", 2.5}}).find("coupling.modes: expected a whole number"), std::string::npos);
  EXPECT_NE(error_of({{"modes", "twelve"}}).find("coupling.modes: expected a number"), std::string::npos);
  EXPECT_NE(error_of({{"modes", 12}, {"implicit_interface", false}}).find("coupling.modes: a modal body needs the implicit interface"),
            std::string::npos);
  EXPECT_NE(error_of({{"modes", 12}, {"interface_solver", "iterative"}}).find("coupling.modes: a modal body solves its interface directly"),
            std::string::npos);
}

}  // namespace
}  // namespace bedtwin::coupling
