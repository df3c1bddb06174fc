#include "solver/bed/sphere_fill.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <queue>
#include <stdexcept>

#include "solver/common/atomic_file.h"
#include "solver/common/vtu_builder.h"
#include "solver/dem/generate.h"

namespace bedtwin::bed {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

FilledStone fill_spheres(const TriangleMesh& mesh, const FillOptions& o) {
  if (o.spheres < 1 || o.spheres > 1000) throw std::invalid_argument("sphere filling: spheres must be 1–1000");
  if (o.resolution < 8 || o.resolution > 256) throw std::invalid_argument("sphere filling: resolution must be 8–256");
  check_closed_mesh(mesh, "stone '" + mesh.name + "'");
  const auto mp = mesh_mass_properties(mesh);
  const auto ms = measure_stone(mesh);
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (const auto& v : mesh.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  const double h = (hi - lo).maxCoeff() / o.resolution;
  Eigen::Vector3i n;
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, static_cast<int>(std::ceil((hi[a] - lo[a]) / h)));
  auto centre = [&](int i, int j, int k) { return Vec3(lo.x() + (i + 0.5) * h, lo.y() + (j + 0.5) * h, lo.z() + (k + 0.5) * h); };
  auto id = [&](int i, int j, int k) { return (static_cast<std::size_t>(k) * n.y() + j) * n.x() + i; };
  const std::size_t nv = static_cast<std::size_t>(n.x()) * n.y() * n.z();
  std::vector<std::uint8_t> inside(nv, 0), covered(nv, 0);
  std::vector<double> dist(nv, 0.0);
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const Vec3 p = centre(i, j, k);
        if (winding_number(mesh, p) > 0.5) {
          inside[id(i, j, k)] = 1;
          dist[id(i, j, k)] = surface_distance(mesh, p);
        }
      }
  const double rmin = o.min_radius * ms.sieve_size;
  // Surface points (area-weighted) a sphere "touches" when they lie within one voxel of it:
  // part of the gain, so that spheres spread over the faces and out to their corners and the
  // clump keeps the stone's outline and flat resting faces, not only its bulk.
  const std::vector<Vec3> surf = sample_surface(mesh, o.surface_points, 777);
  std::vector<std::uint8_t> touched(surf.size(), 0);
  long interior = 0;
  for (std::size_t q = 0; q < nv; ++q) interior += inside[q];
  // Weights: a voxel counts 1; all surface points together count surface_share of all voxels.
  const double w_surf = surf.empty() ? 0.0 : o.surface_share / (1.0 - o.surface_share) * interior / surf.size();
  auto surface_gain = [&](const Vec3& x, double r, bool mark) {
    long g = 0;
    for (std::size_t k = 0; k < surf.size(); ++k) {
      if (touched[k]) continue;
      if ((surf[k] - x).norm() - r < h) {
        ++g;
        if (mark) touched[k] = 1;
      }
    }
    return g;
  };
  auto coords = [&](std::size_t c) {
    return Eigen::Vector3i(static_cast<int>(c % n.x()), static_cast<int>((c / n.x()) % n.y()),
                           static_cast<int>(c / (static_cast<std::size_t>(n.x()) * n.y())));
  };
  // Calls f(voxel) for every voxel whose centre lies in candidate c's sphere.
  auto each_voxel_in = [&](std::size_t c, auto&& f) {
    const Eigen::Vector3i v = coords(c);
    const double r = dist[c];
    const int m = static_cast<int>(std::floor(r / h));
    for (int k = std::max(0, v.z() - m); k <= std::min(n.z() - 1, v.z() + m); ++k)
      for (int j = std::max(0, v.y() - m); j <= std::min(n.y() - 1, v.y() + m); ++j)
        for (int i = std::max(0, v.x() - m); i <= std::min(n.x() - 1, v.x() + m); ++i) {
          const double d2 = h * h * ((i - v.x()) * (i - v.x()) + (j - v.y()) * (j - v.y()) + (k - v.z()) * (k - v.z()));
          if (d2 <= r * r) f(id(i, j, k));
        }
  };
  auto gain = [&](std::size_t c) {
    const Eigen::Vector3i v = coords(c);
    double g = w_surf * surface_gain(centre(v.x(), v.y(), v.z()), dist[c], false);
    each_voxel_in(c, [&](std::size_t q) {
      if (inside[q] && !covered[q]) g += 1.0;
    });
    return g;
  };
  auto cover = [&](std::size_t c) {
    each_voxel_in(c, [&](std::size_t q) { covered[q] = 1; });
  };
  // Max-heap of (gain, −index): ties go to the lower index, so the result is deterministic.
  std::priority_queue<std::pair<double, long>> heap;
  for (std::size_t c = 0; c < nv; ++c)
    if (inside[c] && dist[c] >= rmin) heap.emplace(gain(c), -static_cast<long>(c));
  if (heap.empty()) throw std::runtime_error("stone '" + mesh.name + "': no interior point for a sphere of the minimum radius (mesh too thin or resolution too low)");
  std::vector<Vec3> centres;
  std::vector<double> radii;
  while (static_cast<int>(centres.size()) < o.spheres && !heap.empty()) {
    auto [g, negc] = heap.top();
    heap.pop();
    const std::size_t c = static_cast<std::size_t>(-negc);
    const double fresh = gain(c);
    if (fresh <= 0) continue;
    if (!heap.empty() && fresh < heap.top().first) {
      heap.emplace(fresh, negc);
      continue;
    }
    cover(c);
    const Eigen::Vector3i v = coords(c);
    surface_gain(centre(v.x(), v.y(), v.z()), dist[c], true);
    centres.push_back(centre(v.x(), v.y(), v.z()));
    radii.push_back(dist[c]);
  }

  FilledStone out;
  auto& sh = out.shape;
  sh.name = mesh.name;
  sh.volume = mp.volume;
  sh.principal_inertia = mp.principal_moments;
  sh.input_centroid = mp.centroid;
  sh.to_input = mp.principal_axes;
  sh.min_radius = 1e300;
  for (std::size_t q = 0; q < centres.size(); ++q) {
    sh.centres.push_back(mp.principal_axes.transpose() * (centres[q] - mp.centroid));
    sh.radii.push_back(radii[q]);
    sh.bounding_radius = std::max(sh.bounding_radius, sh.centres.back().norm() + radii[q]);
    sh.min_radius = std::min(sh.min_radius, radii[q]);
  }

  auto& rep = out.report;
  rep.name = mesh.name;
  rep.spheres = static_cast<int>(centres.size());
  rep.mesh_volume = mp.volume;
  rep.union_volume = dem::union_mass_properties(centres, radii, 400).volume;
  rep.volume_error = (rep.union_volume - rep.mesh_volume) / rep.mesh_volume;
  rep.sieve_size = ms.sieve_size;
  rep.equivalent_diameter = ms.equivalent_diameter;
  rep.min_radius = sh.min_radius;
  rep.max_radius = *std::max_element(radii.begin(), radii.end());
  auto clump_gap = [&](const Vec3& p) {  // distance from p (outside or on the spheres) to the clump
    double d = 1e300;
    for (std::size_t q = 0; q < centres.size(); ++q) d = std::min(d, (p - centres[q]).norm() - radii[q]);
    return std::max(0.0, d);
  };
  // Mesh → clump: vertices and area-weighted random surface points.
  double worst = 0.0, sum = 0.0;
  for (const auto& v : mesh.vertices) worst = std::max(worst, clump_gap(v));
  const auto samples = sample_surface(mesh, o.surface_samples, 12345);
  for (const auto& p : samples) {
    const double d = clump_gap(p);
    worst = std::max(worst, d);
    sum += d;
  }
  const double count = static_cast<double>(samples.size());
  rep.mean_surface_distance = sum / count;
  // Clump → mesh: exposed points of each sphere (Fibonacci lattice, 300 per sphere).
  const auto dirs = fibonacci_sphere(300);
  for (std::size_t q = 0; q < centres.size(); ++q)
    for (const auto& u : dirs) {
      const Vec3 p = centres[q] + radii[q] * u;
      bool exposed = true;
      for (std::size_t w = 0; w < centres.size() && exposed; ++w)
        if (w != q && (p - centres[w]).norm() < radii[w] * (1.0 - 1e-9)) exposed = false;
      if (exposed) worst = std::max(worst, surface_distance(mesh, p));
    }
  rep.hausdorff = worst;
  return out;
}

void write_clump_file(const FilledStone& s, const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  const auto& r = s.report;
  f.precision(9);
  f << "# " << r.name << ": " << r.spheres << " spheres (x y z r, m) in the stone's principal frame\n"
    << "# mesh volume " << r.mesh_volume << " m^3, principal inertia per unit density " << s.shape.principal_inertia.transpose()
    << " m^5\n# sieve size " << r.sieve_size << " m, volume error " << r.volume_error << ", Hausdorff " << r.hausdorff << " m\n";
  for (std::size_t q = 0; q < s.shape.centres.size(); ++q)
    f << s.shape.centres[q].x() << " " << s.shape.centres[q].y() << " " << s.shape.centres[q].z() << " " << s.shape.radii[q] << "\n";
  if (!f) throw std::runtime_error("write failed: " + path);
}

void write_clump_vtu(const FilledStone& s, const std::string& path) {
  const auto& c = s.shape;
  std::vector<double> pts, radius;
  std::vector<std::int32_t> conn, offsets;
  std::vector<std::uint8_t> types;
  for (std::size_t q = 0; q < c.centres.size(); ++q) {
    const Eigen::Vector3d x = c.to_input * c.centres[q] + c.input_centroid;
    pts.insert(pts.end(), {x.x(), x.y(), x.z()});
    radius.push_back(c.radii[q]);
    conn.push_back(static_cast<std::int32_t>(q));
    offsets.push_back(static_cast<std::int32_t>(q + 1));
    types.push_back(1);  // VTK_VERTEX
  }
  VtuBuilder b;
  b.array("PointData", "radius", "Float64", 1, radius);
  b.geometry(pts, conn, offsets, types);
  write_file_atomic(path, b.finish(c.centres.size(), c.centres.size()));
}

dem::ClumpShape scaled(const dem::ClumpShape& shape, double s, std::string name) {
  dem::ClumpShape c = shape;
  if (!name.empty()) c.name = std::move(name);
  for (auto& x : c.centres) x *= s;
  for (auto& r : c.radii) r *= s;
  c.volume *= s * s * s;
  c.principal_inertia *= std::pow(s, 5);
  c.input_centroid *= s;
  c.bounding_radius *= s;
  c.min_radius *= s;
  return c;
}

}  // namespace bedtwin::bed
