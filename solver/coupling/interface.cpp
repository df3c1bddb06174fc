#include "solver/coupling/interface.h"

#include <algorithm>
#include <array>
#include <map>
#include <stdexcept>

namespace bedtwin::coupling {

namespace {

// Local faces of the hex8, ordered so the normal (b − a) × (c − a) points outward.
constexpr std::array<std::array<int, 4>, 6> kFaces = {{{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                                       {2, 3, 7, 6}, {0, 4, 7, 3}, {1, 2, 6, 5}}};
// Which natural coordinate is fixed on each face, and its value.
constexpr std::array<std::pair<int, double>, 6> kFaceCoordinate = {
    {{2, -1.0}, {2, 1.0}, {1, -1.0}, {1, 1.0}, {0, -1.0}, {0, 1.0}}};

}  // namespace

Surface extract_surface(const HexMesh& mesh, const std::function<bool(const mfbd::Vec3&, const mfbd::Vec3&)>& keep) {
  std::map<std::array<int, 4>, int> count;
  for (const auto& el : mesh.elements)
    for (const auto& f : kFaces) {
      std::array<int, 4> key = {el[f[0]], el[f[1]], el[f[2]], el[f[3]]};
      std::sort(key.begin(), key.end());
      ++count[key];
    }
  Surface s;
  std::map<int, int> vertex_of;
  auto vertex = [&](int node) {
    auto [it, fresh] = vertex_of.emplace(node, static_cast<int>(s.nodes.size()));
    if (fresh) {
      s.nodes.push_back(node);
      s.mesh.vertices.push_back(mesh.nodes[node]);
    }
    return it->second;
  };
  for (int e = 0; e < static_cast<int>(mesh.elements.size()); ++e) {
    const auto& el = mesh.elements[e];
    for (int f = 0; f < 6; ++f) {
      std::array<int, 4> q = {el[kFaces[f][0]], el[kFaces[f][1]], el[kFaces[f][2]], el[kFaces[f][3]]};
      std::array<int, 4> key = q;
      std::sort(key.begin(), key.end());
      if (count[key] != 1) continue;
      const mfbd::Vec3 &a = mesh.nodes[q[0]], &b = mesh.nodes[q[1]], &c = mesh.nodes[q[2]], &d = mesh.nodes[q[3]];
      const mfbd::Vec3 n = (c - a).cross(d - b).normalized();
      if (!keep(0.25 * (a + b + c + d), n)) continue;
      const int v0 = vertex(q[0]), v1 = vertex(q[1]), v2 = vertex(q[2]), v3 = vertex(q[3]);
      s.mesh.triangles.push_back({v0, v1, v2});
      s.mesh.triangles.push_back({v0, v2, v3});
      for (int k = 0; k < 2; ++k) {
        s.tri_element.push_back(e);
        s.tri_face.push_back(f);
      }
    }
  }
  if (s.mesh.triangles.empty()) throw std::invalid_argument("no surface faces selected for the DEM");
  return s;
}

void surface_state(const HexMesh& mesh, const Surface& s, const Vec& u, const Vec& v, std::vector<dem::Vec3>& x,
                   std::vector<dem::Vec3>& xv) {
  x.resize(s.nodes.size());
  xv.resize(s.nodes.size());
  for (std::size_t k = 0; k < s.nodes.size(); ++k) {
    const int n = s.nodes[k];
    x[k] = mesh.nodes[n] + u.segment<3>(3 * n);
    xv[k] = v.size() ? dem::Vec3(v.segment<3>(3 * n)) : dem::Vec3::Zero();
  }
}

namespace {

// Shape-function weights of a contact point in its element (Eq. 9), and (`on_face`) the same on
// the element's face: the point's face coordinate set to the face's, the others clamped to it,
// so the weights are ≥ 0 and sit on the face's four nodes alone. The force goes by the first (it
// keeps the moment); a contact's stiffness and dashpots, lumped on the diagonal, by the second
// (a lumped stiffness is never negative, and none falls on the nodes behind the face).
std::array<double, 8> contact_weights(const HexMesh& mesh, const Surface& s, const Vec& u, const dem::DemSystem::MeshLoad& l,
                                      int& element, TransferScratch& scratch, std::array<double, 8>* on_face = nullptr) {
  const int e = s.tri_element.at(l.tri), f = s.tri_face.at(l.tri);
  element = e;
  if (scratch.built[e] != scratch.call) {
    const auto& el = mesh.elements[e];
    mfbd::ElementNodes x;
    for (int i = 0; i < 8; ++i) x[i] = mesh.nodes[el[i]] + u.segment<3>(3 * el[i]);
    scratch.maps[e] = mfbd::Hex8Map(x);
    scratch.built[e] = scratch.call;
  }
  // First guess: the triangle's barycentric weights on its corners' natural coordinates
  // (triangles (a, b, c) and (a, c, d) of the face quad a b c d).
  const auto& q = kFaces[f];
  const bool first = l.tri % 2 == 0;
  const int corner[3] = {q[0], first ? q[1] : q[2], first ? q[2] : q[3]};
  mfbd::Vec3 xi = mfbd::Vec3::Zero();
  for (int k = 0; k < 3; ++k) xi += l.bary(k) * mfbd::kHex8Natural[corner[k]];
  if (!scratch.maps[e].natural(l.point, xi, l.bary.sum() > 0.5)) {
    // A point the element map cannot reach (it should not happen on a face): the face centre.
    xi = mfbd::Vec3::Zero();
    xi(kFaceCoordinate[f].first) = kFaceCoordinate[f].second;
  }
  // A point of a triangle lies on the element's bilinear face up to the face's warp; the
  // shape functions at its own ξ reproduce it exactly (so the moment is kept), and only a
  // point clearly outside the element is pulled back onto the face.
  const auto onto_face = [&](mfbd::Vec3 z) {
    z(kFaceCoordinate[f].first) = kFaceCoordinate[f].second;
    for (int j = 0; j < 3; ++j) z(j) = std::clamp(z(j), -1.0, 1.0);
    return z;
  };
  if (on_face) *on_face = mfbd::hex8_shape(onto_face(xi));
  if (xi.cwiseAbs().maxCoeff() > 1.05) xi = onto_face(xi);
  return mfbd::hex8_shape(xi);
}

}  // namespace

void transfer(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads, Vec& F,
              Vec& k, Vec& c) {
  TransferScratch scratch;
  transfer(mesh, s, u, loads, F, k, c, scratch);
}

void transfer(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads, Vec& F,
              Vec& k, Vec& c, TransferScratch& scratch) {
  if (scratch.maps.size() != mesh.elements.size()) {
    scratch.maps.assign(mesh.elements.size(), mfbd::Hex8Map());
    scratch.built.assign(mesh.elements.size(), 0);
    scratch.call = 0;
  }
  if (++scratch.call == 0) {  // wrapped around: forget every stamp
    std::fill(scratch.built.begin(), scratch.built.end(), 0u);
    scratch.call = 1;
  }
  for (const auto& l : loads) {
    int e = 0;
    std::array<double, 8> Nf{};
    const auto N = contact_weights(mesh, s, u, l, e, scratch, k.size() || c.size() ? &Nf : nullptr);
    // Diagonals of a n nᵀ + b (I − n nᵀ).
    const dem::Vec3 nn = l.normal.cwiseProduct(l.normal);
    const auto along_and_across = [&nn](double a, double b) {
      return dem::Vec3(std::max(0.0, a) * nn + std::max(0.0, b) * (dem::Vec3::Ones() - nn).cwiseMax(0.0));  // |n| may round above 1
    };
    const dem::Vec3 kl = along_and_across(l.stiffness, l.tangent_stiffness);
    const dem::Vec3 cl = along_and_across(l.damping, l.tangent_damping);
    for (int i = 0; i < 8; ++i) {
      const int node = mesh.elements[e][i];
      if (F.size()) F.segment<3>(3 * node) += N[i] * l.force;
      if (Nf[i] == 0.0) continue;  // not on the touched face: no stiffness (the entry stays an exact 0)
      if (k.size()) k.segment<3>(3 * node) += Nf[i] * kl;
      if (c.size()) c.segment<3>(3 * node) += Nf[i] * cl;
    }
  }
}

Vec nodal_forces(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads) {
  Vec F = Vec::Zero(3 * static_cast<int>(mesh.nodes.size())), none, none2;
  transfer(mesh, s, u, loads, F, none, none2);
  return F;
}

Vec interface_stiffness(const HexMesh& mesh, const Surface& s, const Vec& u, const std::vector<dem::DemSystem::MeshLoad>& loads) {
  Vec k = Vec::Zero(3 * static_cast<int>(mesh.nodes.size())), none, none2;
  transfer(mesh, s, u, loads, none, k, none2);
  return k;
}

}  // namespace bedtwin::coupling
