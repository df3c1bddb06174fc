// Checkpoint/restart of a DemSystem: a versioned binary file written atomically.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>

#include "solver/common/atomic_file.h"
#include "solver/dem/system.h"

namespace bedtwin::dem {

namespace {

constexpr char kMagic[8] = {'B', 'T', 'D', 'E', 'M', 'C', 'K', '1'};
// 2: frozen bodies (version 1 is read: none frozen); 3: plane supports (2 is read: none)
constexpr std::uint32_t kVersion = 3;

static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
static_assert(sizeof(Quat) == 4 * sizeof(double), "Quat must be four packed doubles");

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    pod<std::uint64_t>(v.size());
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string& str() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const std::string& data, std::string path) : d_(data), path_(std::move(path)) {}
  template <typename T>
  T pod() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, d_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  template <typename T>
  void vec(std::vector<T>& v) {
    const auto n = pod<std::uint64_t>();
    if (n > (d_.size() - at_) / std::max<std::size_t>(1, sizeof(T))) corrupt("array length");
    v.resize(n);
    need(n * sizeof(T));
    std::memcpy(static_cast<void*>(v.data()), d_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
  }
  bool done() const { return at_ == d_.size(); }
  [[noreturn]] void corrupt(const std::string& what) const {
    throw std::runtime_error("checkpoint '" + path_ + "' is truncated or corrupt (" + what + ")");
  }

 private:
  void need(std::size_t n) const {
    if (d_.size() - at_ < n) corrupt("unexpected end");
  }
  const std::string& d_;
  std::string path_;
  std::size_t at_ = 0;
};

std::uint64_t fnv1a(const void* p, std::size_t n, std::uint64_t h) {
  const auto* b = static_cast<const unsigned char*>(p);
  for (std::size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 0x100000001b3ULL;
  return h;
}

}  // namespace

std::uint64_t DemSystem::fingerprint() const {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  auto mix = [&](double v) { h = fnv1a(&v, sizeof v, h); };
  for (int a = 0; a < materials_.size(); ++a) {
    const Material& m = materials_.material(a);
    mix(m.youngs_modulus);
    mix(m.poisson_ratio);
    mix(m.density);
    for (int b = 0; b < materials_.size(); ++b) {
      const PairLaw& l = materials_.law(a, b);
      for (double v : {l.e_star, l.g_star, l.beta, l.mu_s, l.mu_r, l.rolling_damping_ratio,
                       static_cast<double>(l.rolling)})
        mix(v);
    }
  }
  for (std::size_t m = 0; m < mesh_spin_.size(); ++m) {  // only rotating meshes: fingerprints from before stay valid
    const MeshSpin& sp = mesh_spin_[m];
    if (sp.on)
      for (double v : {static_cast<double>(m), sp.omega.x(), sp.omega.y(), sp.omega.z(), sp.centre.x(),
                       sp.centre.y(), sp.centre.z(), sp.t0})
        mix(v);
  }
  for (int a = 0; a < 3; ++a) {
    mix(periodic_[a] ? 1.0 : 0.0);
    mix(period_lo_[a]);
    mix(period_len_[a]);
  }
  for (double v : {settings_.gravity.x(), settings_.gravity.y(), settings_.gravity.z(), settings_.dt,
                   settings_.skin, settings_.max_dt_fraction, settings_.max_velocity,
                   settings_.max_overlap_fraction})
    mix(v);
  return h;
}

void DemSystem::write_checkpoint(const std::string& path, std::uint64_t user_value) const {
  sync_lone_bodies();  // the bodies' arrays as written hold every body's state
  Writer w;
  w.str().append(kMagic, sizeof kMagic);
  w.pod(kVersion);
  w.pod(fingerprint());
  w.pod(user_value);
  w.pod<std::uint8_t>(prepared_ ? 1 : 0);
  w.pod(step_);
  w.pod(rebuilds_);
  w.pod(skin_);
  w.pod(external_work_);
  for (const std::vector<Vec3>* v : {&std::as_const(b_x_), &std::as_const(b_v_), &b_l_, &std::as_const(b_w_), &b_f_, &b_t_, &b_fext_, &b_text_, &b_inertia_, &b_inv_inertia_}) w.vec(*v);
  w.vec(b_q_);
  w.vec(b_mass_);
  w.vec(b_inv_mass_);
  w.vec(b_first_);
  w.vec(b_nsph_);
  w.vec(b_clump_);
  w.vec(b_frozen_);
  w.vec(b_id_);
  w.vec(b_image_);
  for (const auto* v : {&s_x_, &s_v_, &s_w_, &s_wu_, &s_f_, &s_t_, &s_offset_, &s_xref_}) w.vec(*v);
  for (const auto* v : {&s_r_, &s_mass_, &s_inertia_, &s_diss_, &s_model_}) w.vec(*v);
  w.vec(s_mat_);
  w.vec(s_body_);
  w.vec(planes_);
  w.vec(plane_ref_);
  w.vec(pair_first_);
  w.vec(pair_j_);
  w.vec(pair_active_);
  w.vec(wall_active_);
  w.vec(pairs());  // one record a pair, the layout files have always had
  w.vec(pair_const_);
  w.vec(wall_const_);
  {  // the layout files have always had: what each pair gave j, in slot order (−f; no torque);
     // NaN where the last evaluation did not keep them (keep_contact_forces)
    std::vector<PairOut> given(j_share_.size(), PairOut{Vec3::Zero(), Vec3::Zero()});
    const Vec3 missing = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
    for (std::size_t p = 0; p < pair_f_.size() && p < pair_slot_.size(); ++p)
      given[static_cast<std::size_t>(pair_slot_[p])].f = pair_f_current_ ? Vec3(-pair_f_[p]) : missing;
    w.vec(given);
  }
  w.vec(pair_slot_);
  w.vec(second_first_);
  w.vec(wall_first_);
  w.vec(walls_);
  w.vec(wall_out_);
  w.pod<std::uint64_t>(meshes_.size());
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    w.vec(meshes_[m].vertices);
    w.vec(meshes_[m].vertex_velocities);
    w.vec(mesh_ref_[m]);
    w.vec(mesh_vertex_forces_[m]);
  }
  w.vec(mesh_velocity_);
  w.vec(mesh_cand_first_);
  w.vec(mesh_cand_);
  {
    std::vector<std::uint32_t> counts;
    std::vector<StoredMeshContact> flat;
    for (const auto& v : mesh_contacts_) {
      counts.push_back(static_cast<std::uint32_t>(v.size()));
      for (const MeshContact& c : v) flat.push_back({c.mesh, c.tri, c.point, c.bary, c.force, c.h, c.normal, c.stiffness});
    }
    w.vec(counts);
    w.vec(flat);
  }
  w.vec(plane_support_);
  w.str().append(kMagic, sizeof kMagic);  // trailer: a complete file ends with the magic
  bedtwin::write_file_atomic(path, w.str());
}

std::uint64_t DemSystem::read_checkpoint(const std::string& path) {
  const std::string data = bedtwin::read_file(path);
  Reader r(data, path);
  if (data.size() < 2 * sizeof kMagic || std::memcmp(data.data(), kMagic, sizeof kMagic) != 0)
    throw std::runtime_error("'" + path + "' is not a BedTwin DEM checkpoint");
  if (std::memcmp(data.data() + data.size() - sizeof kMagic, kMagic, sizeof kMagic) != 0)
    r.corrupt("missing trailer");
  r.pod<std::array<char, 8>>();
  const auto version = r.pod<std::uint32_t>();
  if (version < 1 || version > kVersion)
    throw std::runtime_error("checkpoint '" + path + "' has format version " + std::to_string(version) +
                             "; this build reads versions 1 to " + std::to_string(kVersion));
  if (r.pod<std::uint64_t>() != fingerprint())
    throw std::runtime_error("checkpoint '" + path + "' was written with other materials or settings (dt, gravity, skin, limits, mesh rotations)");
  const auto user = r.pod<std::uint64_t>();
  prepared_ = r.pod<std::uint8_t>() != 0;
  lone_stale_ = false;  // the file's body arrays hold every body's state
  bounds_stale_ = true;  // the frozen set may differ from the one the bounds were made for
  body_consts_stale_ = true;
  step_ = r.pod<std::int64_t>();
  rebuilds_ = r.pod<std::int64_t>();
  skin_ = r.pod<double>();
  external_work_ = r.pod<double>();
  for (auto* v : {&b_x_, &b_v_, &b_l_, &b_w_, &b_f_, &b_t_, &b_fext_, &b_text_, &b_inertia_, &b_inv_inertia_}) r.vec(*v);
  any_external_ = false;
  for (std::size_t b = 0; b < b_fext_.size() && b < b_text_.size(); ++b)
    if (b_fext_[b].squaredNorm() > 0.0 || b_text_[b].squaredNorm() > 0.0) any_external_ = true;
  r.vec(b_q_);
  r.vec(b_mass_);
  r.vec(b_inv_mass_);
  r.vec(b_first_);
  r.vec(b_nsph_);
  r.vec(b_clump_);
  if (version >= 2)
    r.vec(b_frozen_);
  else
    b_frozen_.assign(b_clump_.size(), 0);
  r.vec(b_id_);
  r.vec(b_image_);
  for (auto* v : {&s_x_, &s_v_, &s_w_, &s_wu_, &s_f_, &s_t_, &s_offset_, &s_xref_}) r.vec(*v);
  for (auto* v : {&s_r_, &s_mass_, &s_inertia_, &s_diss_, &s_model_}) r.vec(*v);
  r.vec(s_mat_);
  r.vec(s_body_);
  r.vec(planes_);
  r.vec(plane_ref_);
  r.vec(pair_first_);
  r.vec(pair_j_);
  r.vec(pair_active_);
  r.vec(wall_active_);
  std::vector<PairHistory> pair_records;
  r.vec(pair_records);
  r.vec(pair_const_);
  r.vec(wall_const_);
  r.vec(j_share_);
  r.vec(pair_slot_);
  r.vec(second_first_);
  r.vec(wall_first_);
  r.vec(walls_);
  r.vec(wall_out_);
  if (r.pod<std::uint64_t>() != meshes_.size())
    throw std::runtime_error("checkpoint '" + path + "' was written with another number of meshes");
  for (std::size_t m = 0; m < meshes_.size(); ++m) {
    const std::size_t nv = meshes_[m].vertices.size();
    r.vec(meshes_[m].vertices);
    r.vec(meshes_[m].vertex_velocities);
    r.vec(mesh_ref_[m]);
    r.vec(mesh_vertex_forces_[m]);
    if (meshes_[m].vertices.size() != nv || meshes_[m].vertex_velocities.size() != nv ||
        mesh_ref_[m].size() != nv || mesh_vertex_forces_[m].size() != nv)
      throw std::runtime_error("checkpoint '" + path + "': mesh " + std::to_string(m) + " has another vertex count");
  }
  r.vec(mesh_velocity_);
  r.vec(mesh_cand_first_);
  r.vec(mesh_cand_);
  {
    std::vector<std::uint32_t> counts;
    std::vector<StoredMeshContact> flat;
    r.vec(counts);
    r.vec(flat);
    std::size_t at = 0;
    mesh_contacts_.assign(counts.size(), {});
    mesh_touching_valid_ = false;
    for (std::size_t k = 0; k < counts.size(); ++k) {
      if (flat.size() - at < counts[k]) r.corrupt("mesh contacts");
      for (std::size_t j = at; j < at + counts[k]; ++j) {
        const StoredMeshContact& c = flat[j];
        MeshContact mc{c.mesh, c.tri, c.point, c.bary, c.force, c.h};
        mc.normal = c.normal;
        mc.stiffness = c.stiffness;
        mesh_contacts_[k].push_back(mc);
      }
      at += counts[k];
    }
    for (const MeshCandidate& c : mesh_cand_)
      if (c.mesh < 0 || c.mesh >= mesh_count() || c.tri < 0 ||
          c.tri >= static_cast<int>(meshes_[c.mesh].triangles.size()))
        r.corrupt("mesh candidate");
    for (const auto& v : mesh_contacts_)
      for (const MeshContact& c : v)
        if (c.mesh < 0 || c.mesh >= mesh_count() || c.tri < 0 ||
            c.tri >= static_cast<int>(meshes_[c.mesh].triangles.size()))
          r.corrupt("mesh contact");
  }
  if (version >= 3)
    r.vec(plane_support_);
  else
    plane_support_.assign(planes_.size(), SupportState{});
  if (plane_support_.size() != planes_.size()) r.corrupt("plane supports");
  for (const SupportState& st : plane_support_)
    if (st.on > 1 || (st.on && !(st.p.mass > 0.0 && std::isfinite(st.p.mass) && st.p.stiffness >= 0.0 && std::isfinite(st.p.stiffness) &&
                                 st.p.damping >= 0.0 && std::isfinite(st.p.damping) && std::isfinite(st.u) && std::isfinite(st.v) &&
                                 std::isfinite(st.a) && std::isfinite(st.preload))))
      r.corrupt("plane support");
  r.pod<std::array<char, 8>>();
  if (!r.done()) r.corrupt("trailing bytes");
  // Cross-checks so a damaged file never yields an inconsistent system.
  const std::size_t nb = b_x_.size(), ns = s_x_.size();
  if (b_q_.size() != nb || b_first_.size() != nb || b_frozen_.size() != nb || b_id_.size() != nb || b_image_.size() != nb || s_body_.size() != ns || s_r_.size() != ns ||
      (prepared_ && (pair_first_.size() != ns + 1 || wall_first_.size() != ns + 1 ||
                     pair_slot_.size() != pair_j_.size() || j_share_.size() != pair_j_.size() ||
                     pair_const_.size() != pair_j_.size() || wall_const_.size() != walls_.size())) ||
      pair_records.size() != pair_j_.size())
    r.corrupt("inconsistent array sizes");
  for (int m : s_mat_)
    if (m < 0 || m >= nmat_) r.corrupt("material index");
  s_frozen_.assign(ns, 0);
  for (std::size_t s = 0; s < ns; ++s) {
    const int b = s_body_[s];
    if (b < 0 || static_cast<std::size_t>(b) >= nb) r.corrupt("sphere body");
    s_frozen_[s] = b_frozen_[static_cast<std::size_t>(b)];
  }
  for (int k : pair_slot_)
    if (k < 0 || static_cast<std::size_t>(k) >= pair_j_.size()) r.corrupt("pair slot");
  for (int j : pair_j_)
    if (j < 0 || static_cast<std::size_t>(j) >= ns) r.corrupt("pair partner");
  for (std::size_t p = 0; p < pair_records.size(); ++p)
    if (pair_records[p].j != pair_j_[p]) r.corrupt("pair record");
  set_pairs(pair_records);
  // The pairs' last forces from what they gave j; the slots and sums start empty.
  pair_f_.assign(pair_j_.size(), Vec3::Zero());
  if (j_share_.size() == pair_j_.size() && pair_slot_.size() == pair_j_.size())
    for (std::size_t p = 0; p < pair_j_.size(); ++p) pair_f_[p] = -j_share_[static_cast<std::size_t>(pair_slot_[p])].f;
  pair_f_current_ = std::none_of(pair_f_.begin(), pair_f_.end(), [](const Vec3& f) { return f.hasNaN(); });
  j_share_.assign(j_share_.size(), PairOut{Vec3::Zero(), Vec3::Zero()});
  j_sum_.assign(ns, PairOut{Vec3::Zero(), Vec3::Zero()});
  if (prepared_) {
    // Both lists are offsets into the pairs: from 0, never decreasing, to the pair count.
    for (const std::vector<int>* first : {&pair_first_, &second_first_}) {
      if (first->size() != ns + 1 || first->front() != 0 ||
          static_cast<std::size_t>(first->back()) != pair_j_.size() ||
          !std::is_sorted(first->begin(), first->end()))
        r.corrupt("pair offsets");
    }
    index_owners();
  }
  return user;
}

}  // namespace bedtwin::dem
