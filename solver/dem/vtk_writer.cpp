#include "solver/dem/vtk_writer.h"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "solver/common/atomic_file.h"
#include "solver/common/vtu_builder.h"
#include "solver/dem/system.h"

namespace bedtwin::dem {

using bedtwin::write_file_atomic;
using bedtwin::VtuBuilder;

namespace {

void push3(std::vector<double>& v, const Vec3& a) {
  v.push_back(a.x());
  v.push_back(a.y());
  v.push_back(a.z());
}

}  // namespace

void write_particles_vtu(const DemSystem& sys, const std::string& path) {
  const int n = sys.sphere_count();
  std::vector<double> pts, vel, omega, force, radius;
  std::vector<std::int32_t> body, mat, conn, offsets, frozen;
  std::vector<std::uint8_t> types;
  const bool any_frozen = sys.frozen_count() > 0;
  for (int s = 0; s < n; ++s) {
    if (any_frozen) frozen.push_back(sys.body_frozen(sys.sphere_body(s)) ? 1 : 0);
    push3(pts, sys.sphere_position(s));
    push3(vel, sys.sphere_velocity(s));
    push3(omega, sys.body_angular_velocity(sys.sphere_body(s)));
    push3(force, sys.sphere_force(s));
    radius.push_back(sys.sphere_radius(s));
    body.push_back(sys.body_id(sys.sphere_body(s)));
    mat.push_back(sys.sphere_material(s));
    conn.push_back(s);
    offsets.push_back(s + 1);
    types.push_back(1);  // VTK_VERTEX
  }
  VtuBuilder b;
  b.array("PointData", "radius", "Float64", 1, radius);
  b.array("PointData", "velocity", "Float64", 3, vel);
  b.array("PointData", "angular_velocity", "Float64", 3, omega);
  b.array("PointData", "force", "Float64", 3, force);
  b.array("PointData", "clump_id", "Int32", 1, body);
  b.array("PointData", "material", "Int32", 1, mat);
  if (any_frozen) b.array("PointData", "frozen", "Int32", 1, frozen);
  b.geometry(pts, conn, offsets, types);
  write_file_atomic(path, b.finish(n, n));
}

void write_contacts_vtu(const DemSystem& sys, const std::string& path) {
  const auto cs = sys.contacts();
  std::vector<double> pts, fmag, fn, fvec;
  std::vector<std::int32_t> conn, offsets, kind;
  std::vector<std::uint8_t> types;
  int np = 0;
  for (const auto& c : cs) {
    const Vec3 a = sys.sphere_position(c.i);
    const Vec3 b = c.other;
    push3(pts, a);
    push3(pts, b);
    conn.push_back(np);
    conn.push_back(np + 1);
    np += 2;
    offsets.push_back(np);
    types.push_back(3);  // VTK_LINE
    const Vec3 dir = (a - b).normalized();
    fmag.push_back(c.force.norm());
    fn.push_back(c.force.dot(dir));
    push3(fvec, c.force);
    kind.push_back(c.j >= 0 ? 0 : 1);
  }
  VtuBuilder b;
  b.array("CellData", "force_magnitude", "Float64", 1, fmag);
  b.array("CellData", "normal_force", "Float64", 1, fn);
  b.array("CellData", "force", "Float64", 3, fvec);
  b.array("CellData", "wall_contact", "Int32", 1, kind);
  b.geometry(pts, conn, offsets, types);
  write_file_atomic(path, b.finish(static_cast<std::size_t>(np), cs.size()));
}

void write_mesh_vtu(const DemSystem& sys, int m, const std::string& path) {
  const TriangleMesh& mesh = sys.mesh(m);
  std::vector<double> pts, load, vel;
  std::vector<std::int32_t> conn, offsets;
  std::vector<std::uint8_t> types;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    push3(pts, mesh.vertices[v]);
    push3(load, sys.mesh_vertex_forces(m)[v]);
    push3(vel, mesh.vertex_velocities[v]);
  }
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) conn.push_back(mesh.triangles[t][k]);
    offsets.push_back(static_cast<std::int32_t>(3 * (t + 1)));
    types.push_back(5);  // VTK_TRIANGLE
  }
  VtuBuilder b;
  b.array("PointData", "contact_load", "Float64", 3, load);
  b.array("PointData", "velocity", "Float64", 3, vel);
  b.geometry(pts, conn, offsets, types);
  write_file_atomic(path, b.finish(mesh.vertices.size(), mesh.triangles.size()));
}

void PvdCollection::add(double time, const std::string& file) {
  entries_.emplace_back(time, file);
  write();
}

void PvdCollection::write() const {
  std::ostringstream x;
  x.precision(12);
  x << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
  for (const auto& [t, f] : entries_)
    x << "<DataSet timestep=\"" << t << "\" part=\"0\" file=\"" << f << "\"/>\n";
  x << "</Collection>\n</VTKFile>\n";
  write_file_atomic(path_, x.str());
}

}  // namespace bedtwin::dem
