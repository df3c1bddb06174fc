#include "solver/mfbd/pad.h"

#include <cmath>
#include <map>
#include <stdexcept>

namespace bedtwin::mfbd {

double pad_modulus_estimate(const PadSpec& p, double area) {
  const double nu = p.poisson_ratio;
  const double e_oed = p.stiffness * p.thickness / area;
  return e_oed * (1 + nu) * (1 - 2 * nu) / (1 - nu);
}

namespace {
// The pad elements (material 1) of a mesh alone, as material 0, on all its nodes.
HexMesh pad_only(const HexMesh& mesh) {
  HexMesh m;
  m.nodes = mesh.nodes;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    if (mesh.element_material[e] == 1) {
      m.elements.push_back(mesh.elements[e]);
      m.element_material.push_back(0);
    }
  if (m.elements.empty()) throw std::invalid_argument("the mesh has no pad elements");
  return m;
}
}  // namespace

double pad_element_stiffness(const HexMesh& mesh, const Elastic& pad) {
  const HexMesh m = pad_only(mesh);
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

SprungPad split_pad(HexMesh& mesh, const SleeperGeometry& g, const PadSpec& p, double layer_factor) {
  if (!(layer_factor > 1)) throw std::invalid_argument("pad: the layer must be stiffer than the pad (layer_factor > 1)");
  const PadCalibration bonded = calibrate_pad(g, p);
  SprungPad sp;
  sp.layer = bonded.material;
  sp.layer.youngs_modulus *= layer_factor;
  sp.shear_per_area = bonded.material.youngs_modulus / (2 * (1 + bonded.material.poisson_ratio)) / p.thickness;
  const auto areas = bottom_tributary_areas(mesh, 0.0);  // the sleeper's bottom face
  std::map<int, double> area(areas.begin(), areas.end());
  std::map<int, int> copy;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
    if (mesh.element_material[e] != 1) continue;
    for (int& n : mesh.elements[e]) {
      if (std::abs(mesh.nodes[n].z()) > 1e-9) continue;
      auto it = copy.find(n);
      if (it == copy.end()) {
        if (!area.count(n)) throw std::invalid_argument("pad: an interface node is not on the sleeper's bottom face");
        it = copy.emplace(n, static_cast<int>(mesh.nodes.size())).first;
        mesh.nodes.push_back(mesh.nodes[n]);
      }
      n = it->second;
    }
  }
  if (copy.empty()) throw std::invalid_argument("pad: the mesh has no pad elements under the sleeper");
  for (const auto& [s, c] : copy) {
    sp.joints.push_back({s, c});
    sp.area.push_back(area.at(s));
  }
  // The pad's stiffness in proportion to this mesh's share of the sleeper's bottom (half a
  // sleeper carries half).
  double mesh_area = 0;
  for (double a : sp.area) mesh_area += a;
  const double k = p.stiffness * mesh_area / bonded.area;
  sp.k_layer = pad_element_stiffness(mesh, sp.layer);
  if (!(sp.k_layer > k)) throw std::runtime_error("pad: the layer is not stiffer than the pad");
  sp.k_springs = 1.0 / (1.0 / k - 1.0 / sp.k_layer);
  return sp;
}

void add_pad_joints(SpMat& K, const SprungPad& sp) {
  double total = 0;
  for (double a : sp.area) total += a;
  for (std::size_t j = 0; j < sp.joints.size(); ++j) {
    const auto [s, c] = sp.joints[j];
    for (int d = 0; d < 3; ++d) {
      const double k = d == 2 ? sp.k_springs * sp.area[j] / total : sp.shear_per_area * sp.area[j];
      const int a = 3 * s + d, b = 3 * c + d;
      K.coeffRef(a, a) += k;
      K.coeffRef(b, b) += k;
      K.coeffRef(a, b) -= k;
      K.coeffRef(b, a) -= k;
    }
  }
}

SpMat pad_stiffness_matrix(const HexMesh& mesh, const Elastic& pad, const SprungPad* sprung) {
  Assembled a = assemble(pad_only(mesh), {pad});
  if (sprung) add_pad_joints(a.K, *sprung);
  return a.K;
}

double sprung_pad_stiffness(const HexMesh& mesh, const SprungPad& sp) {
  const HexMesh m = pad_only(mesh);
  Assembled a = assemble(m, {sp.layer});
  add_pad_joints(a.K, sp);
  const int n = static_cast<int>(a.K.rows());
  std::vector<char> used(m.nodes.size(), 0), fixed(n, 0);
  for (const auto& el : m.elements)
    for (int i : el) used[i] = 1;
  double zmin = 0;
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    if (used[i]) zmin = std::min(zmin, m.nodes[i].z());
  std::vector<char> sleeper_side(m.nodes.size(), 0);
  for (const auto& [s, c] : sp.joints) sleeper_side[s] = 1;
  const double delta = 1e-4;
  Vec u = Vec::Zero(n);
  for (std::size_t i = 0; i < m.nodes.size(); ++i) {
    const bool held = sleeper_side[i] || (used[i] && std::abs(m.nodes[i].z() - zmin) < 1e-9) || (!used[i] && !sleeper_side[i]);
    if (!held) continue;
    for (int d = 0; d < 3; ++d) fixed[3 * i + d] = 1;
    if (sleeper_side[i]) u(3 * i + 2) = -delta;
  }
  const Vec full = solve_static(a.K, Vec::Zero(n), fixed, u);
  const Vec F = a.K * full;
  double force = 0;
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    if (sleeper_side[i]) force -= F(3 * static_cast<int>(i) + 2);
  return force / delta;
}

}  // namespace bedtwin::mfbd
