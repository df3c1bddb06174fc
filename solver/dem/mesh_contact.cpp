// Sphere–triangle-mesh contact for DemSystem.
//
// Each sphere collects the closest points of its candidate triangles that it overlaps, and
// keeps one contact per touched feature: the same edge or vertex seen from several triangles
// (or the same point filed under different features by rounding) counts once, and an edge (vertex) contact is dropped when its normal leans over an adjacent
// triangle (incident edge), because that triangle's face (edge) contact already carries it.
// On a flat, finely triangulated floor a sphere so feels exactly one contact, equal to the
// plane's. Contact history is matched to the previous step's contacts of the same sphere and
// mesh by nearest contact point, so it survives crossing from triangle to triangle.
#include <algorithm>
#include <limits>
#include <unordered_map>

#include "solver/dem/system.h"

#include "solver/dem/parallel.h"

namespace bedtwin::dem {

#include "solver/dem/contact_kernel.inl"

namespace {
constexpr double kLean = 1e-9;  // tolerance of the shadowing tests (cosine)

struct Hit {
  int tri;
  Feature feature;
  int key;  // face: triangle; edge: edge id; vertex: vertex id
  Vec3 point;
  Vec3 bary;
  double dist;
};
}  // namespace

int DemSystem::add_mesh(TriangleMesh m, int material) {
  if (material < 0 || material >= nmat_) throw std::invalid_argument("mesh material index out of range");
  if (m.triangles.empty()) throw std::invalid_argument("mesh '" + m.name + "' has no triangles");
  if (m.tri_edges.size() != m.triangles.size()) m.build_topology();
  m.material = material;
  if (m.vertex_velocities.size() != m.vertices.size()) m.vertex_velocities.assign(m.vertices.size(), Vec3::Zero());
  meshes_.push_back(std::move(m));
  mesh_velocity_.push_back(Vec3::Zero());
  mesh_spin_.emplace_back();
  mesh_ref_.push_back(meshes_.back().vertices);
  mesh_vertex_forces_.emplace_back(meshes_.back().vertices.size(), Vec3::Zero());
  prepared_ = false;
  return static_cast<int>(meshes_.size()) - 1;
}

void DemSystem::retire_mesh(int m) {
  TriangleMesh& mesh = meshes_.at(m);
  mesh.triangles.clear();
  mesh.edge_vertices.clear();
  mesh.tri_edges.clear();
  mesh.edge_tris.clear();
  mesh.vertex_first.clear();
  mesh.vertex_edges.clear();
  mesh.vertex_rep.clear();
  mesh_velocity_[m] = Vec3::Zero();
  mesh_spin_[m] = MeshSpin{};
  std::fill(mesh.vertex_velocities.begin(), mesh.vertex_velocities.end(), Vec3::Zero());
  // Its contacts find no triangle at the next force evaluation and end there, as contacts that
  // open do (their stored spring energy counted as dissipated).
  if (prepared_) find_mesh_candidates();
}

void DemSystem::set_mesh_velocity(int m, const Vec3& v) {
  if (mesh_spin_.at(m).on) {
    // The rotation goes on about the centre where it is now, which moves at the new velocity.
    MeshSpin& sp = mesh_spin_[m];
    const double t = time();
    sp.centre += (t - sp.t0) * mesh_velocity_[m];
    sp.x0 = meshes_[m].vertices;
    sp.t0 = t;
    mesh_velocity_[m] = v;
    place_spinning_mesh(m, t);
    return;
  }
  mesh_velocity_.at(m) = v;
  std::fill(meshes_[m].vertex_velocities.begin(), meshes_[m].vertex_velocities.end(), v);
}

void DemSystem::set_mesh_rotation(int m, const Vec3& omega, const Vec3& centre) {
  if (!omega.allFinite() || !centre.allFinite())
    throw std::invalid_argument("mesh '" + meshes_.at(m).name + "': angular velocity and centre must be finite");
  MeshSpin& sp = mesh_spin_.at(m);
  sp.on = omega.squaredNorm() > 0.0;
  sp.omega = omega;
  sp.centre = centre;
  sp.t0 = time();
  sp.x0 = meshes_[m].vertices;
  if (sp.on) place_spinning_mesh(m, sp.t0);
  else std::fill(meshes_[m].vertex_velocities.begin(), meshes_[m].vertex_velocities.end(), mesh_velocity_[m]);
}

void DemSystem::place_spinning_mesh(int m, double t) {
  const MeshSpin& sp = mesh_spin_[m];
  TriangleMesh& mesh = meshes_[m];
  const double tau = t - sp.t0;
  const Vec3 c = sp.centre + tau * mesh_velocity_[m];
  const double rate = sp.omega.norm();
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(rate * tau, sp.omega / rate).toRotationMatrix();
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    mesh.vertices[v] = c + rot * (sp.x0[v] - sp.centre);
    mesh.vertex_velocities[v] = mesh_velocity_[m] + sp.omega.cross(mesh.vertices[v] - c);
  }
}

void DemSystem::set_mesh_vertices(int m, const std::vector<Vec3>& x, const std::vector<Vec3>& v) {
  TriangleMesh& mesh = meshes_.at(m);
  if (x.size() != mesh.vertices.size() || v.size() != mesh.vertices.size())
    throw std::invalid_argument("mesh '" + mesh.name + "': expected " + std::to_string(mesh.vertices.size()) +
                                " vertex positions and velocities");
  mesh.vertices = x;
  mesh.vertex_velocities = v;
  mesh_velocity_[m] = Vec3::Zero();
  mesh_spin_[m] = MeshSpin{};
}

Vec3 DemSystem::mesh_force(int m) const {
  Vec3 f = Vec3::Zero();
  for (const Vec3& v : mesh_vertex_forces_.at(m)) f += v;
  return f;
}

void DemSystem::find_mesh_candidates() {
  const int n = sphere_count();
  mesh_cand_first_.assign(n + 1, 0);
  mesh_cand_.clear();
  mesh_contacts_.resize(n);
  mesh_touching_valid_ = false;
  if (meshes_.empty() || n == 0) return;
  double rmax = 0;
  for (double r : s_r_) rmax = std::max(rmax, r);
  const double h = 2.0 * rmax + skin_;
  const double inv_h = 1.0 / h;
  auto cell = [&](double v) { return static_cast<std::int64_t>(std::floor(v * inv_h)); };
  auto key = [](std::int64_t i, std::int64_t j, std::int64_t k) {
    return static_cast<std::uint64_t>((i * 73856093) ^ (j * 19349663) ^ (k * 83492791));
  };
  std::vector<std::vector<MeshCandidate>> per(n);
  for (int m = 0; m < mesh_count(); ++m) {
    const TriangleMesh& mesh = meshes_[m];
    std::unordered_map<std::uint64_t, std::vector<int>> grid;
    // The mesh's bounds: a sphere farther than its reach outside them has no candidate (most of a
    // bed, around a sleeper), so it is not looked up in the grid at all.
    Vec3 mlo = Vec3::Constant(std::numeric_limits<double>::infinity()), mhi = -mlo;
    for (int t = 0; t < static_cast<int>(mesh.triangles.size()); ++t) {
      Vec3 lo = mesh.vertices[mesh.triangles[t][0]], hi = lo;
      for (int k = 1; k < 3; ++k) {
        lo = lo.cwiseMin(mesh.vertices[mesh.triangles[t][k]]);
        hi = hi.cwiseMax(mesh.vertices[mesh.triangles[t][k]]);
      }
      mlo = mlo.cwiseMin(lo), mhi = mhi.cwiseMax(hi);
      for (auto i = cell(lo.x()); i <= cell(hi.x()); ++i)
        for (auto j = cell(lo.y()); j <= cell(hi.y()); ++j)
          for (auto k = cell(lo.z()); k <= cell(hi.z()); ++k) grid[key(i, j, k)].push_back(t);
    }
    parallel_range(n, settings_.threads, [&](int lo_, int hi_) {
      for (int s = lo_; s < hi_; ++s) {
        const Vec3 x = s_x_[s];
        const double reach = s_r_[s] + skin_;
        if ((x.array() < mlo.array() - reach).any() || (x.array() > mhi.array() + reach).any()) continue;
        std::vector<int> tris;
        for (int di = -1; di <= 1; ++di)
          for (int dj = -1; dj <= 1; ++dj)
            for (int dk = -1; dk <= 1; ++dk) {
              const auto it = grid.find(key(cell(x.x()) + di, cell(x.y()) + dj, cell(x.z()) + dk));
              if (it != grid.end()) tris.insert(tris.end(), it->second.begin(), it->second.end());
            }
        std::sort(tris.begin(), tris.end());
        tris.erase(std::unique(tris.begin(), tris.end()), tris.end());
        for (int t : tris) {
          const auto& tr = mesh.triangles[t];
          const ClosestPoint cp = closest_point_on_triangle(x, mesh.vertices[tr[0]], mesh.vertices[tr[1]], mesh.vertices[tr[2]]);
          if ((x - cp.point).squaredNorm() < reach * reach) per[s].push_back({m, t});
        }
      }
    });
  }
  for (int s = 0; s < n; ++s) {
    mesh_cand_.insert(mesh_cand_.end(), per[s].begin(), per[s].end());
    mesh_cand_first_[s + 1] = static_cast<int>(mesh_cand_.size());
  }
  for (int m = 0; m < mesh_count(); ++m) mesh_ref_[m] = meshes_[m].vertices;
}

void DemSystem::mesh_contacts_of(int i, double& diss, double& mwork, Vec3& fsum, Vec3& tsum,
                                 bool& too_deep) {
  const Vec3 x = s_x_[i];
  const double r = s_r_[i];
  std::vector<MeshContact>& old = mesh_contacts_[i];
  std::vector<MeshContact> now;
  const int c0 = mesh_cand_first_[i], c1 = mesh_cand_first_[i + 1];
  for (int m = 0; m < mesh_count(); ++m) {
    const TriangleMesh& mesh = meshes_[m];
    std::vector<Hit> hits;
    for (int c = c0; c < c1; ++c) {
      if (mesh_cand_[c].mesh != m) continue;
      const int t = mesh_cand_[c].tri;
      const auto& tr = mesh.triangles[t];
      const ClosestPoint cp = closest_point_on_triangle(x, mesh.vertices[tr[0]], mesh.vertices[tr[1]], mesh.vertices[tr[2]]);
      const double d2 = (x - cp.point).squaredNorm();
      if (d2 >= r * r || d2 == 0.0) continue;
      int key = t;
      if (cp.feature == Feature::kEdge) key = mesh.tri_edges[t][cp.index];
      if (cp.feature == Feature::kVertex) key = mesh.rep(tr[cp.index]);
      hits.push_back({t, cp.feature, key, cp.point, Vec3(cp.u, cp.v, cp.w), std::sqrt(d2)});
    }
    // One contact per touched point: the same edge or vertex seen from several triangles, or a
    // point on a shared edge that rounding files as a face of one triangle and an edge of the
    // other, count once (faces first).
    std::stable_sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) { return a.feature < b.feature; });
    const double eps2 = 1e-18 * r * r;
    std::size_t kept = 0;
    for (std::size_t k = 0; k < hits.size(); ++k) {
      bool dup = false;
      for (std::size_t q = 0; q < kept && !dup; ++q)
        dup = (hits[q].feature == hits[k].feature && hits[q].key == hits[k].key) ||
              (hits[q].point - hits[k].point).squaredNorm() <= eps2;
      if (!dup) hits[kept++] = hits[k];
    }
    hits.resize(kept);
    for (const Hit& hit : hits) {
      const Vec3 n = (x - hit.point) / hit.dist;
      bool shadowed = false;
      if (hit.feature == Feature::kEdge) {
        const auto& ev = mesh.edge_vertices[hit.key];
        const Vec3 a = mesh.vertices[ev[0]], e = (mesh.vertices[ev[1]] - a).normalized();
        for (int t : mesh.edge_tris[hit.key]) {
          if (t < 0) continue;
          const auto& tr = mesh.triangles[t];
          int third = tr[0];
          for (int k = 0; k < 3; ++k)
            if (mesh.rep(tr[k]) != ev[0] && mesh.rep(tr[k]) != ev[1]) third = tr[k];
          Vec3 into = mesh.vertices[third] - a;
          into -= into.dot(e) * e;
          if (n.dot(into.normalized()) > kLean) shadowed = true;
        }
      } else if (hit.feature == Feature::kVertex) {
        const Vec3 v = mesh.vertices[hit.key];
        for (int k = mesh.vertex_first[hit.key]; k < mesh.vertex_first[hit.key + 1] && !shadowed; ++k) {
          const auto& ev = mesh.edge_vertices[mesh.vertex_edges[k]];
          const Vec3 w = mesh.vertices[ev[0] == hit.key ? ev[1] : ev[0]];
          if (n.dot((w - v).normalized()) > kLean) shadowed = true;
        }
      }
      if (shadowed) continue;
      MeshContact mc{m, hit.tri, hit.point, hit.bary, Vec3::Zero(), PairHistory{hit.key, Vec3::Zero(), Vec3::Zero(), 0.0, 0.0}};
      // Take over the history of the nearest previous contact with this mesh.
      double best = r * r;
      int from = -1;
      for (std::size_t k = 0; k < old.size(); ++k) {
        if (old[k].mesh != m || old[k].h.st < 0.0) continue;
        const double d = (old[k].point - hit.point).squaredNorm();
        if (d < best) {
          best = d;
          from = static_cast<int>(k);
        }
      }
      if (from >= 0) {
        mc.h.xi = old[from].h.xi;
        mc.h.mr = old[from].h.mr;
        mc.h.st = old[from].h.st;
        mc.h.kr = old[from].h.kr;
        old[from].h.st = -1.0;  // taken
      }
      now.push_back(mc);
    }
  }
  for (MeshContact& o : old)
    if (o.h.st > 0.0) release_history(o.h, diss);
  for (MeshContact& mc : now) {
    const TriangleMesh& mesh = meshes_[mc.mesh];
    const Vec3 d = x - mc.point;
    const double dist = d.norm();
    const Vec3 n = d / dist;
    const double overlap = r - dist;
    if (overlap > settings_.max_overlap_fraction * r) too_deep = true;
    const auto& tr = mesh.triangles[mc.tri];
    const Vec3 vw = mc.bary.x() * mesh.vertex_velocities[tr[0]] + mc.bary.y() * mesh.vertex_velocities[tr[1]] +
                    mc.bary.z() * mesh.vertex_velocities[tr[2]];
    const double arm = r - 0.5 * overlap;
    const Vec3 vrel = s_v_[i] - vw - arm * s_w_[i].cross(n);
    const PairLaw& law = materials_.law(s_mat_[i], mesh.material);
    const PairConst c = make_const(r, s_mass_[i], law);
    Vec3 ti, tunused;
    contact_kernel<false>(n, overlap, c, arm, 0.0, vrel, s_w_[i], s_wu_[i], s_w_[i], s_wu_[i], s_inertia_[i], 0.0, law, mc.h, diss, mwork, mc.force, ti,
                          tunused);
    mc.normal = n;
    // The force's tangent against the mesh's motion, for an implicit coupling: S_n = 2E*√(R*δ)
    // and the dashpot gn δ^{1/4} along n; S_t and its dashpot across n while the contact sticks
    // (a sliding contact's force is μ_s F_n whatever the tangential motion).
    const double sqrt_d = std::sqrt(overlap);
    mc.stiffness = c.kn * sqrt_d;
    mc.damping = c.gn * std::sqrt(sqrt_d);
    const double fn = mc.force.dot(n);
    const bool sliding = (mc.force - fn * n).norm() >= (1.0 - 1e-9) * law.mu_s * std::max(fn, 0.0);
    mc.tangent_stiffness = sliding ? 0.0 : mc.stiffness * law.st_over_sn;
    mc.tangent_damping = sliding ? 0.0 : mc.damping * law.sqrt_st_over_sn;
    fsum += mc.force;
    tsum += ti;
  }
  old = std::move(now);
}

}  // namespace bedtwin::dem
