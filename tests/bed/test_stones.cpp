// Stone meshes, sphere filling and gradation sampling (solver/bed).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "solver/bed/gradation.h"
#include "solver/bed/sphere_fill.h"
#include "solver/bed/stone.h"

namespace bb = bedtwin::bed;
using bb::Vec3;

namespace {
constexpr double kPi = 3.14159265358979323846;

bb::TriangleMesh box_mesh(double a, double b, double c, const Vec3& shift = Vec3::Zero()) {
  bb::TriangleMesh m;
  m.name = "box";
  for (int k = 0; k < 8; ++k)
    m.vertices.push_back(shift + Vec3((k & 1 ? 0.5 : -0.5) * a, (k & 2 ? 0.5 : -0.5) * b, (k & 4 ? 0.5 : -0.5) * c));
  // Outward faces as quads (vertex bits: x=1, y=2, z=4), split into triangles.
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.triangles.push_back({f[0], f[1], f[2]});
    m.triangles.push_back({f[0], f[2], f[3]});
  }
  m.build_topology();
  return m;
}

// Icosphere: 20 faces subdivided `level` times, vertices on the unit sphere × r.
bb::TriangleMesh icosphere(double r, int level) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                       {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                       {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& x : v) x.normalize();
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<std::array<int, 3>> g;
    for (const auto& tr : f) {
      const int a = midpoint(tr[0], tr[1]), b = midpoint(tr[1], tr[2]), c = midpoint(tr[2], tr[0]);
      g.push_back({tr[0], a, c});
      g.push_back({tr[1], b, a});
      g.push_back({tr[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  bb::TriangleMesh m;
  m.name = "icosphere";
  for (auto& x : v) m.vertices.push_back(r * x);
  m.triangles = f;
  m.build_topology();
  return m;
}
}  // namespace

TEST(StoneMesh, BoxMassPropertiesAreExact) {
  // A 0.3 × 0.2 × 0.1 box off the origin: V = abc, I_xx = V (b² + c²) / 12 per unit density.
  const auto m = box_mesh(0.3, 0.2, 0.1, Vec3(1.0, -2.0, 0.5));
  const auto mp = bb::mesh_mass_properties(m);
  const double V = 0.3 * 0.2 * 0.1;
  EXPECT_NEAR(mp.volume, V, 1e-15);
  EXPECT_NEAR((mp.centroid - Vec3(1.0, -2.0, 0.5)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(mp.inertia(0, 0), V * (0.04 + 0.01) / 12, 1e-15);
  EXPECT_NEAR(mp.inertia(1, 1), V * (0.09 + 0.01) / 12, 1e-15);
  EXPECT_NEAR(mp.inertia(2, 2), V * (0.09 + 0.04) / 12, 1e-15);
  EXPECT_NEAR(mp.inertia(0, 1), 0.0, 1e-15);
  // Smallest moment belongs to the long (x) axis.
  EXPECT_NEAR(std::abs(mp.principal_axes.col(0).x()), 1.0, 1e-12);
  const auto s = bb::measure_stone(m);
  EXPECT_NEAR(s.length, 0.3, 1e-12);
  EXPECT_NEAR(s.width, 0.2, 1e-12);
  EXPECT_NEAR(s.thickness, 0.1, 1e-12);
  EXPECT_NEAR(s.sieve_size, 0.2, 1e-12);  // the 0.2 × 0.1 section passes a 0.2 mm square hole
}

TEST(StoneMesh, WindingNumberSeparatesInsideFromOutside) {
  const auto m = box_mesh(1, 1, 1);
  EXPECT_NEAR(bb::winding_number(m, Vec3(0.1, 0.2, -0.3)), 1.0, 1e-9);
  EXPECT_NEAR(bb::winding_number(m, Vec3(0.6, 0.2, -0.3)), 0.0, 1e-9);
  EXPECT_NEAR(bb::surface_distance(m, Vec3(0.1, 0.2, -0.3)), 0.2, 1e-12);
}

TEST(StoneMesh, OpenOrInconsistentMeshesAreRefusedByName) {
  auto open = box_mesh(1, 1, 1);
  open.triangles.pop_back();
  try {
    bb::check_closed_mesh(open, "test stone");
    FAIL() << "an open mesh was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("not closed"), std::string::npos) << e.what();
  }
  auto flipped = box_mesh(1, 1, 1);
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_THROW(bb::check_closed_mesh(flipped, "test stone"), std::runtime_error);
}

TEST(StoneMesh, PlyAsciiAndBinaryReadTheSameStone) {
  const auto m = box_mesh(0.05, 0.04, 0.03);
  const auto dir = std::filesystem::temp_directory_path() / "bedtwin-ply";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir / "a.ply");
    f << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& v : m.vertices) f << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : m.triangles) f << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  }
  {
    std::ofstream f(dir / "b.ply", std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\ncomment test\nelement vertex 8\nproperty double x\nproperty double y\n"
         "property double z\nelement face 12\nproperty list uchar uint vertex_indices\nend_header\n";
    for (const auto& v : m.vertices) f.write(reinterpret_cast<const char*>(v.data()), 24);
    for (const auto& t : m.triangles) {
      const unsigned char n = 3;
      f.write(reinterpret_cast<const char*>(&n), 1);
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t i = t[k];
        f.write(reinterpret_cast<const char*>(&i), 4);
      }
    }
  }
  const double V = 0.05 * 0.04 * 0.03;
  EXPECT_NEAR(bb::mesh_mass_properties(bb::read_stone_mesh((dir / "a.ply").string())).volume, V, 1e-9 * V + 1e-12);
  EXPECT_NEAR(bb::mesh_mass_properties(bb::read_stone_mesh((dir / "b.ply").string())).volume, V, 1e-12 * V);
  {
    std::ofstream f(dir / "bad.ply");
    f << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  }
  try {
    bb::read_stone_mesh((dir / "bad.ply").string());
    FAIL() << "a face naming a missing vertex was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 7"), std::string::npos) << e.what();
  }
}

TEST(SphereFill, OneSphereFillsASphereMesh) {
  // The largest inscribed sphere of a fine icosphere of radius r: r·cos(facet angle) ≤ R ≤ r,
  // the union volume then within the mesh's own discretisation (≈ 1.5 % at level 3).
  const auto m = icosphere(0.02, 3);
  bb::FillOptions o;
  o.spheres = 1;
  o.resolution = 31;  // odd: a voxel centre at the centre of the sphere
  const auto f = bb::fill_spheres(m, o);
  ASSERT_EQ(f.report.spheres, 1);
  EXPECT_NEAR(f.shape.radii[0], 0.02, 0.02 * 0.02);
  EXPECT_NEAR(f.report.volume_error, 0.0, 0.03);
  EXPECT_LT(f.report.hausdorff, 0.02 * 0.03);
}

TEST(SphereFill, DefaultStonesKeepTheirMassAndImproveWithMoreSpheres) {
  for (const auto& p : bb::default_stone_params()) {
    const auto mesh = bb::synthetic_stone(p);
    bb::check_closed_mesh(mesh, p.name);
    const auto s = bb::measure_stone(mesh);
    EXPECT_NEAR(s.sieve_size, 1.0, 1e-9) << p.name;
    EXPECT_FALSE(s.acicular) << p.name << " elongation " << s.elongation;
    EXPECT_FALSE(s.laminated) << p.name << " flatness " << s.flatness;
    bb::FillOptions o;
    o.resolution = 40;
    o.spheres = 10;
    const auto few = bb::fill_spheres(mesh, o);
    o.spheres = 35;
    const auto many = bb::fill_spheres(mesh, o);
    const auto mp = bb::mesh_mass_properties(mesh);
    // The clump carries the mesh's volume and principal inertia, not its spheres'.
    EXPECT_NEAR(many.shape.volume, mp.volume, 1e-12);
    EXPECT_NEAR((many.shape.principal_inertia - mp.principal_moments).norm(), 0.0, 1e-12);
    // Inscribed spheres: the union is never larger than the stone; more spheres, less error.
    EXPECT_LE(many.report.volume_error, 1e-3) << p.name;
    EXPECT_GT(many.report.volume_error, few.report.volume_error) << p.name;
    EXPECT_GT(many.report.volume_error, -0.25) << p.name;
    EXPECT_LT(many.report.hausdorff, 0.25 * s.sieve_size) << p.name;
    EXPECT_LE(many.report.mean_surface_distance, few.report.mean_surface_distance) << p.name;
  }
}

TEST(SphereFill, ShippedExampleStonesAreTheGeneratorsOwn) {
  const std::filesystem::path dir = std::filesystem::path(BEDTWIN_SOURCE_DIR) / "examples" / "stones";
  for (const auto& p : bb::default_stone_params()) {
    const auto shipped = bb::read_stone_mesh((dir / (p.name + ".obj")).string());
    auto at_40mm = p;
    at_40mm.sieve_size = 0.040;  // as `bedtwin stones --out examples/stones` writes them
    const auto fresh = bb::synthetic_stone(at_40mm);
    EXPECT_NEAR(bb::mesh_mass_properties(shipped).volume, bb::mesh_mass_properties(fresh).volume, 1e-12) << p.name;
  }
}

TEST(Gradation, SampledStonesFollowTheTargetSieveCurve) {
  const auto curve = bb::tbt2140_special();
  std::vector<bb::TemplateSize> t;
  for (const auto& p : bb::default_stone_params()) {
    const auto mesh = bb::synthetic_stone(p);
    t.push_back({bb::mesh_mass_properties(mesh).volume, bb::measure_stone(mesh).sieve_size});
  }
  // 0.3 m³ of stone (about a bench3 bay): within 2 percentage points at every sieve.
  bedtwin::dem::Rng rng(7);
  const auto s = bb::sample_gradation(curve, t, 0.3, rng);
  EXPECT_GT(s.stones.size(), 3000u);
  EXPECT_LT(s.max_deviation, 0.02);
  EXPECT_TRUE(s.within_band);
  EXPECT_NEAR(s.total_volume, 0.3, 0.01);
  for (const auto& d : s.stones) {
    EXPECT_GE(d.sieve_size, 0.0224 - 1e-12);
    EXPECT_LE(d.sieve_size, 0.063 + 1e-12);
  }
  bedtwin::dem::Rng again(7);
  const auto s2 = bb::sample_gradation(curve, t, 0.3, again);
  ASSERT_EQ(s2.stones.size(), s.stones.size());
  EXPECT_EQ(s2.stones[100].scale, s.stones[100].scale);
  // A different curve is followed just as well.
  const auto user = bb::parse_sieve_curve(nlohmann::json::parse(R"({"sieves_mm":[20,40,60],"passing_percent":[0,30,100]})"), "gradation");
  bedtwin::dem::Rng r3(3);
  const auto s3 = bb::sample_gradation(user, t, 0.3, r3);
  EXPECT_LT(s3.max_deviation, 0.02);
  EXPECT_NEAR(bb::passing_at(user, std::sqrt(0.02 * 0.04)), 0.15, 1e-12);
  // The size a fraction passes is its inverse: 15 % halfway in log d between 20 and 40 mm,
  // 30 % at the 40 mm sieve, the median a fifth of the way in log d from 40 to 60 mm.
  EXPECT_NEAR(bb::size_passing(user, 0.15), std::sqrt(0.02 * 0.04), 1e-15);
  EXPECT_NEAR(bb::size_passing(user, 0.30), 0.04, 1e-15);
  EXPECT_NEAR(bb::size_passing(user, 0.5), 0.04 * std::pow(1.5, 2.0 / 7.0), 1e-15);
  EXPECT_NEAR(bb::passing_at(user, bb::size_passing(user, 0.77)), 0.77, 1e-12);
  EXPECT_DOUBLE_EQ(bb::size_passing(user, 0.0), 0.02);
  EXPECT_DOUBLE_EQ(bb::size_passing(user, 1.0), 0.06);
}

TEST(Gradation, BadCurvesAreRefusedNamingTheField) {
  auto err = [](const char* text) {
    try {
      bb::parse_sieve_curve(nlohmann::json::parse(text), "bed.gradation");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(err(R"({"sieves_mm":[20,40],"passing_percent":[0]})").find("bed.gradation.passing_percent"), std::string::npos);
  EXPECT_NE(err(R"({"sieves_mm":[40,20],"passing_percent":[0,100]})").find("increase"), std::string::npos);
  EXPECT_NE(err(R"({"sieves_mm":[20,40],"passing_percent":[10,100]})").find("0 %"), std::string::npos);
  EXPECT_NE(err(R"({"sieves_mm":[20,40],"passing_percent":[0,100],"colour":1})").find("colour"), std::string::npos);
}

#include "solver/bed/geometry.h"

TEST(BedGeometry, CrossSectionAreaIsTheIntegralOfTheSurface) {
  // The piecewise closed form against a fine trapezoid rule of surface(y), and the section's
  // own corners: crib at the sleeper top, shoulder 150 mm higher, slope 1:1.75 down to the base.
  const bb::CrossSection xs;
  const double half = xs.base_half_width();
  EXPECT_NEAR(half, 1.8 + 1.75 * (0.35 + 0.2075 + 0.15), 1e-12);
  EXPECT_NEAR(xs.surface(0.0), 0.5575, 1e-12);
  EXPECT_NEAR(xs.surface(1.5), 0.7075, 1e-12);
  EXPECT_NEAR(xs.surface(half), 0.0, 1e-12);
  const int n = 200000;
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const double y0 = -half + 2 * half * i / n, y1 = -half + 2 * half * (i + 1) / n;
    s += 0.5 * (xs.surface(y0) + xs.surface(y1)) * (y1 - y0);
  }
  EXPECT_NEAR(xs.area(half), s, 1e-5);
  EXPECT_NEAR(xs.area(half), 3.0330, 1e-3);  // by hand: 2 × (0.7248 + 0.3538 + 0.4380)
}

TEST(BedGeometry, PlanHoldsTheBulkAtTheTargetVoidRatio) {
  std::vector<bb::TemplateSize> t;
  for (const auto& p : bb::default_stone_params()) {
    const auto mesh = bb::synthetic_stone(p);
    t.push_back({bb::mesh_mass_properties(mesh).volume, bb::measure_stone(mesh).sieve_size});
  }
  const bb::CrossSection xs;
  const auto slice = bb::plan_bed(bb::bed_preset("slice"), xs, bb::tbt2140_special(), t);
  const auto bench3 = bb::plan_bed(bb::bed_preset("bench3"), xs, bb::tbt2140_special(), t);
  // bench3 is three bays at full width: six slices.
  EXPECT_NEAR(bench3.bulk_volume, 6.0 * slice.bulk_volume, 1e-9);
  EXPECT_NEAR(slice.solid_volume * (1.0 + 0.332), slice.bulk_volume, 1e-12);
  EXPECT_NEAR(slice.stones.total_volume, slice.solid_volume, 0.01 * slice.solid_volume);
  EXPECT_LT(slice.stones.max_deviation, 0.02);
  EXPECT_THROW(bb::bed_preset("full9"), std::invalid_argument);
  bb::CrossSection bad;
  bad.side_slope = 0.1;
  try {
    bad.validate();
    FAIL() << "a 1:0.1 slope was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bed.side_slope"), std::string::npos);
  }
}
