#include "solver/mfbd/mesh.h"

#include <cmath>
#include <stdexcept>

namespace bedtwin::mfbd {

ElementNodes HexMesh::element_nodes(int e) const {
  ElementNodes x;
  for (int i = 0; i < 8; ++i) x[i] = nodes[elements[e][i]];
  return x;
}

std::vector<int> HexMesh::nodes_where(const std::function<bool(const Vec3&)>& pred) const {
  std::vector<int> out;
  for (int n = 0; n < static_cast<int>(nodes.size()); ++n)
    if (pred(nodes[n])) out.push_back(n);
  return out;
}

double HexMesh::volume() const {
  double v = 0;
  for (int e = 0; e < static_cast<int>(elements.size()); ++e) v += hex8_volume(element_nodes(e));
  return v;
}

namespace {

// Elements of a structured block whose node (i, j, k) has index id(i, j, k).
template <class Id>
void add_block(HexMesh& m, int nx, int ny, int nz, Id id, int material) {
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        m.elements.push_back({id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k), id(i, j, k + 1),
                              id(i + 1, j, k + 1), id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1)});
        m.element_material.push_back(material);
      }
}

}  // namespace

HexMesh box_mesh(double L, double b, double h, int nx, int ny, int nz) {
  if (nx < 1 || ny < 1 || nz < 1 || !(L > 0 && b > 0 && h > 0)) throw std::invalid_argument("box_mesh: bad size");
  HexMesh m;
  m.nx = nx;
  m.ny = ny;
  m.nz = nz;
  auto id = [&](int i, int j, int k) { return (i * (ny + 1) + j) * (nz + 1) + k; };
  for (int i = 0; i <= nx; ++i)
    for (int j = 0; j <= ny; ++j)
      for (int k = 0; k <= nz; ++k) m.nodes.emplace_back(L * i / nx, b * (static_cast<double>(j) / ny - 0.5), h * k / nz);
  add_block(m, nx, ny, nz, id, 0);
  return m;
}

HexMesh keep_elements(const HexMesh& mesh, const std::function<bool(const Vec3&)>& keep) {
  HexMesh out;
  out.nx = mesh.nx;
  out.ny = mesh.ny;
  out.nz = mesh.nz;
  std::vector<int> renumber(mesh.nodes.size(), -1);
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
    bool in = true;
    for (int n : mesh.elements[e]) in = in && keep(mesh.nodes[static_cast<std::size_t>(n)]);
    if (!in) continue;
    std::array<int, 8> el{};
    for (int k = 0; k < 8; ++k) {
      int& r = renumber[static_cast<std::size_t>(mesh.elements[e][k])];
      if (r < 0) {
        r = static_cast<int>(out.nodes.size());
        out.nodes.push_back(mesh.nodes[static_cast<std::size_t>(mesh.elements[e][k])]);
      }
      el[k] = r;
    }
    out.elements.push_back(el);
    out.element_material.push_back(mesh.element_material[e]);
  }
  return out;
}

Section sleeper_section(const SleeperGeometry& g, double x) {
  const double s = std::min(std::abs(x) / g.rail_seat_x, 1.0);  // 0 at the centre, 1 from the rail seat out
  return {g.height_centre + s * (g.height_rail_seat - g.height_centre),
          g.bottom_width_centre + s * (g.bottom_width_rail_seat - g.bottom_width_centre),
          g.top_width_centre + s * (g.top_width_rail_seat - g.top_width_centre)};
}

HexMesh sleeper_mesh(const SleeperGeometry& g) {
  if (g.nx < 2 || g.ny < 1 || g.nz < 1) throw std::invalid_argument("sleeper mesh needs nx >= 2, ny >= 1, nz >= 1");
  if (!(g.length > 2 * g.rail_seat_x && g.rail_seat_x > 0)) throw std::invalid_argument("sleeper: rail seats outside the length");
  HexMesh m;
  m.nx = g.nx;
  m.ny = g.ny;
  m.nz = g.nz;
  const int nzp = g.pad_thickness > 0 ? std::max(1, g.pad_layers) : 0;
  const int layers = g.nz + nzp;  // node layers above the lowest: pad ones first
  auto id = [&](int i, int j, int k) { return (i * (g.ny + 1) + j) * (layers + 1) + k; };
  for (int i = 0; i <= g.nx; ++i) {
    const double x = -0.5 * g.length + g.length * i / g.nx;
    const Section s = sleeper_section(g, x);
    for (int j = 0; j <= g.ny; ++j) {
      const double eta = static_cast<double>(j) / g.ny - 0.5;
      for (int k = 0; k <= layers; ++k) {
        if (k < nzp) {  // pad: vertical walls under the sleeper's bottom outline
          const double z = -g.pad_thickness * (1.0 - static_cast<double>(k) / nzp);
          m.nodes.emplace_back(x, eta * s.bottom_width, z);
        } else {
          const double f = static_cast<double>(k - nzp) / g.nz;
          m.nodes.emplace_back(x, eta * (s.bottom_width + f * (s.top_width - s.bottom_width)), f * s.height);
        }
      }
    }
  }
  if (nzp > 0) add_block(m, g.nx, g.ny, nzp, id, 1);
  add_block(m, g.nx, g.ny, g.nz, [&](int i, int j, int k) { return id(i, j, k + nzp); }, 0);
  return m;
}

}  // namespace bedtwin::mfbd
