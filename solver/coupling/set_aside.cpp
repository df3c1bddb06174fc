#include "solver/coupling/set_aside.h"

#include <algorithm>

#include "solver/dem/mesh.h"

namespace bedtwin::coupling {

namespace {
void mesh_box(const dem::TriangleMesh& m, dem::Vec3& lo, dem::Vec3& hi) {
  lo = m.vertices.front(), hi = lo;
  for (const auto& v : m.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
}
}  // namespace

std::vector<double> mesh_overlaps(const dem::DemSystem& sys, int mesh, double above) {
  const dem::TriangleMesh& dm = sys.mesh(mesh);
  dem::Vec3 lo, hi;
  mesh_box(dm, lo, hi);
  std::vector<double> ov(static_cast<std::size_t>(sys.sphere_count()), 0.0);
  for (int sp = 0; sp < sys.sphere_count(); ++sp) {
    const dem::Vec3& x = sys.sphere_position(sp);
    const double r = sys.sphere_radius(sp);
    if (x.z() <= above || (x.array() < lo.array() - r).any() || (x.array() > hi.array() + r).any()) continue;
    for (const auto& tr : dm.triangles) {
      const auto cp = dem::closest_point_on_triangle(x, dm.vertices[tr[0]], dm.vertices[tr[1]], dm.vertices[tr[2]]);
      ov[static_cast<std::size_t>(sp)] = std::max(ov[static_cast<std::size_t>(sp)], r - (x - cp.point).norm());
    }
  }
  return ov;
}

std::vector<int> bodies_in_the_way(const dem::DemSystem& sys, int mesh, double bottom, const std::vector<double>& box_overlap) {
  dem::Vec3 lo, hi;
  mesh_box(sys.mesh(mesh), lo, hi);
  const std::vector<double> ov = mesh_overlaps(sys, mesh, bottom);
  std::vector<int> bodies;
  for (int sp = 0; sp < sys.sphere_count(); ++sp) {
    const dem::Vec3& x = sys.sphere_position(sp);
    const auto k = static_cast<std::size_t>(sp);
    // Deeper into the new surface than it stood against the box, or with its centre inside the
    // new sleeper's volume (the DEM does not see its top faces).
    const bool deeper = ov[k] - (k < box_overlap.size() ? box_overlap[k] : 0.0) > 0.02 * sys.sphere_radius(sp);
    const bool inside = x.z() > bottom && (x.array() > lo.array()).all() && (x.array() < hi.array()).all();
    if (deeper || inside) bodies.push_back(sys.sphere_body(sp));
  }
  std::sort(bodies.begin(), bodies.end());
  bodies.erase(std::unique(bodies.begin(), bodies.end()), bodies.end());
  return bodies;
}

void set_aside(dem::DemSystem& sys, const std::vector<int>& bodies) {
  if (bodies.empty() || sys.sphere_count() == 0) return;
  double zmax = -1e300;
  dem::Vec3 blo = sys.sphere_position(0), bhi = blo;
  for (int sp = 0; sp < sys.sphere_count(); ++sp) {
    zmax = std::max(zmax, sys.sphere_position(sp).z() + sys.sphere_radius(sp));
    blo = blo.cwiseMin(sys.sphere_position(sp)), bhi = bhi.cwiseMax(sys.sphere_position(sp));
  }
  const double pitch = 0.15;
  const int nx = std::max(1, static_cast<int>((bhi.x() - blo.x()) / pitch)), ny = std::max(1, static_cast<int>((bhi.y() - blo.y()) / pitch));
  for (std::size_t k = 0; k < bodies.size(); ++k) {
    const int i = static_cast<int>(k % static_cast<std::size_t>(nx)), j = static_cast<int>((k / static_cast<std::size_t>(nx)) % static_cast<std::size_t>(ny));
    const auto layer = static_cast<double>(k / static_cast<std::size_t>(nx * ny));
    const double x = blo.x() + (bhi.x() - blo.x()) * (i + 0.5) / nx, y = blo.y() + (bhi.y() - blo.y()) * (j + 0.5) / ny;
    sys.set_body_position(bodies[k], dem::Vec3(x, y, zmax + 0.3 + pitch * layer));
    sys.set_body_frozen(bodies[k], true);
  }
}

}  // namespace bedtwin::coupling
