#include "solver/mfbd/pad.h"

#include <cmath>
#include <stdexcept>

namespace bedtwin::mfbd {

double pad_modulus_estimate(const PadSpec& p, double area) {
  const double nu = p.poisson_ratio;
  const double e_oed = p.stiffness * p.thickness / area;
  return e_oed * (1 + nu) * (1 - 2 * nu) / (1 - nu);
}

double pad_element_stiffness(const HexMesh& mesh, const Elastic& pad) {
  HexMesh m;
  m.nodes = mesh.nodes;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    if (mesh.element_material[e] == 1) {
      m.elements.push_back(mesh.elements[e]);
      m.element_material.push_back(0);
    }
  if (m.elements.empty()) throw std::invalid_argument("the mesh has no pad elements");
  double zmin = 0;
  for (const auto& el : m.elements)
    for (int n : el) zmin = std::min(zmin, m.nodes[n].z());
  const Assembled a = assemble(m, {pad});
  const int n = static_cast<int>(a.K.rows());
  std::vector<char> fixed(n, 0);
  Vec u = Vec::Zero(n);
  std::vector<char> used(m.nodes.size(), 0);
  for (const auto& el : m.elements)
    for (int i : el) used[i] = 1;
  const double delta = 1e-4;
  std::vector<int> top;
  for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
    const double z = m.nodes[i].z();
    if (!used[i] || std::abs(z - zmin) < 1e-9 || std::abs(z) < 1e-9) {
      for (int d = 0; d < 3; ++d) fixed[3 * i + d] = 1;
      if (used[i] && std::abs(z) < 1e-9) {
        u(3 * i + 2) = -delta;
        top.push_back(i);
      }
    }
  }
  const Vec full = solve_static(a.K, Vec::Zero(n), fixed, u);
  const Vec F = a.K * full;
  double force = 0;
  for (int i : top) force -= F(3 * i + 2);
  return force / delta;
}

PadCalibration calibrate_pad(const SleeperGeometry& geometry, const PadSpec& p) {
  SleeperGeometry g = geometry;
  g.pad_thickness = p.thickness;
  const HexMesh mesh = sleeper_mesh(g);
  PadCalibration c;
  for (const auto& [node, a] : bottom_tributary_areas(mesh, -p.thickness)) c.area += a;
  c.estimate_E = pad_modulus_estimate(p, c.area);
  Elastic pad{c.estimate_E, p.poisson_ratio, p.density};
  c.estimate_stiffness = pad_element_stiffness(mesh, pad);
  pad.youngs_modulus = c.estimate_E * p.stiffness / c.estimate_stiffness;
  c.material = pad;
  c.stiffness = pad_element_stiffness(mesh, pad);
  return c;
}

double add_spring_bed(SpMat& K, const HexMesh& mesh, double z0, double k_total) {
  const auto areas = bottom_tributary_areas(mesh, z0);
  double total = 0;
  for (const auto& [n, a] : areas) total += a;
  if (!(total > 0)) throw std::invalid_argument("no face at the spring bed's height");
  for (const auto& [n, a] : areas) add_ground_spring(K, 3 * n + 2, k_total * a / total);
  return total;
}

}  // namespace bedtwin::mfbd
