// Spatial renumbering of bodies and spheres (cell order), keeping contact history.
#include <algorithm>
#include <numeric>

#include "solver/dem/system.h"

namespace bedtwin::dem {

namespace {
template <typename T>
void permute(std::vector<T>& v, const std::vector<int>& new_to_old) {
  std::vector<T> out;
  out.reserve(v.size());
  for (int o : new_to_old) out.push_back(v[o]);
  v = std::move(out);
}
}  // namespace

void DemSystem::sort_spatially() {
  sync_lone_bodies();
  const int nb = body_count(), ns = sphere_count();
  if (nb < 2 || pair_first_.empty()) {
    rebuild_neighbours();
    return;
  }
  // Cell keys, cells of the largest sphere diameter, the longest extent of the bodies major:
  // the threads' chunks are then slabs across the smallest section (fewer pairs across them).
  Vec3 lo = b_x_[0], hi = b_x_[0];
  double rmax = 0.0;
  for (int b = 0; b < nb; ++b) {
    lo = lo.cwiseMin(b_x_[b]);
    hi = hi.cwiseMax(b_x_[b]);
  }
  for (int s = 0; s < ns; ++s) rmax = std::max(rmax, s_r_[s]);
  const double inv_h = 1.0 / (2.0 * rmax + skin_);
  int axis[3] = {2, 1, 0};  // major to minor; equal extents keep z, y, x
  const Vec3 ext = hi - lo;
  std::stable_sort(axis, axis + 3, [&](int a, int b) { return ext[a] > ext[b]; });
  std::vector<std::uint64_t> key(nb);
  for (int b = 0; b < nb; ++b) {
    const Vec3 c = (b_x_[b] - lo) * inv_h;
    auto cell = [&](int a) { return std::min<std::uint64_t>(static_cast<std::uint64_t>(c[a]), 0x1fffff); };
    key[b] = (cell(axis[0]) << 42) | (cell(axis[1]) << 21) | cell(axis[2]);
  }
  std::vector<int> body_order(nb);  // new → old
  std::iota(body_order.begin(), body_order.end(), 0);
  std::stable_sort(body_order.begin(), body_order.end(), [&](int a, int b) { return key[a] < key[b]; });
  std::vector<int> new_body(nb), sphere_order, new_sphere(ns);
  sphere_order.reserve(ns);
  for (int k = 0; k < nb; ++k) {
    const int ob = body_order[k];
    new_body[ob] = k;
    for (int s = b_first_[ob]; s < b_first_[ob] + b_nsph_[ob]; ++s) {
      new_sphere[s] = static_cast<int>(sphere_order.size());
      sphere_order.push_back(s);
    }
  }
  // Contact history in the new numbering; a pair whose members swap roles flips its history.
  struct Entry {
    int i;
    PairHistory h;
    Vec3 f = Vec3::Zero();  // a pair's last force on i (on the new i)
  };
  std::vector<Entry> pe, we;
  pe.reserve(pair_j_.size());
  for (int i = 0; i < ns; ++i) {
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) {
      if (!pair_active_[p]) continue;  // only open contacts carry history
      PairHistory h = pair_history(p);
      Vec3 f = static_cast<std::size_t>(p) < pair_f_.size() ? pair_f_[p] : Vec3::Zero();
      int a = new_sphere[i], b = new_sphere[pair_j_[p]];
      if (a > b) {
        std::swap(a, b);
        h.xi = -h.xi;
        h.mr = -h.mr;
        f = -f;
      }
      h.j = b;
      pe.push_back({a, h, f});
    }
    for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p)
      if (wall_active_[p]) we.push_back({new_sphere[i], walls_[p]});
  }
  // In (i, j) order: bucketed by i, then each sphere's few by j (a pair is listed once, so the
  // order is the one a full sort gives).
  auto by_pair = [&](std::vector<Entry>& e) {
    std::vector<int> at(static_cast<std::size_t>(ns) + 1, 0);
    for (const Entry& x : e) ++at[static_cast<std::size_t>(x.i) + 1];
    for (int i = 0; i < ns; ++i) at[i + 1] += at[i];
    std::vector<Entry> out(e.size());
    std::vector<int> fill(at.begin(), at.end() - 1);
    for (const Entry& x : e) out[static_cast<std::size_t>(fill[x.i]++)] = x;
    for (int i = 0; i < ns; ++i)
      std::sort(out.begin() + at[i], out.begin() + at[i + 1], [](const Entry& x, const Entry& y) { return x.h.j < y.h.j; });
    e = std::move(out);
  };
  by_pair(pe);
  by_pair(we);
  auto to_csr = [&](const std::vector<Entry>& e, std::vector<int>& first, std::vector<PairHistory>& list) {
    first.assign(ns + 1, 0);
    list.clear();
    for (const Entry& x : e) {
      ++first[x.i + 1];
      list.push_back(x.h);
    }
    for (int i = 0; i < ns; ++i) first[i + 1] += first[i];
  };
  std::vector<PairHistory> moved;
  to_csr(pe, pair_first_, moved);
  set_pairs(moved);
  pair_f_.resize(pe.size());  // the forces in the same order (the rebuild carries them on)
  for (std::size_t k = 0; k < pe.size(); ++k) pair_f_[k] = pe[k].f;
  to_csr(we, wall_first_, walls_);

  // Bodies.
  for (auto* v : {&b_x_, &b_v_, &b_l_, &b_w_, &b_f_, &b_t_, &b_fext_, &b_text_, &b_inertia_, &b_inv_inertia_}) permute(*v, body_order);
  permute(b_q_, body_order);
  permute(b_mass_, body_order);
  permute(b_inv_mass_, body_order);
  body_consts_stale_ = true;
  permute(b_nsph_, body_order);
  permute(b_clump_, body_order);
  permute(b_frozen_, body_order);
  permute(b_id_, body_order);
  permute(b_image_, body_order);
  for (int k = 0, at = 0; k < nb; ++k) {
    b_first_[k] = at;
    at += b_nsph_[k];
  }
  // Spheres.
  for (auto* v : {&s_x_, &s_v_, &s_w_, &s_wu_, &s_f_, &s_t_, &s_offset_, &s_xref_}) permute(*v, sphere_order);
  for (auto* v : {&s_r_, &s_mass_, &s_inertia_, &s_diss_, &s_model_}) permute(*v, sphere_order);
  permute(s_mat_, sphere_order);
  permute(s_body_, sphere_order);
  permute(s_frozen_, sphere_order);
  if (!mesh_contacts_.empty()) permute(mesh_contacts_, sphere_order);
  mesh_touching_valid_ = false;
  for (int& b : s_body_) b = new_body[b];
  rebuild_neighbours();  // merges the history above into the new candidate lists
}

}  // namespace bedtwin::dem
