#include "solver/mfbd/vtk.h"

#include "solver/common/atomic_file.h"
#include "solver/common/vtu_builder.h"

namespace bedtwin::mfbd {

void write_hex_vtu(const HexMesh& mesh, const Vec& u, const Vec& v, const Vec& a, const std::string& path) {
  const std::size_t n = mesh.nodes.size();
  std::vector<double> pts, du, dv, da;
  pts.reserve(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      const auto k = static_cast<Eigen::Index>(3 * i + c);
      const double ui = u.size() ? u(k) : 0.0;
      pts.push_back(mesh.nodes[i](c) + ui);
      du.push_back(ui);
      dv.push_back(v.size() ? v(k) : 0.0);
      da.push_back(a.size() ? a(k) : 0.0);
    }
  std::vector<std::int32_t> conn, offsets, material;
  std::vector<std::uint8_t> types;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
    for (int i : mesh.elements[e]) conn.push_back(i);
    offsets.push_back(static_cast<std::int32_t>(conn.size()));
    types.push_back(kVtkHexahedron);
    material.push_back(mesh.element_material.empty() ? 0 : mesh.element_material[e]);
  }
  VtuBuilder b;
  b.array("PointData", "displacement", "Float64", 3, du);
  b.array("PointData", "velocity", "Float64", 3, dv);
  b.array("PointData", "acceleration", "Float64", 3, da);
  b.array("CellData", "material", "Int32", 1, material);
  b.geometry(pts, conn, offsets, types);
  write_file_atomic(path, b.finish(n, mesh.elements.size()));
}

}  // namespace bedtwin::mfbd
