// The free surface's angle of a bed seen along a horizontal axis (solver/dem/surface_angle.h),
// against beds laid out under a known slope; and the scene output that records it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "solver/dem/scene.h"
#include "solver/dem/surface_angle.h"

using namespace bedtwin::dem;
namespace fs = std::filesystem;

namespace {
MaterialTable rock() {
  MaterialTable t;
  t.set_default_pair(PairProperties{});
  t.add({"rock", 1e8, 0.25, 2700});
  return t;
}

// Spheres of radius r on a square lattice (pitch 2r) in the x–z plane, `deep` along y,
// filling |x| ≤ half_width below the line z = tan(angle) x (and above z = −0.2 m).
void fill_under_slope(DemSystem& sys, double angle_deg, double r, double half_width, int deep = 3) {
  const double t = std::tan(angle_deg * M_PI / 180.0);
  for (double x = -half_width; x <= half_width + 1e-12; x += 2 * r)
    for (double z = -0.2; z + r <= t * x + 1e-12; z += 2 * r)
      for (int k = 0; k < deep; ++k) sys.add_sphere(Vec3(x, 2 * r * k, z), r, 0);
}
}  // namespace

TEST(SurfaceAngle, ABedLaidUnderASlopeGivesItsAngle) {
  // The fitted tops follow the slope to within a sphere's radius (a lattice row), so over a
  // 0.4 m wide bed of 5 mm spheres the angle is the slope's to a degree.
  for (double angle : {0.0, 15.0, 32.0}) {
    DemSystem sys(rock(), Settings{});
    fill_under_slope(sys, angle, 0.005, 0.2);
    const SurfaceAngle a = free_surface_angle(sys, Vec3(0, 1, 0));
    ASSERT_TRUE(a.ok) << angle;
    EXPECT_NEAR(a.angle_deg, angle, 1.0) << "bins " << a.bins;
    EXPECT_GE(a.bins, 20);
    EXPECT_LT(a.rms_m, 0.005);
    if (angle > 0) {
      EXPECT_GT(a.slope, 0);  // rising with x
    }
  }
  // Seen along x (y across the sight) the 32° bed, 40 spheres deep along y, is level: every
  // bin's top is the bed's highest row.
  DemSystem sys(rock(), Settings{});
  fill_under_slope(sys, 32.0, 0.005, 0.2, 40);
  const SurfaceAngle side = free_surface_angle(sys, Vec3(1, 0, 0));
  ASSERT_TRUE(side.ok);
  EXPECT_GE(side.bins, 20);
  EXPECT_LT(side.angle_deg, 0.1);
  EXPECT_THROW(free_surface_angle(sys, Vec3(0, 0, 1)), std::invalid_argument);  // along gravity
}

TEST(SurfaceAngle, TheSurfaceCurledAtTheWallsIsLeftOut) {
  // A level bed with a lip two rows high along each wall, a tenth of its width: the outer fifth
  // of the bins is left out, so the lips do not tilt or bend the fit.
  DemSystem sys(rock(), Settings{});
  const double r = 0.005;
  for (double x = -0.2; x <= 0.2 + 1e-12; x += 2 * r) {
    const bool lip = std::abs(x) > 0.16;
    for (double z = 0; z <= (lip ? 0.06 : 0.04) + 1e-12; z += 2 * r) sys.add_sphere(Vec3(x, 0, z), r, 0);
  }
  const SurfaceAngle a = free_surface_angle(sys, Vec3(0, 1, 0));
  ASSERT_TRUE(a.ok);
  EXPECT_LT(a.angle_deg, 1e-9);
  EXPECT_LT(a.rms_m, 1e-12);
}

TEST(SurfaceAngle, TheSceneWritesTheSeriesAndTheSecondHalfsMean) {
  // A bed of spheres resting on a floor: its surface is level, the mean angle near zero; an
  // axis along gravity is refused naming the key.
  const fs::path dir = fs::temp_directory_path() / ("bedtwin-surface-angle-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  nlohmann::json scene = nlohmann::json::parse(R"({
    "dt": 1e-5, "steps": 400, "seed": 3,
    "materials": [{"name": "granite", "youngs_modulus": 5e8, "poisson_ratio": 0.25, "density": 2700}],
    "generators": [{"type": "lattice", "radius": 0.005, "material": "granite", "origin": [0.005, 0.005, 0.005],
                    "counts": [30, 3, 4]}],
    "walls": [{"point": [0, 0, 0], "normal": [0, 0, 1], "material": "granite"}],
    "output": {"every": 100, "vtu": false, "contacts": false, "surface_angle": {"axis": [0, 1, 0]}}
  })");
  SceneRunOptions o;
  o.out_dir = dir.string();
  o.quiet = true;
  o.threads = 1;
  const SceneSummary s = run_scene(scene, dir.string(), o);
  ASSERT_TRUE(s.surface_angle);
  EXPECT_EQ(s.surface_angle_samples, 3);  // t = 2, 3, 4 ms of the 4 ms run
  EXPECT_LT(s.surface_angle_mean_deg, 0.5);
  const nlohmann::json j = summary_figures(s);
  EXPECT_EQ(j["surface_angle"]["samples"], 3);
  std::ifstream in(dir / "surface_angle.csv");
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header, "time_s,angle_deg,slope,bins,rms_m");
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 5);  // the start, then every 100 steps
  scene["output"]["surface_angle"]["axis"] = {0, 0, 2};
  try {
    validate_scene(scene, dir.string());
    ADD_FAILURE() << "an axis along gravity was accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("output.surface_angle.axis"), std::string::npos) << e.what();
  }
  // The surface is seen across x here: refused when x is periodic.
  scene["output"]["surface_angle"]["axis"] = {0, 1, 0};
  scene["periodic"] = {{{"axis", "x"}, {"lo", 0.0}, {"hi", 0.3}}};
  try {
    validate_scene(scene, dir.string());
    ADD_FAILURE() << "a surface across a periodic direction was accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("output.surface_angle.axis: the surface is seen across x, which is periodic"), std::string::npos)
        << e.what();
  }
  // One sphere: no bins to fit, no angle; the summary says so.
  scene.erase("periodic");
  scene["generators"][0]["counts"] = {1, 1, 1};
  fs::remove_all(dir);
  const SceneSummary one = run_scene(scene, dir.string(), o);
  EXPECT_TRUE(one.surface_angle);
  EXPECT_EQ(one.surface_angle_samples, 0);
  const nlohmann::json jo = summary_figures(one);
  ASSERT_TRUE(jo.contains("surface_angle"));
  EXPECT_TRUE(jo["surface_angle"].is_null());
  fs::remove_all(dir);
}
