// Scene files: invalid scenes are rejected naming the key; a valid one runs and writes
// ParaView files.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "solver/dem/scene.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace bedtwin::dem;

namespace {
json base_scene() {
  return json::parse(R"({
    "dt": 1e-5, "steps": 200, "seed": 3,
    "materials": [{"name": "granite", "youngs_modulus": 5e8, "poisson_ratio": 0.25, "density": 2700}],
    "templates": [{"name": "duo", "spheres": [[0, 0, 0, 0.01], [0.012, 0, 0, 0.008]]}],
    "generators": [{"count": 20, "templates": {"duo": 1, "sphere": 1}, "radius": 0.008,
                    "material": "granite", "box": [[0, 0, 0], [0.1, 0.1, 0.1]]}],
    "walls": [{"point": [0, 0, 0], "normal": [0, 0, 1], "material": "granite"}],
    "output": {"every": 100, "csv": true}
  })");
}

// One folder per test: ctest runs the tests in parallel processes.
fs::path test_dir() {
  return fs::temp_directory_path() / "bedtwin-scene-tests" /
         ::testing::UnitTest::GetInstance()->current_test_info()->name();
}

std::string write(const json& j, const std::string& name) {
  const fs::path dir = test_dir();
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p) << j.dump();
  return p.string();
}

std::string error_of(const json& j) {
  try {
    validate_scene_file(write(j, "bad.json"));
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Scene, AWallThroughTheParticlesIsAnErrorOfTheScene) {
  // The generator's box reaches below the floor: the first step finds spheres deep in the wall.
  json j = base_scene();
  j["walls"][0]["point"] = {0, 0, 0.05};
  const std::string e = error_of(j);
  EXPECT_EQ(e.rfind("walls: the initial state does not run", 0), 0u) << e;
  EXPECT_NE(e.find("max_overlap_fraction"), std::string::npos) << e;
}

TEST(Scene, UnknownKeyIsNamed) {
  json j = base_scene();
  j["walls"][0]["colour"] = "red";
  EXPECT_NE(error_of(j).find("walls[0].colour"), std::string::npos) << error_of(j);
}

TEST(Scene, UnknownMaterialIsNamed) {
  json j = base_scene();
  j["generators"][0]["material"] = "basalt";
  EXPECT_NE(error_of(j).find("generators[0].material"), std::string::npos) << error_of(j);
}

TEST(Scene, OutOfRangeValueIsNamed) {
  json j = base_scene();
  j["materials"][0]["poisson_ratio"] = 0.7;
  EXPECT_NE(error_of(j).find("materials[0].poisson_ratio"), std::string::npos) << error_of(j);
}

TEST(Scene, TooLargeTimeStepIsRefused) {
  json j = base_scene();
  j["dt"] = 1e-3;
  EXPECT_NE(error_of(j).find("Rayleigh"), std::string::npos) << error_of(j);
}

TEST(Scene, InvalidJsonIsReported) {
  fs::create_directories(test_dir());
  const fs::path p = test_dir() / "broken.json";
  std::ofstream(p) << "{\"dt\": 1e-5,";
  try {
    validate_scene_file(p.string());
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("invalid JSON"), std::string::npos);
  }
}

TEST(Scene, RunsAndWritesParaViewFiles) {
  const fs::path out = test_dir() / "run";
  fs::remove_all(out);
  SceneRunOptions o;
  o.out_dir = out.string();
  o.quiet = true;
  const SceneSummary s = run_scene_file(write(base_scene(), "ok.json"), o);
  EXPECT_EQ(s.steps, 200);
  EXPECT_EQ(s.bodies, 20);
  EXPECT_GT(s.spheres, 20);
  ASSERT_TRUE(fs::exists(out / "particles.pvd"));
  ASSERT_TRUE(fs::exists(out / "particles_00002.vtu"));
  ASSERT_TRUE(fs::exists(out / "contacts_00000.vtu"));
  ASSERT_TRUE(fs::exists(out / "particles.csv"));
  std::ifstream v(out / "particles_00002.vtu");
  std::string head((std::istreambuf_iterator<char>(v)), {});
  EXPECT_NE(head.find("NumberOfPoints=\"" + std::to_string(s.spheres) + "\""), std::string::npos);
  // The appended block holds radius, velocity, ω, force, ids, points and cells exactly.
  const std::size_t n = s.spheres;
  const std::size_t payload = 8 * 10 + n * (8 + 24 * 3 + 4 + 4 + 24 + 4 + 4 + 1);
  const auto start = head.find("<AppendedData encoding=\"raw\">\n_") + 31;
  const auto end = head.rfind("\n</AppendedData>");
  EXPECT_EQ(end - start, payload);
  std::ifstream csv(out / "particles.csv");
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, s.spheres + 1);
}

TEST(Scene, StopThenRestartGivesTheUninterruptedResult) {
  json j = base_scene();
  j["steps"] = 600;
  j["output"]["every"] = 200;
  j["output"]["surface_angle"] = {{"axis", {0, 1, 0}}};
  const std::string scene = write(j, "restart.json");
  const fs::path a = test_dir() / "full", b = test_dir() / "split";
  fs::remove_all(a);
  fs::remove_all(b);
  SceneRunOptions o;
  o.quiet = true;
  o.out_dir = a.string();
  const SceneSummary full = run_scene_file(scene, o);
  // Stopped by a signal (as SIGTERM does) right away: checkpoint written, run reports it.
  o.out_dir = b.string();
  request_stop();
  const SceneSummary stopped = run_scene_file(scene, o);
  clear_stop_request();
  ASSERT_TRUE(stopped.checkpointed);
  EXPECT_LT(stopped.steps, 600);
  o.restart = stopped.checkpoint;
  const SceneSummary resumed = run_scene_file(scene, o);
  EXPECT_FALSE(resumed.checkpointed);
  EXPECT_EQ(resumed.steps, 600);
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  EXPECT_EQ(slurp(a / "particles.csv"), slurp(b / "particles.csv"));
  EXPECT_EQ(slurp(a / "particles_00003.vtu"), slurp(b / "particles_00003.vtu"));
  EXPECT_NE(slurp(b / "particles.pvd").find("particles_00001.vtu"), std::string::npos);
  EXPECT_EQ(slurp(a / "surface_angle.csv"), slurp(b / "surface_angle.csv"));
  EXPECT_EQ(resumed.surface_angle_samples, 2);  // t = 4 and 6 ms of the 6 ms run
  EXPECT_EQ(summary_figures(resumed).dump(), summary_figures(full).dump());
}

TEST(Scene, RestartFromAnotherSceneIsRefused) {
  json j = base_scene();
  const std::string scene = write(j, "r1.json");
  SceneRunOptions o;
  o.quiet = true;
  o.out_dir = (test_dir() / "r1").string();
  o.checkpoint_every = 100;
  const SceneSummary s1 = run_scene_file(scene, o);
  j["materials"][0]["youngs_modulus"] = 6e8;
  SceneRunOptions o2;
  o2.quiet = true;
  o2.out_dir = (test_dir() / "r2").string();
  o2.restart = s1.checkpoint;
  try {
    run_scene_file(write(j, "r2.json"), o2);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("restart:"), std::string::npos) << e.what();
  }
}

TEST(Scene, BadMeshFileIsNamed) {
  json j = base_scene();
  j["walls"].push_back({{"type", "mesh"}, {"file", "missing-floor.stl"}, {"material", "granite"}});
  EXPECT_NE(error_of(j).find("walls[1].file"), std::string::npos) << error_of(j);
  std::ofstream(test_dir() / "broken.stl") << "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0\n";
  j["walls"][1]["file"] = "broken.stl";
  const std::string e = error_of(j);
  EXPECT_NE(e.find("walls[1].file"), std::string::npos) << e;
  EXPECT_NE(e.find("broken.stl:4"), std::string::npos) << e;
}

TEST(Scene, AMeshRotationIsChecked) {
  json j = base_scene();
  fs::create_directories(test_dir());
  std::ofstream(test_dir() / "plate.stl") << "solid p\n"
      " facet normal 0 0 1\n  outer loop\n   vertex -1 -1 -0.2\n   vertex 1 -1 -0.2\n   vertex 1 1 -0.2\n  endloop\n endfacet\n"
      " facet normal 0 0 1\n  outer loop\n   vertex -1 -1 -0.2\n   vertex 1 1 -0.2\n   vertex -1 1 -0.2\n  endloop\n endfacet\n"
      "endsolid p\n";
  j["walls"].push_back({{"type", "mesh"}, {"file", "plate.stl"}, {"material", "granite"}, {"centre", {0, 0, 0}}});
  EXPECT_NE(error_of(j).find("walls[1].centre"), std::string::npos) << error_of(j);
  j["walls"][1]["angular_velocity"] = "fast";
  EXPECT_NE(error_of(j).find("walls[1].angular_velocity"), std::string::npos) << error_of(j);
  j["walls"][1]["angular_velocity"] = {0, 0, 1.5};
  EXPECT_EQ(error_of(j), "");
  // The keys reach the system: about the given centre, and by default about the vertices' mean
  // (here the plate's middle, 0.2 m below the origin).
  for (const bool given : {true, false}) {
    json k = j;
    if (given) k["walls"][1]["centre"] = {0.5, 0, 0};
    else k["walls"][1].erase("centre");
    const BuiltScene b = build_scene(k, test_dir().string());
    const Vec3 c = given ? Vec3(0.5, 0, 0) : Vec3(0, 0, -0.2);
    const TriangleMesh& m = b.system->mesh(0);
    for (std::size_t v = 0; v < m.vertices.size(); ++v)
      EXPECT_LT((m.vertex_velocities[v] - Vec3(0, 0, 1.5).cross(m.vertices[v] - c)).norm(), 1e-12) << given;
  }
}

TEST(Scene, PeriodicSettingsAreChecked) {
  json j = base_scene();
  j["periodic"] = json::array({{{"axis", "w"}, {"lo", 0}, {"hi", 1}}});
  EXPECT_NE(error_of(j).find("periodic[0].axis"), std::string::npos) << error_of(j);
  j["periodic"] = json::array({{{"axis", "x"}, {"lo", 0}, {"hi", 0.02}}});
  EXPECT_NE(error_of(j).find("periodic: periodic length"), std::string::npos) << error_of(j);
}

TEST(Scene, LatticeGeneratorPlacesTouchingSpheres) {
  json j = base_scene();
  j["generators"] = json::parse(R"([{"type": "lattice", "radius": 0.01, "material": "granite",
                                      "origin": [0, 0, 0.01], "counts": [4, 3, 2]}])");
  const BuiltScene b = build_scene(j, ".");
  ASSERT_EQ(b.system->sphere_count(), 24);
  // y varies fastest, then x, then z: the last sphere sits at the far corner of the top layer.
  const auto& last = b.system->sphere_position(23);
  EXPECT_NEAR(last.x(), 0.06, 1e-15);
  EXPECT_NEAR(last.y(), 0.04, 1e-15);
  EXPECT_NEAR(last.z(), 0.03, 1e-15);
  j["generators"][0]["counts"] = json::array({4, 0, 2});
  EXPECT_NE(error_of(j).find("generators[0].counts[1]"), std::string::npos) << error_of(j);
  j["generators"][0]["counts"] = json::array({4, 3, 2});
  j["generators"][0]["spacing"] = 0.015;  // closer than touching: refused
  EXPECT_NE(error_of(j).find("generators[0].spacing"), std::string::npos) << error_of(j);
}

TEST(Scene, APlaneSupportIsChecked) {
  json j = base_scene();
  j["walls"][0]["support"] = {{"mass", 10.0}, {"stiffness", 1e6}, {"damping", 500.0}};
  EXPECT_EQ(error_of(j), "");
  j["walls"][0]["support"]["spring"] = 1;
  EXPECT_NE(error_of(j).find("walls[0].support.spring"), std::string::npos) << error_of(j);
  j["walls"][0]["support"].erase("spring");
  j["walls"][0]["support"].erase("stiffness");
  EXPECT_NE(error_of(j).find("walls[0].support.stiffness"), std::string::npos) << error_of(j);
  j["walls"][0]["support"]["stiffness"] = -1.0;
  EXPECT_NE(error_of(j).find("walls[0].support.stiffness"), std::string::npos) << error_of(j);
  j["walls"][0]["support"]["stiffness"] = 1e6;
  j["walls"][0]["velocity"] = {0, 0, 0.1};
  EXPECT_NE(error_of(j).find("give no velocity"), std::string::npos) << error_of(j);
  j["walls"][0].erase("velocity");
  j["walls"][0]["support"] = 3;
  EXPECT_NE(error_of(j).find("walls[0].support"), std::string::npos) << error_of(j);
}
