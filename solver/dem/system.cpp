#include "solver/dem/system.h"

#include "solver/dem/parallel.h"

#include <omp.h>

#include <atomic>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace bedtwin::dem {

namespace {

// Angular velocity (world) of a body with principal inverse inertia `inv_i`, orientation q
// and angular momentum L (world): ω = R diag(I⁻¹) Rᵀ L.
Vec3 omega_from_momentum(const Quat& q, const Vec3& inv_i, const Vec3& l) {
  const Eigen::Matrix3d r = q.toRotationMatrix();
  return r * inv_i.cwiseProduct(r.transpose() * l);
}

Quat rotation_quat(const Vec3& w, double t) {
  const double wn = w.norm();
  if (wn * t == 0.0) return Quat::Identity();
  return Quat(Eigen::AngleAxisd(wn * t, w / wn));
}

#if defined(__AVX512F__) && defined(__AVX512DQ__)
// Eight consecutive 3-vectors (x0 y0 z0 x1 … z7) in three 512-bit registers, for the passes over
// runs of lone spheres. n < 8: only the first n records are read or written.
struct Rows8 {
  __m512d a, b, c;
};
constexpr int kCur = _MM_FROUND_CUR_DIRECTION;
inline __mmask8 part_mask(int n, int part) {
  const int lanes = std::clamp(3 * n - 8 * part, 0, 8);
  return static_cast<__mmask8>((1u << lanes) - 1u);
}
inline Rows8 load8(const Vec3* v, int n) {
  const double* d = v->data();
  if (n == 8) return {_mm512_loadu_pd(d), _mm512_loadu_pd(d + 8), _mm512_loadu_pd(d + 16)};
  return {_mm512_maskz_loadu_pd(part_mask(n, 0), d), _mm512_maskz_loadu_pd(part_mask(n, 1), d + 8),
          _mm512_maskz_loadu_pd(part_mask(n, 2), d + 16)};
}
inline void store8(Vec3* v, const Rows8& r, int n) {
  double* d = v->data();
  if (n == 8) {
    _mm512_storeu_pd(d, r.a);
    _mm512_storeu_pd(d + 8, r.b);
    _mm512_storeu_pd(d + 16, r.c);
    return;
  }
  _mm512_mask_storeu_pd(d, part_mask(n, 0), r.a);
  _mm512_mask_storeu_pd(d + 8, part_mask(n, 1), r.b);
  _mm512_mask_storeu_pd(d + 16, part_mask(n, 2), r.c);
}
// One value per record (eight lanes) repeated over the record's three components.
inline Rows8 spread(__m512d s) {
  return {_mm512_permutexvar_pd(_mm512_setr_epi64(0, 0, 0, 1, 1, 1, 2, 2), s),
          _mm512_permutexvar_pd(_mm512_setr_epi64(2, 3, 3, 3, 4, 4, 4, 5), s),
          _mm512_permutexvar_pd(_mm512_setr_epi64(5, 5, 6, 6, 6, 7, 7, 7), s)};
}
inline __m512d fma8(__m512d a, __m512d b, __m512d c) { return _mm512_fmadd_pd(a, b, c); }
inline Rows8 fma8(const Rows8& a, const Rows8& b, const Rows8& c) {
  return {_mm512_fmadd_pd(a.a, b.a, c.a), _mm512_fmadd_pd(a.b, b.b, c.b), _mm512_fmadd_pd(a.c, b.c, c.c)};
}
inline Rows8 fma8(__m512d a, const Rows8& b, const Rows8& c) { return fma8(Rows8{a, a, a}, b, c); }
inline Rows8 mul8(const Rows8& a, const Rows8& b) {
  return {_mm512_mul_round_pd(a.a, b.a, kCur), _mm512_mul_round_pd(a.b, b.b, kCur), _mm512_mul_round_pd(a.c, b.c, kCur)};
}
inline Rows8 sub8(const Rows8& a, const Rows8& b) {
  return {_mm512_sub_round_pd(a.a, b.a, kCur), _mm512_sub_round_pd(a.b, b.b, kCur), _mm512_sub_round_pd(a.c, b.c, kCur)};
}
// |v|² of each record as the scalar passes round it: fma(z, z, x² + y²).
inline __m512d norm2_8(const Rows8& r) {
  const Rows8 q = mul8(r, r);
  const __m512i ix = _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), jx = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13);
  const __m512i iy = _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), jy = _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14);
  const __m512i iz = _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), jz = _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15);
  const __m512d x2 = _mm512_permutex2var_pd(_mm512_permutex2var_pd(q.a, ix, q.b), jx, q.c);
  const __m512d y2 = _mm512_permutex2var_pd(_mm512_permutex2var_pd(q.a, iy, q.b), jy, q.c);
  const __m512d z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(r.a, iz, r.b), jz, r.c);
  return fma8(z, z, _mm512_add_round_pd(x2, y2, kCur));
}
inline bool any_not_finite(const Rows8& r) {
  constexpr int kNanInf = 0x01 | 0x80 | 0x08 | 0x10;
  return (_mm512_fpclass_pd_mask(r.a, kNanInf) | _mm512_fpclass_pd_mask(r.b, kNanInf) |
          _mm512_fpclass_pd_mask(r.c, kNanInf)) != 0;
}
#endif

std::string vec_str(const Vec3& v) {
  std::ostringstream os;
  os.precision(6);
  os << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return os.str();
}

}  // namespace

DemSystem::DemSystem(MaterialTable materials, Settings settings)
    : materials_(std::move(materials)), settings_(settings) {
  if (!(settings_.dt > 0.0)) throw std::invalid_argument("dt must be > 0");
  if (settings_.threads < 1) settings_.threads = 1;
  nmat_ = materials_.size();
}

void DemSystem::set_threads(int n) {
  settings_.threads = std::max(1, n);
  bounds_stale_ = true;
}

void DemSystem::set_materials(MaterialTable materials, double dt) {
  if (materials.size() != materials_.size())
    throw std::invalid_argument("set_materials: " + std::to_string(materials.size()) + " materials for " + std::to_string(materials_.size()));
  for (int a = 0; a < materials_.size(); ++a)
    if (materials.material(a).name != materials_.material(a).name || materials.material(a).density != materials_.material(a).density)
      throw std::invalid_argument("set_materials: material " + std::to_string(a) + " ('" + materials.material(a).name +
                                  "') differs from '" + materials_.material(a).name + "' in name or density");
  if (!(dt > 0.0)) throw std::invalid_argument("set_materials: dt must be > 0");
  MaterialTable old = std::move(materials_);
  const double old_dt = settings_.dt;
  materials_ = std::move(materials);
  settings_.dt = dt;
  try {
    check_time_step();
  } catch (...) {
    materials_ = std::move(old);
    settings_.dt = old_dt;
    throw;
  }
  // Time is the step count times dt: the count is rescaled so that the clock stays (within a step).
  step_ = std::llround(static_cast<double>(step_) * old_dt / dt);
  prepared_ = false;
}

int DemSystem::add_sphere(const Vec3& x, double radius, int material, const Vec3& v,
                          const Vec3& omega) {
  if (!(radius > 0.0)) throw std::invalid_argument("sphere radius must be > 0");
  sync_lone_bodies();
  if (material < 0 || material >= nmat_) throw std::invalid_argument("sphere material index out of range");
  const double rho = materials_.material(material).density;
  if (!(rho > 0.0)) throw std::invalid_argument("material '" + materials_.material(material).name + "' has no density; particles need one");
  const double m = rho * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  const double inertia = 0.4 * m * radius * radius;
  const int b = body_count();
  b_x_.push_back(x);
  b_v_.push_back(v);
  b_w_.push_back(omega);
  b_l_.push_back(inertia * omega);
  b_q_.push_back(Quat::Identity());
  b_f_.push_back(Vec3::Zero());
  b_t_.push_back(Vec3::Zero());
  b_fext_.push_back(Vec3::Zero());
  b_text_.push_back(Vec3::Zero());
  b_mass_.push_back(m);
  b_inv_mass_.push_back(1.0 / m);
  b_inertia_.push_back(Vec3::Constant(inertia));
  b_inv_inertia_.push_back(Vec3::Constant(1.0 / inertia));
  body_consts_stale_ = true;
  b_first_.push_back(sphere_count());
  b_nsph_.push_back(1);
  b_clump_.push_back(0);
  b_frozen_.push_back(0);
  b_id_.push_back(b);
  b_image_.push_back(Eigen::Vector3i::Zero());
  s_x_.push_back(x);
  s_v_.push_back(v);
  s_w_.push_back(omega);
  s_wu_.push_back(omega.squaredNorm() > 0 ? Vec3(omega.normalized()) : Vec3::Zero());
  s_f_.push_back(Vec3::Zero());
  s_t_.push_back(Vec3::Zero());
  s_offset_.push_back(Vec3::Zero());
  s_xref_.push_back(x);
  s_r_.push_back(radius);
  s_mass_.push_back(m);
  s_inertia_.push_back(inertia);
  s_diss_.push_back(0.0);
  s_model_.push_back(0.0);
  s_mat_.push_back(material);
  s_body_.push_back(b);
  s_frozen_.push_back(0);
  prepared_ = false;
  return b;
}

int DemSystem::add_clump(const ClumpShape& shape, int material, const Vec3& x, const Quat& q,
                         const Vec3& v, const Vec3& omega) {
  if (shape.centres.empty()) throw std::invalid_argument("clump '" + shape.name + "' has no spheres");
  sync_lone_bodies();
  if (material < 0 || material >= nmat_) throw std::invalid_argument("clump material index out of range");
  const double rho = materials_.material(material).density;
  if (!(rho > 0.0)) throw std::invalid_argument("material '" + materials_.material(material).name + "' has no density; particles need one");
  const double m = rho * shape.volume;
  const Vec3 inertia = rho * shape.principal_inertia;
  const Quat qn = q.normalized();
  const Eigen::Matrix3d r = qn.toRotationMatrix();
  const int b = body_count();
  b_x_.push_back(x);
  b_v_.push_back(v);
  b_w_.push_back(omega);
  b_l_.push_back(r * inertia.cwiseProduct(r.transpose() * omega));
  b_q_.push_back(qn);
  b_f_.push_back(Vec3::Zero());
  b_t_.push_back(Vec3::Zero());
  b_fext_.push_back(Vec3::Zero());
  b_text_.push_back(Vec3::Zero());
  b_mass_.push_back(m);
  b_inv_mass_.push_back(1.0 / m);
  b_inertia_.push_back(inertia);
  b_inv_inertia_.push_back(inertia.cwiseInverse());
  body_consts_stale_ = true;
  b_first_.push_back(sphere_count());
  b_nsph_.push_back(static_cast<int>(shape.centres.size()));
  b_clump_.push_back(1);
  b_frozen_.push_back(0);
  b_id_.push_back(b);
  b_image_.push_back(Eigen::Vector3i::Zero());
  const double mean_inertia = inertia.mean();
  for (std::size_t k = 0; k < shape.centres.size(); ++k) {
    const Vec3 arm = r * shape.centres[k];
    s_x_.push_back(x + arm);
    s_v_.push_back(v + omega.cross(arm));
    s_w_.push_back(omega);
    s_wu_.push_back(omega.squaredNorm() > 0 ? Vec3(omega.normalized()) : Vec3::Zero());
    s_f_.push_back(Vec3::Zero());
    s_t_.push_back(Vec3::Zero());
    s_offset_.push_back(shape.centres[k]);
    s_xref_.push_back(x + arm);
    s_r_.push_back(shape.radii[k]);
    s_mass_.push_back(m);
    s_inertia_.push_back(mean_inertia);
    s_diss_.push_back(0.0);
    s_model_.push_back(0.0);
    s_mat_.push_back(material);
    s_body_.push_back(b);
    s_frozen_.push_back(0);
  }
  prepared_ = false;
  return b;
}

int DemSystem::add_plane(const Vec3& point, const Vec3& normal, int material) {
  if (material < 0 || material >= nmat_) throw std::invalid_argument("wall material index out of range");
  if (!(normal.norm() > 0.0)) throw std::invalid_argument("wall normal must be non-zero");
  planes_.push_back({point, normal.normalized(), Vec3::Zero(), material});
  plane_support_.emplace_back();
  prepared_ = false;
  return static_cast<int>(planes_.size()) - 1;
}

void DemSystem::set_plane_velocity(int wall, const Vec3& v) {
  if (plane_support_.at(static_cast<std::size_t>(wall)).on && v != planes_[static_cast<std::size_t>(wall)].velocity)
    throw std::invalid_argument("plane " + std::to_string(wall) + " rides on its support: its velocity is the support's");
  planes_.at(static_cast<std::size_t>(wall)).velocity = v;
}

void DemSystem::support_plane(int wall, const PlaneSupport& support) {
  if (wall < 0 || wall >= static_cast<int>(planes_.size())) throw std::out_of_range("support_plane: no plane " + std::to_string(wall));
  if (!(support.mass > 0.0 && std::isfinite(support.mass)))
    throw std::invalid_argument("a plane's support needs a mass > 0 kg (got " + std::to_string(support.mass) + ")");
  if (!(support.stiffness >= 0.0 && std::isfinite(support.stiffness)))
    throw std::invalid_argument("a plane's support needs a stiffness >= 0 N/m (got " + std::to_string(support.stiffness) + ")");
  if (!(support.damping >= 0.0 && std::isfinite(support.damping)))
    throw std::invalid_argument("a plane's support needs a damping >= 0 N s/m (got " + std::to_string(support.damping) + ")");
  SupportState& st = plane_support_[static_cast<std::size_t>(wall)];
  st.on = 1;
  st.p = support;
  // The last force evaluation's load (its arrays stay valid when a change since, such as a new
  // mesh, asks for a new neighbour list); none before the first step.
  st.preload = plane_load(wall);
  st.u = st.v = st.a = 0.0;
  planes_[static_cast<std::size_t>(wall)].velocity = Vec3::Zero();
}

double DemSystem::plane_load(int wall) const {
  if (wall < 0 || wall >= static_cast<int>(planes_.size())) throw std::out_of_range("plane_load: no plane " + std::to_string(wall));
  const Vec3& n = planes_[static_cast<std::size_t>(wall)].normal;
  double load = 0.0;  // in list order, the same for any thread count
  for (std::size_t p = 0; p < walls_.size(); ++p)
    if (walls_[p].j == wall && wall_active_[p]) load += wall_out_[p].f.dot(n);
  return load;
}

void DemSystem::move_supports_half(double h) {
  for (std::size_t w = 0; w < plane_support_.size(); ++w) {
    SupportState& st = plane_support_[w];
    if (!st.on) continue;
    st.v += h * st.a;
    planes_[w].velocity = st.v * planes_[w].normal;
  }
}

void DemSystem::accelerate_supports(double h) {
  for (std::size_t w = 0; w < plane_support_.size(); ++w) {
    SupportState& st = plane_support_[w];
    if (!st.on) continue;
    // The half kick with the dashpot taken at the step's end (trapezoidal in c: second order).
    const double f = -(plane_load(static_cast<int>(w)) - st.preload) - st.p.stiffness * st.u;
    st.v = (st.v + h * f / st.p.mass) / (1.0 + h * st.p.damping / st.p.mass);
    st.a = (f - st.p.damping * st.v) / st.p.mass;
    planes_[w].velocity = st.v * planes_[w].normal;
  }
}

void DemSystem::set_periodic(int axis, double lo, double hi) {
  if (axis < 0 || axis > 2) throw std::invalid_argument("periodic axis must be 0, 1 or 2");
  if (!(hi > lo)) throw std::invalid_argument("periodic bounds need hi > lo");
  periodic_[axis] = true;
  any_periodic_ = true;
  period_lo_[axis] = lo;
  period_len_[axis] = hi - lo;
  prepared_ = false;
}

void DemSystem::copy_lone_bodies() const {
  for (int b = 0; b < body_count(); ++b)
    if (!b_clump_[b]) {
      const int s = b_first_[b];
      b_x_[b] = s_x_[s];
      b_v_[b] = s_v_[s];
      b_w_[b] = s_w_[s];
    }
  lone_stale_ = false;
}

// A body's weight m g and a lone sphere's inverse inertia, kept apart for the passes over the
// bodies (fewer bytes a body than the mass and loads, and the inertia's vector).
void DemSystem::refresh_body_consts() {
  const std::size_t nb = b_mass_.size();
  if (!body_consts_stale_ && b_weight_.size() == nb && weight_g_ == settings_.gravity) return;
  b_weight_.resize(nb);
  b_inv_i0_.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    b_weight_[b] = b_mass_[b] * settings_.gravity;
    b_inv_i0_[b] = b_inv_inertia_[b].x();
  }
  weight_g_ = settings_.gravity;
  body_consts_stale_ = false;
}

Vec3 DemSystem::body_unwrapped_position(int b) const {
  sync_lone_bodies();
  Vec3 x = b_x_.at(b);
  for (int a = 0; a < 3; ++a)
    if (periodic_[a]) x[a] += b_image_[b][a] * period_len_[a];
  return x;
}

void DemSystem::wrap_bodies() {
  sync_lone_bodies();
  for (int b = 0; b < body_count(); ++b) {
    bool moved = false;
    for (int a = 0; a < 3; ++a) {
      if (!periodic_[a]) continue;
      const int k = static_cast<int>(std::floor((b_x_[b][a] - period_lo_[a]) / period_len_[a]));
      if (k != 0) {
        b_x_[b][a] -= k * period_len_[a];
        b_image_[b][a] += k;
        moved = true;
      }
    }
    if (moved) update_spheres_of(b);
  }
}

void DemSystem::set_external_load(int body, const Vec3& force, const Vec3& torque) {
  b_fext_.at(body) = force;
  b_text_.at(body) = torque;
  if (force.squaredNorm() > 0.0 || torque.squaredNorm() > 0.0) any_external_ = true;
}

void DemSystem::set_body_velocity(int b, const Vec3& v) {
  sync_lone_bodies();
  b_v_.at(b) = v;
  update_spheres_of(b);
}

void DemSystem::set_body_position(int b, const Vec3& x) {
  sync_lone_bodies();
  b_x_.at(b) = x;
  b_v_[b] = Vec3::Zero();
  b_w_[b] = Vec3::Zero();
  b_l_[b] = Vec3::Zero();
  update_spheres_of(b);
  prepared_ = false;
}

void DemSystem::set_body_angular_velocity(int b, const Vec3& w) {
  sync_lone_bodies();
  const Eigen::Matrix3d r = b_q_.at(b).toRotationMatrix();
  b_w_[b] = w;
  b_l_[b] = r * b_inertia_[b].cwiseProduct(r.transpose() * w);
  update_spheres_of(b);
}

void DemSystem::set_body_frozen(int b, bool frozen) {
  if (b < 0 || b >= body_count()) throw std::out_of_range("set_body_frozen: no body " + std::to_string(b));
  sync_lone_bodies();
  if ((b_frozen_[b] != 0) != frozen) bounds_stale_ = true;
  b_frozen_[b] = frozen ? 1 : 0;
  for (int s = b_first_[b]; s < b_first_[b] + b_nsph_[b]; ++s) s_frozen_[s] = b_frozen_[b];
  if (frozen) {
    // The motion it had leaves the system: booked as work of an outside agent, so the energy
    // balance still closes.
    external_work_ -= 0.5 * b_mass_[b] * b_v_[b].squaredNorm() + 0.5 * b_w_[b].dot(b_l_[b]);
    b_v_[b] = Vec3::Zero();
    b_w_[b] = Vec3::Zero();
    b_l_[b] = Vec3::Zero();
    update_spheres_of(b);
  }
}

int DemSystem::frozen_count() const {
  int n = 0;
  for (std::uint8_t f : b_frozen_) n += f;
  return n;
}

double DemSystem::rayleigh_time_step() const {
  double best = std::numeric_limits<double>::infinity();
  for (int s = 0; s < sphere_count(); ++s) {
    const Material& m = materials_.material(s_mat_[s]);
    const double g = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
    const double t = std::numbers::pi * s_r_[s] * std::sqrt(m.density / g) /
                     (0.1631 * m.poisson_ratio + 0.8766);
    best = std::min(best, t);
  }
  return best;
}

void DemSystem::check_time_step() const {
  if (sphere_count() == 0) return;
  const double tr = rayleigh_time_step();
  if (settings_.dt > settings_.max_dt_fraction * tr) {
    std::ostringstream os;
    os << "time step " << settings_.dt << " s is " << 100.0 * settings_.dt / tr
       << " % of the Rayleigh time step " << tr << " s of the smallest sphere; the limit is "
       << 100.0 * settings_.max_dt_fraction << " % (max_dt_fraction)";
    throw std::invalid_argument(os.str());
  }
}

void DemSystem::update_spheres_of(int b) {
  const int first = b_first_[b];
  if (!b_clump_[b]) {
    sync_lone_bodies();  // (a clump's update, run in the passes, needs no copy)
    s_x_[first] = b_x_[b];
    s_v_[first] = b_v_[b];
    s_w_[first] = b_w_[b];
    update_unit_omega(first);
    return;
  }
  const Eigen::Matrix3d r = b_q_[b].toRotationMatrix();
  // Every sphere of a clump turns with it: one unit angular velocity for all.
  const double w2 = b_w_[b].squaredNorm();
  const Vec3 wu = w2 > 0.0 ? Vec3(b_w_[b] / std::sqrt(w2)) : Vec3::Zero();
  for (int s = first; s < first + b_nsph_[b]; ++s) {
    const Vec3 arm = r * s_offset_[s];
    s_x_[s] = b_x_[b] + arm;
    s_v_[s] = b_v_[b] + b_w_[b].cross(arm);
    s_w_[s] = b_w_[b];
    s_wu_[s] = wu;
  }
}

void DemSystem::prepare() {
  check_time_step();
  double rmin = std::numeric_limits<double>::infinity();
  for (double r : s_r_) rmin = std::min(rmin, r);
  skin_ = settings_.skin >= 0.0 ? settings_.skin : (std::isfinite(rmin) ? 0.5 * rmin : 0.0);
  double rmax = 0.0;
  for (double r : s_r_) rmax = std::max(rmax, r);
  for (int a = 0; a < 3; ++a)
    if (periodic_[a] && period_len_[a] <= 2.0 * (2.0 * rmax + skin_)) {
      std::ostringstream os;
      os << "periodic length " << period_len_[a] << " m on axis " << a << " is too short: it must exceed "
         << 2.0 * (2.0 * rmax + skin_) << " m (twice the largest diameter plus the skin)";
      throw std::invalid_argument(os.str());
    }
  for (int b = 0; b < body_count(); ++b) update_spheres_of(b);
  rebuild_neighbours();
  compute_forces();
  prepared_ = true;
}

bool DemSystem::needs_rebuild() const {
  const double lim2 = 0.25 * skin_ * skin_;
  const int n = sphere_count();
  // Flags set by any thread (relaxed stores; no OpenMP reduction outside parallel_range).
  std::atomic<int> flag{drift_moved_ > 0 ? 1 : 0};
  if (drift_moved_ < 0)  // (the drift tested the spheres it moved: they are the only ones that move)
    parallel_range(n, settings_.threads, [&, lim2](int lo_, int hi_) {
      int moved = 0;  // a plain local per chunk: the loop vectorises
      for (int s = lo_; s < hi_; ++s) moved |= (s_x_[s] - s_xref_[s]).squaredNorm() > lim2;
      if (moved) flag.store(1, std::memory_order_relaxed);
    });
  if (flag.load() != 0 || plane_drift() > 0.5 * skin_) return true;
  for (int m = 0; m < mesh_count(); ++m)
    for (std::size_t v = 0; v < meshes_[m].vertices.size(); ++v)
      if ((meshes_[m].vertices[v] - mesh_ref_[m][v]).squaredNorm() > lim2) return true;
  return false;
}

double DemSystem::plane_drift() const {
  double d = 0.0;
  for (std::size_t w = 0; w < planes_.size() && w < plane_ref_.size(); ++w)
    d = std::max(d, std::abs((planes_[w].point - plane_ref_[w]).dot(planes_[w].normal)));
  return d;
}

void DemSystem::rebuild_neighbours() {
  ++rebuilds_;
  if (any_periodic_) wrap_bodies();
  const int n = sphere_count();
  const int nt = settings_.threads;
  std::vector<int> new_first(n + 1, 0);
  // The lists are built in the buffers the previous ones left (their pages stay mapped).
  std::vector<int> new_j = std::move(spare_j_);
  std::vector<PairTangential> new_tan = std::move(spare_tan_);
  std::vector<PairRolling> new_roll = std::move(spare_roll_);
  std::vector<Vec3> new_f = std::move(spare_f_);
  // Each chunk of spheres (the pair pass's chunks: each thread finds the old lists of its own in
  // its cache) collects its candidates in sphere order (`used` of `j` filled).
  struct alignas(64) Chunk {  // a cache line each: the threads write their own
    std::vector<int> j;
    std::size_t used = 0;
  };
  std::vector<Chunk> chunks(static_cast<std::size_t>(std::max(1, nt)));
  std::vector<int> new_wfirst(n + 1, 0);
  const int nw = static_cast<int>(planes_.size());
  auto near_wall = [&](int i, int w) { return (s_x_[i] - planes_[w].point).dot(planes_[w].normal) < s_r_[i] + skin_; };
  if (n > 0) {
    Vec3 lo = s_x_[0], hi = s_x_[0];
    double rmax = 0.0;
    for (int s = 0; s < n; ++s) {
      lo = lo.cwiseMin(s_x_[s]);
      hi = hi.cwiseMax(s_x_[s]);
      rmax = std::max(rmax, s_r_[s]);
    }
    double h = 2.0 * rmax + skin_;
    for (int a = 0; a < 3; ++a)
      if (periodic_[a]) {
        lo[a] = period_lo_[a];
        hi[a] = period_lo_[a] + period_len_[a];
      }
    const Vec3 ext = hi - lo;
    // Keep the grid at most ~2 cells per sphere for sparse scenes.
    while (true) {
      const double cells = (std::floor(ext.x() / h) + 1) * (std::floor(ext.y() / h) + 1) *
                           (std::floor(ext.z() / h) + 1);
      if (cells <= 2.0 * n + 27) break;
      h *= 1.26;
    }
    int nc[3];
    Vec3 inv;
    for (int a = 0; a < 3; ++a) {
      if (periodic_[a]) {
        // Whole cells over the period; fewer than three would visit a cell twice.
        nc[a] = static_cast<int>(period_len_[a] / h);
        if (nc[a] < 3) nc[a] = 1;
        inv[a] = nc[a] / period_len_[a];
      } else {
        nc[a] = static_cast<int>(ext[a] / h) + 1;
        inv[a] = 1.0 / h;
      }
    }
    const int nx = nc[0], ny = nc[1], nz = nc[2];
    std::vector<int> cell_of(n), cell_start(static_cast<std::size_t>(nx) * ny * nz + 1, 0);
    auto coord = [&](double x, int a) {
      double u = x - lo[a];
      if (periodic_[a]) u -= period_len_[a] * std::floor(u / period_len_[a]);
      return std::clamp(static_cast<int>(u * inv[a]), 0, nc[a] - 1);
    };
    auto cell_coord = [&](const Vec3& x, int& cx, int& cy, int& cz) {
      cx = coord(x.x(), 0);
      cy = coord(x.y(), 1);
      cz = coord(x.z(), 2);
    };
    for (int s = 0; s < n; ++s) {
      int cx, cy, cz;
      cell_coord(s_x_[s], cx, cy, cz);
      cell_of[s] = (cz * ny + cy) * nx + cx;
      ++cell_start[cell_of[s] + 1];
    }
    for (std::size_t c = 1; c < cell_start.size(); ++c) cell_start[c] += cell_start[c - 1];
    // Each cell's spheres in increasing order, with their positions (as columns), radii and bodies
    // laid out alongside: the visit reads them in a row. Padded by a row of eight lanes.
    std::vector<int> cell_items(n + 8, 0), fill(cell_start.begin(), cell_start.end() - 1);
    for (int s = 0; s < n; ++s) cell_items[fill[cell_of[s]]++] = s;
    std::vector<double> cell_px(n + 8, 0.0), cell_py(n + 8, 0.0), cell_pz(n + 8, 0.0), cell_r(n + 8, 0.0);
    std::vector<int> cell_body(n + 8, -1);
    for (int k = 0; k < n; ++k) {
      const int s = cell_items[k];
      cell_px[k] = s_x_[s].x();
      cell_py[k] = s_x_[s].y();
      cell_pz[k] = s_x_[s].z();
      cell_r[k] = s_r_[s];
      cell_body[k] = s_body_[s];
    }

    auto visit = [&](int i, Chunk& ch) {
      int cx, cy, cz;
      cell_coord(s_x_[i], cx, cy, cz);
      const Vec3 xi = s_x_[i];
      const double ri = s_r_[i] + skin_;
      const int bi = s_body_[i];
      // Neighbour cell range on an axis: clamped, or wrapped when periodic.
      auto range = [&](int c, int a, int& from, int& to) {
        if (periodic_[a]) {
          from = nc[a] == 1 ? 0 : -1;
          to = nc[a] == 1 ? 0 : 1;
        } else {
          from = std::max(0, c - 1) - c;
          to = std::min(nc[a] - 1, c + 1) - c;
        }
      };
      auto wrap = [&](int c, int a) { return periodic_[a] ? (c + nc[a]) % nc[a] : c; };
      int z0, z1, y0, y1, x0, x1;
      range(cz, 2, z0, z1);
      range(cy, 1, y0, y1);
      range(cx, 0, x0, x1);
      const int* const items = cell_items.data();
      for (int dz = z0; dz <= z1; ++dz)
        for (int dy = y0; dy <= y1; ++dy)
          for (int dx = x0; dx <= x1; ++dx) {
            const int c = (wrap(cz + dz, 2) * ny + wrap(cy + dy, 1)) * nx + wrap(cx + dx, 0);
            const int k_end = cell_start[c + 1];
            if (ch.j.size() < ch.used + static_cast<std::size_t>(k_end - cell_start[c]) + 8)
              ch.j.resize(2 * (ch.used + static_cast<std::size_t>(k_end - cell_start[c])) + 64);
            int* const out = ch.j.data();
#if defined(__AVX512F__) && defined(__AVX512VL__)
            if (!any_periodic_) {
              // Eight of the cell's spheres at a time: those after i (pairs are listed once, by
              // their first sphere), of another body, within reach; |d|² summed unfused.
              const __m512d px = _mm512_set1_pd(xi.x()), py = _mm512_set1_pd(xi.y()), pz = _mm512_set1_pd(xi.z());
              const __m512d pr = _mm512_set1_pd(ri);
              const __m256i vi = _mm256_set1_epi32(i), vb = _mm256_set1_epi32(bi);
              constexpr int kCur = _MM_FROUND_CUR_DIRECTION;
              for (int k = cell_start[c]; k < k_end; k += 8) {
                const __mmask8 in = k_end - k >= 8 ? __mmask8(0xFF) : __mmask8((1u << (k_end - k)) - 1u);
                const __m256i it = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(items + k));
                const __m256i bd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(cell_body.data() + k));
                __mmask8 m = in & _mm256_cmpgt_epi32_mask(it, vi) & _mm256_cmpneq_epi32_mask(bd, vb);
                if (!m) continue;
                const __m512d ddx = _mm512_sub_round_pd(px, _mm512_loadu_pd(cell_px.data() + k), kCur);
                const __m512d ddy = _mm512_sub_round_pd(py, _mm512_loadu_pd(cell_py.data() + k), kCur);
                const __m512d ddz = _mm512_sub_round_pd(pz, _mm512_loadu_pd(cell_pz.data() + k), kCur);
                const __m512d d2 = _mm512_add_round_pd(
                    _mm512_add_round_pd(_mm512_mul_round_pd(ddx, ddx, kCur), _mm512_mul_round_pd(ddy, ddy, kCur), kCur),
                    _mm512_mul_round_pd(ddz, ddz, kCur), kCur);
                const __m512d rc = _mm512_add_round_pd(pr, _mm512_loadu_pd(cell_r.data() + k), kCur);
                m &= _mm512_cmp_pd_mask(d2, _mm512_mul_round_pd(rc, rc, kCur), _CMP_LT_OQ);
                _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + ch.used), _mm256_maskz_compress_epi32(m, it));
                ch.used += static_cast<std::size_t>(__builtin_popcount(m));
              }
              continue;
            }
#endif
            // Only the cell's spheres after i (pairs are listed once, by their first sphere).
            for (int k = static_cast<int>(std::upper_bound(items + cell_start[c], items + k_end, i) - items);
                 k < k_end; ++k) {
              if (cell_body[k] == bi) continue;
              const double rc = ri + cell_r[k];
              const Vec3 xk(cell_px[k], cell_py[k], cell_pz[k]);
              const Vec3 d = any_periodic_ ? min_image(xi - xk) : Vec3(xi - xk);
              const double d2 = (d.x() * d.x() + d.y() * d.y()) + d.z() * d.z();
              if (d2 < rc * rc) out[ch.used++] = items[k];
            }
          }
    };
    // One visit of the cells, the planes near each sphere counted alongside.
    parallel_chunks(n, sphere_bounds_, nt, [&](int k, int lo_, int hi_) {
      Chunk& ch = chunks[static_cast<std::size_t>(k)];
      for (int i = lo_; i < hi_; ++i) {
        const std::size_t before = ch.used;
        visit(i, ch);
        new_first[i + 1] = static_cast<int>(ch.used - before);
        for (int w = 0; w < nw; ++w) new_wfirst[i + 1] += near_wall(i, w) ? 1 : 0;
      }
    });
  }
  // The chunks' lists laid out one after the other (the list does not depend on the split).
  for (int i = 0; i < n; ++i) {
    new_first[i + 1] += new_first[i];
    new_wfirst[i + 1] += new_wfirst[i];
  }
  const auto np = static_cast<std::size_t>(new_first[n]);
  new_j.resize(np);  // (every entry is written below)
  new_tan.resize(np);
  new_roll.resize(np);
  new_f.resize(np);
  std::vector<PairHistory> new_walls(static_cast<std::size_t>(new_wfirst[n]));
  pair_active_.resize(np);
  pair_const_.resize(np);
  pair_i_.resize(np);
  wall_active_.resize(new_walls.size());
  wall_const_.resize(new_walls.size());
  s_xref_.resize(s_x_.size());
  const bool old_f = pair_f_.size() == pair_j_.size();
  // Each chunk's part of the lists, on the same chunks: the candidates sorted; the contact
  // history and last force carried over from the previous lists (both sorted by j; new pairs,
  // and spheres added since, have none); the pairs' constants and owners; the planes likewise;
  // and the positions the next rebuild is measured from.
  parallel_chunks(n, sphere_bounds_, nt, [&](int k, int lo_, int hi_) {
    const Chunk& ch = chunks[static_cast<std::size_t>(k)];
    std::copy(ch.j.begin(), ch.j.begin() + static_cast<std::ptrdiff_t>(ch.used), new_j.begin() + new_first[lo_]);
    for (int i = lo_; i < hi_; ++i) {
      std::sort(new_j.begin() + new_first[i], new_j.begin() + new_first[i + 1]);
      const bool had = static_cast<std::size_t>(i) + 1 < pair_first_.size();
      int o = had ? pair_first_[i] : 0;
      const int oe = had ? pair_first_[i + 1] : 0;
      for (int p = new_first[i]; p < new_first[i + 1]; ++p) {
        const int j = new_j[p];
        while (o < oe && pair_j_[o] < j) ++o;
        if (o < oe && pair_j_[o] == j) {
          new_tan[p] = pair_tan_[o];
          new_roll[p] = pair_roll_[o];
          new_f[p] = old_f ? pair_f_[o] : Vec3::Zero();
        } else {
          new_tan[p] = PairTangential{};
          new_roll[p] = PairRolling{};
          new_f[p] = Vec3::Zero();
        }
        pair_const_[p] = make_const(s_r_[i] * s_r_[j] / (s_r_[i] + s_r_[j]),
                                    s_mass_[i] * s_mass_[j] / (s_mass_[i] + s_mass_[j]),
                                    materials_.law(s_mat_[i], s_mat_[j]));
        pair_active_[p] = new_tan[p].st != 0.0 ? 1 : 0;  // carried-over contacts are still open
        pair_i_[p] = i;
      }
      int p = new_wfirst[i];
      for (int w = 0; w < nw; ++w)
        if (near_wall(i, w)) new_walls[static_cast<std::size_t>(p++)] = PairHistory{w, Vec3::Zero(), Vec3::Zero(), 0.0, 0.0};
      if (static_cast<std::size_t>(i) + 1 < wall_first_.size()) {
        o = wall_first_[i];
        const int we = wall_first_[i + 1];
        for (p = new_wfirst[i]; p < new_wfirst[i + 1] && o < we; ++p) {
          while (o < we && walls_[o].j < new_walls[p].j) ++o;
          if (o < we && walls_[o].j == new_walls[p].j) new_walls[p] = walls_[o];
        }
      }
      for (p = new_wfirst[i]; p < new_wfirst[i + 1]; ++p) {
        wall_const_[p] = make_const(s_r_[i], s_mass_[i], materials_.law(s_mat_[i], planes_[new_walls[p].j].material));
        wall_active_[p] = new_walls[p].st != 0.0 ? 1 : 0;
      }
    }
    std::copy(s_x_.begin() + lo_, s_x_.begin() + hi_, s_xref_.begin() + lo_);
  });
  pair_first_ = std::move(new_first);
  std::swap(pair_j_, new_j);
  std::swap(pair_tan_, new_tan);
  std::swap(pair_roll_, new_roll);
  std::swap(pair_f_, new_f);
  spare_j_ = std::move(new_j);
  spare_tan_ = std::move(new_tan);
  spare_roll_ = std::move(new_roll);
  spare_f_ = std::move(new_f);
  wall_first_ = std::move(new_wfirst);
  walls_ = std::move(new_walls);
  wall_out_.assign(walls_.size(), PairOut{Vec3::Zero(), Vec3::Zero()});
  // Incidence of each sphere as the second member of a pair, in increasing pair order.
  second_first_.assign(n + 1, 0);
  for (const int j : pair_j_) ++second_first_[j + 1];
  for (int i = 0; i < n; ++i) second_first_[i + 1] += second_first_[i];
  pair_slot_.resize(pair_j_.size());
  j_share_.resize(pair_j_.size());  // the slots read are cleared when their spheres are marked (mark_deferred)
  j_sum_.assign(static_cast<std::size_t>(n), PairOut{Vec3::Zero(), Vec3::Zero()});
  {
    std::vector<int> at(second_first_.begin(), second_first_.end() - 1);
    for (std::size_t p = 0; p < pair_j_.size(); ++p) pair_slot_[p] = at[pair_j_[p]]++;
  }
  find_sphere_material();
  find_mesh_candidates();
  plane_ref_.clear();
  for (const Plane& pl : planes_) plane_ref_.push_back(pl.point);
  bounds_stale_ = true;
}

void DemSystem::index_owners() {
  const int n = static_cast<int>(pair_first_.size()) - 1;
  pair_i_.resize(pair_j_.size());
  for (int i = 0; i < n; ++i)
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) pair_i_[p] = i;
  find_sphere_material();
}

void DemSystem::find_sphere_material() {
  sphere_material_ = s_mat_.empty() ? -1 : s_mat_[0];
  for (const int m : s_mat_)
    if (m != sphere_material_) sphere_material_ = -1;
}

// Work estimates in units of about one skipped pair: a pair evaluated costs the contact kernel
// (frozen–frozen pairs only the test), a wall or mesh candidate a plane or triangle test, a free
// body its integration, sphere update and gather.
void DemSystem::balance_threads() {
  bounds_stale_ = false;
  any_frozen_ = std::any_of(s_frozen_.begin(), s_frozen_.end(), [](std::uint8_t f) { return f != 0; });
  const int nt = settings_.threads;
  const int n = sphere_count(), nb = body_count();
  if (nt <= 1 || !settings_.balance_threads) {
    sphere_bounds_.clear(), body_bounds_.clear(), motion_bounds_.clear();
    for (ChunkClock* c : {&pair_clock_, &gather_clock_}) *c = ChunkClock{};
    if (nt > 1)  // the even split, given: the shares' sums follow the chunks
      for (int t = 0; t <= nt; ++t) sphere_bounds_.push_back(static_cast<int>(static_cast<long long>(n) * t / nt));
    mark_deferred();
    return;
  }
  std::vector<std::int64_t> ws(static_cast<std::size_t>(n)), wb(static_cast<std::size_t>(nb));
  const bool meshes = !meshes_.empty() && static_cast<int>(mesh_cand_first_.size()) == n + 1;
  for (int i = 0; i < n; ++i) {
    std::int64_t w = 2;
    const bool fi = s_frozen_[i] != 0;
    if (fi)
      for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) w += s_frozen_[pair_j_[p]] ? 1 : 8;
    else
      w += 8 * (pair_first_[i + 1] - pair_first_[i]);
    w += 4 * (wall_first_[i + 1] - wall_first_[i]);
    if (meshes) w += 8 * (mesh_cand_first_[i + 1] - mesh_cand_first_[i]);
    ws[static_cast<std::size_t>(i)] = w;
  }
  for (int b = 0; b < nb; ++b) {
    std::int64_t w = 1;
    if (!b_frozen_[b]) {
      w += 8;
      for (int s = b_first_[b]; s < b_first_[b] + b_nsph_[b]; ++s) w += 3 + (second_first_[s + 1] - second_first_[s]);
    }
    wb[static_cast<std::size_t>(b)] = w;
    if (!b_clump_[b]) ws[static_cast<std::size_t>(b_first_[b])] += w;  // closed in the pass, most of them
  }
  for (ChunkClock* c : {&pair_clock_, &gather_clock_}) retune_shares(*c, nt);
  sphere_bounds_ = balanced_bounds(ws, nt, pair_clock_.share);
  // A pair whose j lies in a later chunk writes a slot that chunk's thread also writes (the
  // line comes from the other core): more work for the earlier chunk. Split again with it.
  {
    std::size_t c = 0;
    constexpr std::int64_t w_cross = 12;  // measured on the dense bed, two threads: 10–16 best
    for (int i = 0; i < n; ++i) {
      while (i >= sphere_bounds_[c + 1]) ++c;
      // (a sphere's partners are in increasing order: its last one tells whether any crosses)
      if (pair_first_[i] == pair_first_[i + 1] || pair_j_[pair_first_[i + 1] - 1] < sphere_bounds_[c + 1]) continue;
      for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p)
        if (pair_j_[p] >= sphere_bounds_[c + 1]) ws[static_cast<std::size_t>(i)] += w_cross;
    }
    sphere_bounds_ = balanced_bounds(ws, nt, pair_clock_.share);
  }
  record_work(pair_clock_, ws, sphere_bounds_);
  mark_deferred();
  std::vector<std::int64_t> wl(late_.size());
  for (std::size_t k = 0; k < late_.size(); ++k) wl[k] = wb[static_cast<std::size_t>(late_[k])];
  body_bounds_ = balanced_bounds(wl, nt, gather_clock_.share);
  record_work(gather_clock_, wl, body_bounds_);
  // The opening kick and drift on the pair pass's chunks (each body with its first sphere): what
  // a thread moves, it reads next in its pair pass from its own cache. The pass is short: where
  // the two cores share no cache, a line fetched from the other one costs more than its share of
  // the work does (measured 2026-12-25: +2.5 % on two threads with a 350 ns round trip, no change
  // with 110 ns).
  motion_bounds_.assign(static_cast<std::size_t>(nt) + 1, nb);
  motion_bounds_[0] = 0;
  for (int t = 1; t < nt; ++t) {
    const int s = sphere_bounds_[static_cast<std::size_t>(t)];
    motion_bounds_[static_cast<std::size_t>(t)] = s < n ? s_body_[s] + (b_first_[s_body_[s]] < s ? 1 : 0) : nb;
  }
}

// A sphere whose pairs are not all met in its own chunk of the pass (some pair's first sphere
// lies in an earlier chunk) takes its shares in slots; the others as running sums.
void DemSystem::mark_deferred() {
  const int n = sphere_count();
  s_defer_.assign(static_cast<std::size_t>(n), 0);
  any_defer_ = false;
  mark_deferred_spheres();
  // The lone spheres not deferred close their step in the pass over the pairs; the other bodies
  // after it.
  s_early_.assign(static_cast<std::size_t>(n), 0);
  late_.clear();
  for (int b = 0; b < body_count(); ++b) {
    const int s = b_first_[b];
    if (!b_clump_[b] && !s_defer_[static_cast<std::size_t>(s)])
      s_early_[static_cast<std::size_t>(s)] = 1;
    else
      late_.push_back(b);
  }
}

void DemSystem::mark_deferred_spheres() {
  const int n = sphere_count();
  if (sphere_bounds_.size() < 3 || static_cast<int>(pair_first_.size()) != n + 1) return;
  std::size_t c = 0;  // the chunk of sphere i: sphere_bounds_[c] <= i < sphere_bounds_[c + 1]
  for (int i = 0; i < n; ++i) {
    while (i >= sphere_bounds_[c + 1]) ++c;
    // (a sphere's partners are in increasing order: its last one tells whether any crosses)
    if (pair_first_[i] == pair_first_[i + 1] || pair_j_[pair_first_[i + 1] - 1] < sphere_bounds_[c + 1]) continue;
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p)
      if (pair_j_[p] >= sphere_bounds_[c + 1]) {
        s_defer_[static_cast<std::size_t>(pair_j_[p])] = 1;
        any_defer_ = true;
      }
  }
  // Their slots start empty: the pass writes those of touching pairs, the others stay zero.
  if (any_defer_ && static_cast<int>(second_first_.size()) == n + 1 && j_share_.size() == pair_j_.size())
    for (int s = 0; s < n; ++s)
      if (s_defer_[static_cast<std::size_t>(s)])
        for (int k = second_first_[s]; k < second_first_[s + 1]; ++k) j_share_[static_cast<std::size_t>(k)] = PairOut{Vec3::Zero(), Vec3::Zero()};
}

DemSystem::PairConst DemSystem::make_const(double r_star, double m_star, const PairLaw& law) const {
  const double kn = 2.0 * law.e_star * std::sqrt(r_star);
  return {r_star, m_star, kn, restitution_damping(law.beta, kn, m_star)};
}

// A contact that opens loses what its springs still held: count it as dissipated.
void DemSystem::release_history(PairHistory& h, double& diss) {
  diss += 0.5 * h.st * h.xi.squaredNorm();
  if (h.kr > 0.0) diss += 0.5 * h.mr.squaredNorm() / h.kr;
  h = PairHistory{h.j, Vec3::Zero(), Vec3::Zero(), 0.0, 0.0};
}

void DemSystem::release_pair(std::size_t p, double& diss) {
  PairHistory h = pair_history(p);
  release_history(h, diss);
  set_pair_history(p, h);
}

void DemSystem::set_pairs(const std::vector<PairHistory>& h) {
  pair_j_.resize(h.size());
  pair_tan_.resize(h.size());
  pair_roll_.resize(h.size());
  for (std::size_t p = 0; p < h.size(); ++p) {
    pair_j_[p] = h[p].j;
    set_pair_history(p, h[p]);
  }
}

std::vector<DemSystem::PairHistory> DemSystem::pairs() const {
  std::vector<PairHistory> h(pair_j_.size());  // zeroed, padding too: checkpoints byte for byte
  for (std::size_t p = 0; p < h.size(); ++p) {
    h[p].j = pair_j_[p];
    h[p].xi = pair_tan_[p].xi;
    h[p].mr = pair_roll_[p].mr;
    h[p].st = pair_tan_[p].st;
    h[p].kr = pair_roll_[p].kr;
  }
  return h;
}

// One body's half kick and drift, inlined into the passes over the bodies.
[[gnu::always_inline]] inline void DemSystem::kick_body(int b, double h, double vmax2, int& bad) {
  b_v_[b] += (h * b_inv_mass_[b]) * b_f_[b];
  b_l_[b] += h * b_t_[b];
  if (!b_clump_[b]) {
    b_w_[b] = b_inv_inertia_[b].x() * b_l_[b];
    const int s = b_first_[b];
    s_v_[s] = b_v_[b];
    s_w_[s] = b_w_[b];
  } else {
    b_w_[b] = omega_from_momentum(b_q_[b], b_inv_inertia_[b], b_l_[b]);
    update_spheres_of(b);
  }
  const double v2 = b_v_[b].squaredNorm();
  if (!(v2 <= vmax2) || !b_w_[b].allFinite()) bad = 1;
}

[[gnu::always_inline]] inline void DemSystem::drift_body(int b, double h) {
  b_x_[b] += h * b_v_[b];
  if (!b_clump_[b]) {
    s_x_[b_first_[b]] = b_x_[b];
    update_unit_omega(b_first_[b]);
    return;
  }
  // Midpoint rotation with the (exactly conserved, when torque-free) angular momentum.
  const Vec3 w0 = omega_from_momentum(b_q_[b], b_inv_inertia_[b], b_l_[b]);
  const Quat q_half = (rotation_quat(w0, 0.5 * h) * b_q_[b]).normalized();
  const Vec3 w_half = omega_from_momentum(q_half, b_inv_inertia_[b], b_l_[b]);
  b_q_[b] = (rotation_quat(w_half, h) * b_q_[b]).normalized();
  b_w_[b] = omega_from_momentum(b_q_[b], b_inv_inertia_[b], b_l_[b]);
  update_spheres_of(b);
}

#include "solver/dem/contact_kernel.inl"

// The candidate pairs of spheres ib..ie: the touching ones listed in tl (their count returned),
// the ones that opened since the last step in rel (nr of them). One flat loop over the pairs
// without a branch on the test: every entry is written, only the counts move on.
template <bool kPeriodic, bool kFrozen>
int DemSystem::list_touching(int ib, int ie, Touch* __restrict__ tl, int* __restrict__ rel, int& nr_out) {
  const int* const __restrict__ pi = pair_i_.data();
  const int* const __restrict__ pj = pair_j_.data();
  const Vec3* const __restrict__ sx = s_x_.data();
  const double* const __restrict__ sr = s_r_.data();
  const std::uint8_t* const __restrict__ sfrozen = s_frozen_.data();
  std::uint8_t* const __restrict__ pactive = pair_active_.data();
  const PairTangential* const ph = pair_tan_.data();
  const int p_last = std::max(pair_first_.back() - 1, 0);
  int nk = 0, nr = 0;
  for (int p = pair_first_[ib], p_end = pair_first_[ie]; p < p_end; ++p) {
    const int i = pi[p], j = pj[p];
    __builtin_prefetch(&ph[std::min(p + 16, p_last)]);  // the history of a pair 16 ahead
    if (kFrozen && sfrozen[i] && sfrozen[j]) continue;  // held as it stands, history and all
    const packed::P3 d = kPeriodic ? packed::load(min_image(sx[i] - sx[j]))
                                   : packed::load(sx[i]) - packed::load(sx[j]);
    const double ri = sr[i], rj = sr[j];
    const double rs = ri + rj;
    const double d2 = packed::squared_norm(d);
    const int touching = !(d2 >= rs * rs);  // (a NaN distance goes on to the law, as before)
    rel[nr] = p;
    nr += pactive[p] & (touching ^ 1);
    pactive[p] = static_cast<std::uint8_t>(touching);
    Touch& t = tl[nk];
    packed::store_row(t.d, d, d2);
    t.r_i = ri;
    t.r_j = rj;
    t.p = p;
    t.i = i;
    t.j = j;
    nk += touching;
  }
  nr_out = nr;
  return nk;
}

// Four sphere pairs with constant-torque rolling: their rows gathered into lanes, the law, and
// its results scattered back (the history to its pair, −f and j's torque to j's slot).
[[gnu::always_inline]] inline void DemSystem::sphere_pairs_cdt4(const Touch* tl, const int* k,
                                                                int n, const PairLaw* const* law,
                                                                TouchOut* out, BlockSums* sums,
                                                                int& deep) {
  using packed::load;
  const Touch& t0 = tl[k[0]];
  const Touch& t1 = tl[k[1]];
  const Touch& t2 = tl[k[2]];
  const Touch& t3 = tl[k[3]];
  packed::CdtPairs4 c;
  packed::D4 unused;
  packed::load_rows(t0.d, t1.d, t2.d, t3.d, c.d.x, c.d.y, c.d.z, c.d2);
  packed::load_rows(&t0.r_i, &t1.r_i, &t2.r_i, &t3.r_i, c.r_i, c.r_j, unused, unused);
  PairTangential* const h[4] = {&pair_tan_[t0.p], &pair_tan_[t1.p], &pair_tan_[t2.p], &pair_tan_[t3.p]};
  packed::load_rows(h[0]->xi.data(), h[1]->xi.data(), h[2]->xi.data(), h[3]->xi.data(), c.xi.x, c.xi.y,
                    c.xi.z, c.st_old);
  const packed::CdtLaw4 law4 = packed::cdt_law4(*law[0], *law[1], *law[2], *law[3]);
  const double* const sm = s_mass_.data();
  c.m_i = packed::lanes(sm[t0.i], sm[t1.i], sm[t2.i], sm[t3.i]);
  c.m_j = packed::lanes(sm[t0.j], sm[t1.j], sm[t2.j], sm[t3.j]);
  const auto rows = [&](const std::vector<Vec3>& a, bool of_i) {
    return packed::from_rows(load(a[of_i ? t0.i : t0.j]), load(a[of_i ? t1.i : t1.j]),
                             load(a[of_i ? t2.i : t2.j]), load(a[of_i ? t3.i : t3.j]));
  };
  c.dv = packed::from_rows(load(s_v_[t0.i]) - load(s_v_[t0.j]), load(s_v_[t1.i]) - load(s_v_[t1.j]),
                           load(s_v_[t2.i]) - load(s_v_[t2.j]), load(s_v_[t3.i]) - load(s_v_[t3.j]));
  c.w_i = rows(s_w_, true);
  c.w_j = rows(s_w_, false);
  c.wu_i = rows(s_wu_, true);
  c.wu_j = rows(s_wu_, false);
  const packed::CdtPairs4Result r =
      packed::cdt_sphere_pairs4(c, law4, settings_.dt);
  const packed::D4 lim = packed::set1(settings_.max_overlap_fraction) * packed::min(c.r_i, c.r_j);
  if (packed::bits(r.overlap > lim) & ((1 << n) - 1)) deep = 1;
  double* hr[4] = {h[0]->xi.data(), h[1]->xi.data(), h[2]->xi.data(), h[3]->xi.data()};
  packed::store_rows(r.xi.x, r.xi.y, r.xi.z, r.st, hr, n);
  packed::P3 f[4], ti[4], tj[4];
  packed::to_rows(r.f, f);
  packed::to_rows(r.t_i, ti);
  packed::to_rows(r.t_j, tj);
  alignas(32) double diss[4], mwork[4];
  packed::store4(diss, r.dissipated);
  packed::store4(mwork, r.model_work);
  const Touch* const t[4] = {&t0, &t1, &t2, &t3};
  for (int l = 0; l < n; ++l) {
    const packed::P3 e = packed::two(diss[l], mwork[l]);
    if (sums) {
      sums->add(t[l]->i, f[l], ti[l], e);
      share_with_j(t[l]->p, t[l]->j, f[l], tj[l], sums->keep_f);
    } else {  // shared in list order by the caller
      TouchOut& o = out[k[l]];
      o.f = f[l];
      o.t = ti[l];
      o.e = e;
      o.t_j = tj[l];
    }
  }
}

// Any other sphere pair: the composed kernel, one pair.
void DemSystem::sphere_pair_general(const Touch& t, const PairLaw& law, TouchOut& o, int& deep) {
  const int p = t.p, i = t.i, j = t.j;
  const Vec3 d(t.d[0], t.d[1], t.d[2]);
  PairHistory h = pair_history(p);
  project_onto_tangent_plane_dir(h.xi, d, t.d[3]);
  const double dist = std::sqrt(t.d[3]);
  const Vec3 nrm = d * (1.0 / dist);
  const double ri = t.r_i, rj = t.r_j;
  const double overlap = (ri + rj) - dist;
  if (overlap > settings_.max_overlap_fraction * std::min(ri, rj)) deep = 1;
  const double arm_i = ri - 0.5 * overlap, arm_j = rj - 0.5 * overlap;
  const Vec3 vrel = s_v_[i] - s_v_[j] - (arm_i * s_w_[i] + arm_j * s_w_[j]).cross(nrm);
  Vec3 f, ti, tj;
  double diss = 0.0, mwork = 0.0;
  contact_kernel<true>(nrm, overlap, pair_const_[p], arm_i, arm_j, vrel, s_w_[i], s_wu_[i], s_w_[j],
                       s_wu_[j], s_inertia_[i], s_inertia_[j], law, h, diss, mwork, f, ti, tj);
  set_pair_history(p, h);
  o.f = packed::load(f);
  o.t = packed::load(ti);
  o.e = packed::two(diss, mwork);
  o.t_j = packed::load(tj);
}

void DemSystem::compute_forces(double kick_h) {
  mesh_touching_valid_ = false;  // listed again at the end (a blow-up thrown before leaves it so)
  const int n = sphere_count();
  const int nt = settings_.threads;
  const double lim = settings_.max_overlap_fraction;
  std::atomic<int> too_deep{0};
  pair_f_current_ = keep_pair_f_;
  // The pass's chunks must be the ones the shares' routes were marked for (mark_deferred).
  if (bounds_stale_ || static_cast<int>(s_defer_.size()) != n || static_cast<int>(s_early_.size()) != n ||
      (nt > 1 && (static_cast<int>(sphere_bounds_.size()) != nt + 1 || sphere_bounds_.back() != n)))
    balance_threads();
  refresh_body_consts();
  const Vec3 g = settings_.gravity;
  const double vmax2 = settings_.max_velocity * settings_.max_velocity;
  std::atomic<int> bad{0};
  parallel_bounds(n, sphere_bounds_, nt, [&, lim, g, kick_h, vmax2](int lo_, int hi_) {
    // The pair loop reads its arrays through local pointers: its stores (the one-byte touching
    // flags may alias anything) would otherwise make every array's address be loaded again.
    const Vec3* const sx = s_x_.data();
    const Vec3* const sw = s_w_.data();
    const Vec3* const swu = s_wu_.data();
    const double* const sr = s_r_.data();
    const int* const smat = s_mat_.data();
    const std::uint8_t* const sfrozen = s_frozen_.data();
    const int* const pfirst = pair_first_.data();
    const int* const pslot = pair_slot_.data();
    PairOut* const jshare = j_share_.data();
    const bool periodic = any_periodic_, any_frozen = any_frozen_, keep_f = keep_pair_f_;
    const PairLaw* const one_law = sphere_material_ >= 0 ? &materials_.law(sphere_material_, sphere_material_) : nullptr;
    const PairLaw* const one_cdt_law =
        one_law && one_law->rolling == RollingModel::kConstantTorque ? one_law : nullptr;
    const std::uint8_t* const searly = s_early_.data();
    int deep_here = 0, bad_here = 0;
    // Scratch kept by each thread from step to step (a block lists a few hundred pairs).
    thread_local std::vector<Touch> touch;
    thread_local std::vector<TouchOut> touch_out;
    thread_local std::vector<int> release_scratch, cdt_scratch;
    thread_local std::vector<const PairLaw*> law_scratch;
    double release_diss[kPairBlock];
    for (int ib = lo_; ib < hi_; ib += kPairBlock) {
      const int ie = std::min(ib + kPairBlock, hi_);
      // The candidates of a block of spheres: the touching ones listed, the others released.
      // At most every candidate of the block touches: room for that, then raw pointers (stores
      // through the one-byte touching flags would make the vectors' ends be loaded again).
      const std::size_t room = static_cast<std::size_t>(pfirst[ie] - pfirst[ib]) + 4;
      if (touch.size() < room) {
        for (auto* v : {&release_scratch, &cdt_scratch}) v->resize(2 * room);
        touch.resize(2 * room);
        touch_out.resize(2 * room);
        law_scratch.resize(2 * room);
      }
      Touch* const tl = touch.data();
      int* const rel = release_scratch.data();
      const int* const pi = pair_i_.data();
      int nr = 0;
      const int nk = periodic ? (any_frozen ? list_touching<true, true>(ib, ie, tl, rel, nr)
                                            : list_touching<true, false>(ib, ie, tl, rel, nr))
                              : (any_frozen ? list_touching<false, true>(ib, ie, tl, rel, nr)
                                            : list_touching<false, false>(ib, ie, tl, rel, nr));
      for (int b = 0; b < ie - ib; ++b) release_diss[b] = 0.0;
      for (int r = 0; r < nr; ++r) {  // pairs that opened: their springs' energy is dissipated
        const int p = rel[r];
        release_pair(p, release_diss[pi[p] - ib]);
        jshare[pslot[p]] = PairOut{Vec3::Zero(), Vec3::Zero()};
      }
      // The laws: constant-torque pairs four at a time, any other one by one. Each sphere's
      // sums over its pairs are taken in list order (its pairs' order): as the law runs where
      // one law serves all, else from the results in list order.
      packed::P3 sum_f[kPairBlock], sum_t[kPairBlock], sum_e[kPairBlock];
      for (int b = 0; b < ie - ib; ++b) {
        sum_f[b] = packed::zero();
        sum_t[b] = packed::zero();
        sum_e[b] = packed::two(release_diss[b], 0.0);
      }
      BlockSums sums{sum_f, sum_t, sum_e, release_diss, ib, keep_f};
      TouchOut* const out = touch_out.data();
      int* const cdt = cdt_scratch.data();
      const PairLaw** const cdt_law = law_scratch.data();
      if (one_cdt_law) {  // every sphere pair has it: all the block's pairs in order
        for (int c = 0; c < nk; c += 4) {
          const int lanes = std::min(4, nk - c);
          const int k4[4] = {c, c + std::min(1, lanes - 1), c + std::min(2, lanes - 1), c + std::min(3, lanes - 1)};
          const PairLaw* const l4[4] = {one_cdt_law, one_cdt_law, one_cdt_law, one_cdt_law};
          sphere_pairs_cdt4(tl, k4, lanes, l4, out, &sums, deep_here);
        }
      } else {
        int nc = 0;
        for (int k = 0; k < nk; ++k) {
          const PairLaw& law = materials_.law(smat[tl[k].i], smat[tl[k].j]);
          if (law.rolling == RollingModel::kConstantTorque) {
            cdt[nc] = k;
            cdt_law[nc++] = &law;
          } else {
            sphere_pair_general(tl[k], law, out[k], deep_here);
          }
        }
        for (int l = 0; l < 3 && nc > 0; ++l) {  // lanes past the last repeat it (results unused)
          cdt[nc + l] = cdt[nc - 1];
          cdt_law[nc + l] = cdt_law[nc - 1];
        }
        for (int c = 0; c < nc; c += 4)
          sphere_pairs_cdt4(tl, cdt + c, std::min(4, nc - c), cdt_law + c, out, nullptr, deep_here);
        for (int k = 0; k < nk; ++k) {
          sums.add(tl[k].i, out[k].f, out[k].t, out[k].e);
          share_with_j(tl[k].p, tl[k].j, out[k].f, out[k].t_j, keep_f);
        }
      }
      for (int i = ib; i < ie; ++i) {
        const Vec3 xi = sx[i];
        const double ri = sr[i];
        const int mi = smat[i];
        const bool frozen_i = sfrozen[i] != 0;
        double diss = packed::first(sum_e[i - ib]), mwork = packed::second(sum_e[i - ib]);
        const packed::P3 f_i = sum_f[i - ib], t_i = sum_t[i - ib];
        Vec3 fi, ti_sum;
        packed::store(fi, f_i);
        packed::store(ti_sum, t_i);
        for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p) {
          PairHistory& h = walls_[p];
          const Plane& pl = planes_[h.j];
          const double dist = (xi - pl.point).dot(pl.normal);
          const double overlap = ri - dist;
          if (overlap <= 0.0) {
            if (wall_active_[p]) {
              wall_active_[p] = 0;
              release_history(h, diss);
            }
            continue;
          }
          wall_active_[p] = 1;
          if (overlap > lim * ri) deep_here = 1;
          const double arm_i = ri - 0.5 * overlap;
          const Vec3 vrel = s_v_[i] - pl.velocity - arm_i * s_w_[i].cross(pl.normal);
          PairOut& out = wall_out_[p];
          Vec3 ti, tunused;
          contact_kernel<false>(pl.normal, overlap, wall_const_[p], arm_i, 0.0, vrel, sw[i], swu[i],
                                sw[i], swu[i],
                                s_inertia_[i], 0.0, materials_.law(mi, pl.material), h, diss, mwork,
                                out.f, ti, tunused);
          fi += out.f;
          ti_sum += ti;
        }
        if (!meshes_.empty() && (mesh_cand_first_[i] != mesh_cand_first_[i + 1] || !mesh_contacts_[i].empty())) {
          bool deep = false;
          mesh_contacts_of(i, diss, mwork, fi, ti_sum, deep);
          if (deep) deep_here = 1;
        }
        if (!frozen_i) {  // a frozen sphere keeps the forces of its body's last free step
          s_f_[i] = fi;  // i's own pairs and walls; the pairs where i is j are added below
          s_t_[i] = ti_sum;
        }
        s_diss_[i] += diss;
        s_model_[i] += mwork;
      }
      // The block's lone spheres whose shares are all in (every pair of theirs met in this
      // chunk, the last in this block) close their step here, while their lines are at hand: no
      // pair the pass meets later reads them (a pair's first sphere is the lower one).
      close_lone(ib, ie, searly, g, kick_h, vmax2, bad_here);
    }
    if (deep_here) too_deep.store(1, std::memory_order_relaxed);
    if (bad_here) bad.store(1, std::memory_order_relaxed);
  }, &pair_clock_);
  if (too_deep.load()) report_deep_overlap();
  if (!meshes_.empty()) {
    // Loads on the meshes, split on vertices by the barycentric weights, in sphere order.
    for (auto& vf : mesh_vertex_forces_) std::fill(vf.begin(), vf.end(), Vec3::Zero());
    mesh_touching_.clear();
    for (int i = 0; i < n; ++i) {
      if (!mesh_contacts_[i].empty()) mesh_touching_.push_back(i);
      for (const MeshContact& mc : mesh_contacts_[i]) {
        const auto& tr = meshes_[mc.mesh].triangles[mc.tri];
        for (int k = 0; k < 3; ++k) mesh_vertex_forces_[mc.mesh][tr[k]] -= mc.bary[k] * mc.force;
      }
    }
    mesh_touching_valid_ = true;
  }
  // The other bodies (clumps, lone spheres with shares from an earlier chunk): per sphere in a
  // fixed order, then per body.
  const int nl = static_cast<int>(late_.size());
  if (nl > 0) parallel_bounds(nl, body_bounds_, nt, [&, g, kick_h, vmax2](int lo_, int hi_) {
    // Local pointers, as in the pair loop: nothing the pass stores makes them be loaded again.
    const int* const bfirst = b_first_.data();
    const int* const bnsph = b_nsph_.data();
    const std::uint8_t* const bfrozen = b_frozen_.data();
    const std::uint8_t* const bclump = b_clump_.data();
    const double* const bmass = b_mass_.data();
    const Vec3* const bfext = b_fext_.data();
    const Vec3* const btext = b_text_.data();
    const int* const sfirst = second_first_.data();
    const PairOut* const jshare = j_share_.data();
    Vec3* const sf = s_f_.data();
    Vec3* const st = s_t_.data();
    Vec3* const bf = b_f_.data();
    Vec3* const bt = b_t_.data();
    const Vec3* const bweight = b_weight_.data();
    const bool any_ext = any_external_;
    const std::uint8_t* const sdefer = s_defer_.data();
    const bool any_defer = any_defer_;
    PairOut* const jsum = j_sum_.data();
    int bad_here = 0;
    for (int k = lo_; k < hi_; ++k) {
      const int b = late_[static_cast<std::size_t>(k)];
      const int first = bfirst[b], last = first + bnsph[b];
      // j's shares: its running sum (left zero for the next step), or its slots in order.
      for (int s = first; s < last && any_defer; ++s) {
        if (!sdefer[s]) continue;
        packed::P3 acc_f = packed::zero(), acc_t = packed::zero();
        for (int k = sfirst[s]; k < sfirst[s + 1]; ++k) {
          acc_f += packed::load(jshare[k].f);
          acc_t += packed::load(jshare[k].t);
        }
        packed::store(jsum[s].f, acc_f);
        packed::store(jsum[s].t, acc_t);
      }
      const bool clump = bclump[b] != 0;
      if (!clump) {
        close_lone(first, first + 1, nullptr, g, kick_h, vmax2, bad_here);
        continue;
      }
      // A frozen sphere keeps the forces of its last free step (its first half-kick when thawed).
      if (bfrozen[b]) {
        for (int s = first; s < last; ++s) jsum[s] = PairOut{Vec3::Zero(), Vec3::Zero()};
        continue;
      }
      // Where no load was ever set, the weight alone (m g rounded, as m g + 0 gives).
      Vec3 fb = any_ext ? Vec3(bmass[b] * g + bfext[b]) : bweight[b];
      Vec3 tb = any_ext ? btext[b] : Vec3::Zero();
      for (int s = first; s < last; ++s) {  // its own pairs, walls and meshes, then the shares
        Vec3 f, t;
        packed::store(f, packed::load(sf[s]) + packed::load(jsum[s].f));
        packed::store(t, packed::load(st[s]) + packed::load(jsum[s].t));
        jsum[s] = PairOut{Vec3::Zero(), Vec3::Zero()};
        sf[s] = f;
        st[s] = t;
        fb += f;
        tb += Vec3((s_x_[s] - b_x_[b]).cross(f) + t);
      }
      bf[b] = fb;
      bt[b] = tb;
      if (kick_h > 0.0) kick_body(b, kick_h, vmax2, bad_here);
    }
    if (bad_here) bad.store(1, std::memory_order_relaxed);
  }, &gather_clock_);
  if (kick_h > 0.0) lone_stale_ = true;
  if (bad.load()) check_state();
}

void DemSystem::report_deep_overlap() const {
  const double lim = settings_.max_overlap_fraction;
  for (int i = 0; i < sphere_count(); ++i) {
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) {
      const int j = pair_j_[p];
      const double ov = s_r_[i] + s_r_[j] - min_image(s_x_[i] - s_x_[j]).norm();
      const double rmin = std::min(s_r_[i], s_r_[j]);
      if (ov > lim * rmin) {
        std::ostringstream os;
        os << "overlap " << ov << " m between sphere " << i << " (body " << s_body_[i]
           << ") and sphere " << j << " (body " << s_body_[j] << ") at step " << step_ << " is "
           << 100.0 * ov / rmin << " % of the smaller radius (limit " << 100.0 * lim
           << " %, max_overlap_fraction); reduce dt or check the initial positions";
        throw BlowUpError(os.str());
      }
    }
    for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p) {
      const Plane& pl = planes_[walls_[p].j];
      const double ov = s_r_[i] - (s_x_[i] - pl.point).dot(pl.normal);
      if (ov > lim * s_r_[i]) {
        std::ostringstream os;
        os << "overlap " << ov << " m between sphere " << i << " (body " << s_body_[i]
           << ") and wall " << walls_[p].j << " at step " << step_ << " is "
           << 100.0 * ov / s_r_[i] << " % of its radius (limit " << 100.0 * lim
           << " %, max_overlap_fraction); reduce dt or check the initial positions";
        throw BlowUpError(os.str());
      }
    }
  }
  for (int i = 0; i < sphere_count() && !mesh_contacts_.empty(); ++i)
    for (const MeshContact& mc : mesh_contacts_[i]) {
      const double ov = s_r_[i] - (s_x_[i] - mc.point).norm();
      if (ov > lim * s_r_[i]) {
        std::ostringstream os;
        os << "overlap " << ov << " m between sphere " << i << " (body " << s_body_[i]
           << ") and mesh " << mc.mesh << " ('" << meshes_[mc.mesh].name << "', triangle " << mc.tri
           << ") at step " << step_ << " is " << 100.0 * ov / s_r_[i] << " % of its radius (limit "
           << 100.0 * lim << " %, max_overlap_fraction); reduce dt or check the initial positions";
        throw BlowUpError(os.str());
      }
    }
  throw BlowUpError("an overlap beyond max_overlap_fraction was detected at step " + std::to_string(step_));
}

void DemSystem::kick(double h) {
  sync_lone_bodies();  // kick_body keeps both copies
  const int nb = body_count();
  const double vmax2 = settings_.max_velocity * settings_.max_velocity;
  std::atomic<int> bad{0};
  parallel_bounds(nb, motion_bounds_, settings_.threads, [&, h, vmax2](int lo_, int hi_) {
    int bad_here = 0;
    for (int b = lo_; b < hi_; ++b)
      if (!b_frozen_[b]) kick_body(b, h, vmax2, bad_here);
    if (bad_here) bad.store(1, std::memory_order_relaxed);
  });
  if (bad.load()) check_state();
}

void DemSystem::kick_and_drift(double h_kick, double h_drift) {
  refresh_body_consts();
  const int nb = body_count();
  const double vmax2 = settings_.max_velocity * settings_.max_velocity;
  const double lim2 = 0.25 * skin_ * skin_;  // needs_rebuild's test, on the spheres moved
  std::atomic<int> bad{0}, moved{0};
  parallel_bounds(nb, motion_bounds_, settings_.threads, [&, h_kick, h_drift, vmax2, lim2](int lo_, int hi_) {
    // A lone sphere's kick and drift written out over local pointers (kick_body and drift_body
    // with the same operations in the same order; clumps take them as they are).
    const std::uint8_t* const bfrozen = b_frozen_.data();
    const std::uint8_t* const bclump = b_clump_.data();
    const int* const bfirst = b_first_.data();
    const double* const binv_mass = b_inv_mass_.data();
    const double* const binv_i0 = b_inv_i0_.data();
    const Vec3* const bf = b_f_.data();
    const Vec3* const bt = b_t_.data();
    Vec3* const bl = b_l_.data();
    Vec3* const sx = s_x_.data();
    Vec3* const sv = s_v_.data();
    Vec3* const sw = s_w_.data();
    Vec3* const swu = s_wu_.data();
    const Vec3* const sxref = s_xref_.data();
    int bad_here = 0, moved_here = 0;
    for (int b = lo_; b < hi_; ++b) {
      if (bfrozen[b]) continue;
      if (bclump[b]) {
        kick_body(b, h_kick, vmax2, bad_here);
        drift_body(b, h_drift);
        for (int s = bfirst[b]; s < bfirst[b] + b_nsph_[b]; ++s) moved_here |= (sx[s] - sxref[s]).squaredNorm() > lim2;
        continue;
      }
#if defined(__AVX512F__) && defined(__AVX512DQ__)
      {  // A run of up to eight free lone spheres whose spheres follow one another, eight lanes
         // at a time: the operations of the scalar code below (and of kick_body and drift_body),
         // each rounded as it rounds them.
        const int s = bfirst[b];
        int m = 1;
        while (m < 8 && b + m < hi_ && !bfrozen[b + m] && !bclump[b + m] && bfirst[b + m] == s + m) ++m;
        const __mmask8 in = static_cast<__mmask8>((1u << m) - 1u);
        const __m512d c8 = _mm512_mul_round_pd(_mm512_set1_pd(h_kick), _mm512_maskz_loadu_pd(in, binv_mass + b), kCur);
        const Rows8 v = fma8(spread(c8), load8(bf + b, m), load8(sv + s, m));
        const Rows8 l = fma8(_mm512_set1_pd(h_kick), load8(bt + b, m), load8(bl + b, m));
        const Rows8 w = mul8(spread(_mm512_maskz_loadu_pd(in, binv_i0 + b)), l);
        const Rows8 x = fma8(_mm512_set1_pd(h_drift), v, load8(sx + s, m));
        store8(bl + b, l, m);
        store8(sv + s, v, m);
        store8(sw + s, w, m);
        store8(sx + s, x, m);
        const Rows8 len = spread(_mm512_sqrt_pd(norm2_8(w)));
        const __m512d zero = _mm512_setzero_pd();
        const Rows8 wu{_mm512_maskz_div_pd(_mm512_cmp_pd_mask(len.a, zero, _CMP_GT_OQ), w.a, len.a),
                       _mm512_maskz_div_pd(_mm512_cmp_pd_mask(len.b, zero, _CMP_GT_OQ), w.b, len.b),
                       _mm512_maskz_div_pd(_mm512_cmp_pd_mask(len.c, zero, _CMP_GT_OQ), w.c, len.c)};
        store8(swu + s, wu, m);
        const __mmask8 slow = ~_mm512_cmp_pd_mask(norm2_8(v), _mm512_set1_pd(vmax2), _CMP_LE_OQ) & in;
        if (slow || any_not_finite(w)) bad_here = 1;
        if (_mm512_cmp_pd_mask(norm2_8(sub8(x, load8(sxref + s, m))), _mm512_set1_pd(lim2), _CMP_GT_OQ) & in) moved_here = 1;
        b += m - 1;
      }
#else
      const int s = bfirst[b];
      const Vec3 v = sv[s] + (h_kick * binv_mass[b]) * bf[b];
      const Vec3 l = bl[b] + h_kick * bt[b];
      const Vec3 w = binv_i0[b] * l;
      const Vec3 x = sx[s] + h_drift * v;
      bl[b] = l;
      sv[s] = v;
      sw[s] = w;
      sx[s] = x;
      const double w2 = w.squaredNorm();
      swu[s] = w2 > 0.0 ? Vec3(w / std::sqrt(w2)) : Vec3::Zero();
      if (!(v.squaredNorm() <= vmax2) || !w.allFinite()) bad_here = 1;
      moved_here |= (x - sxref[s]).squaredNorm() > lim2;
#endif
    }
    if (bad_here) bad.store(1, std::memory_order_relaxed);
    if (moved_here) moved.store(1, std::memory_order_relaxed);
  });
  drift_moved_ = moved.load();
  lone_stale_ = true;  // lone spheres' motion is in the sphere arrays only
  if (bad.load()) check_state();
}

void DemSystem::check_state() {
  sync_lone_bodies();
  const double vmax2 = settings_.max_velocity * settings_.max_velocity;
  for (int b = 0; b < body_count(); ++b) {
    const double v2 = b_v_[b].squaredNorm();
    if (!(v2 <= vmax2) || !b_w_[b].allFinite() || !b_x_[b].allFinite()) {
      std::ostringstream os;
      os << "body " << b << (b_clump_[b] ? " (clump)" : " (sphere)") << " at step " << step_
         << " has position " << vec_str(b_x_[b]) << ", velocity " << vec_str(b_v_[b])
         << " and angular velocity " << vec_str(b_w_[b]) << "; the limit is |v| <= "
         << settings_.max_velocity << " m/s (max_velocity). The run was stopped before writing"
         << " unphysical output; reduce dt or check the initial state";
      throw BlowUpError(os.str());
    }
  }
}

void DemSystem::drift(double h) {
  sync_lone_bodies();
  const int nb = body_count();
  parallel_bounds(nb, motion_bounds_, settings_.threads, [&, h](int lo_, int hi_) {
    for (int b = lo_; b < hi_; ++b)
      if (!b_frozen_[b]) drift_body(b, h);
  });
}

void DemSystem::step() {
  if (!prepared_) prepare();
  const double dt = settings_.dt;
  // Work of external loads and moving walls (half-step velocities, midpoint rule).
  double wext = 0.0;
  drift_moved_ = -1;  // set by this step's drift where it tests the spheres (kick_and_drift)
  move_supports_half(0.5 * dt);  // the supported planes' half kick: it needs nothing of the bodies'
  if (any_external_) {  // their work at the half-step velocities, before the drift turns clumps
    kick(0.5 * dt);
    for (int b = 0; b < body_count(); ++b)
      if (b_fext_[b].squaredNorm() > 0.0 || b_text_[b].squaredNorm() > 0.0)
        wext += (b_fext_[b].dot(b_v_[b]) + b_text_[b].dot(b_w_[b])) * dt;
    drift(dt);
  } else {
    kick_and_drift(0.5 * dt, dt);
  }
  for (Plane& pl : planes_) pl.point += dt * pl.velocity;
  for (SupportState& st : plane_support_)
    if (st.on) st.u += dt * st.v;
  for (int m = 0; m < mesh_count(); ++m)
    if (mesh_spin_[m].on)
      place_spinning_mesh(m, static_cast<double>(step_ + 1) * dt);
    else if (mesh_velocity_[m].squaredNorm() > 0.0)
      for (Vec3& v : meshes_[m].vertices) v += dt * mesh_velocity_[m];
  const bool rebuild = needs_rebuild();
  if (rebuild) {
    if (settings_.sort_every_rebuilds > 0 && (rebuilds_ + 1) % settings_.sort_every_rebuilds == 0)
      sort_spatially();  // ends with a rebuild
    else
      rebuild_neighbours();
  }
  compute_forces(0.5 * dt);  // with the closing half kick of each body after its force
  for (std::size_t p = 0; p < walls_.size(); ++p) {
    const Vec3& vw = planes_[walls_[p].j].velocity;
    if (wall_active_[p] && vw.squaredNorm() > 0.0) wext += wall_out_[p].f.dot(vw) * dt;
  }
  for (int m = 0; m < mesh_count(); ++m)
    for (std::size_t v = 0; v < meshes_[m].vertices.size(); ++v)
      wext -= mesh_vertex_forces_[m][v].dot(meshes_[m].vertex_velocities[v]) * dt;
  external_work_ += wext;
  accelerate_supports(0.5 * dt);
  ++step_;
}

void DemSystem::run(std::int64_t steps, const std::function<void(std::int64_t)>& each_step) {
  for (std::int64_t k = 0; k < steps; ++k) {
    step();
    if (each_step) each_step(step_);
  }
}

EnergyReport DemSystem::energy() const {
  sync_lone_bodies();
  EnergyReport e;
  for (int b = 0; b < body_count(); ++b) {
    e.kinetic_translational += 0.5 * b_mass_[b] * b_v_[b].squaredNorm();
    e.kinetic_rotational += 0.5 * b_w_[b].dot(b_l_[b]);
    e.gravitational -= b_mass_[b] * settings_.gravity.dot(body_unwrapped_position(b));
  }
  const int n = sphere_count();
  for (int i = 0; i < n && !pair_first_.empty(); ++i) {
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) {
      const int j = pair_j_[p];
      const double ov = s_r_[i] + s_r_[j] - min_image(s_x_[i] - s_x_[j]).norm();
      if (ov <= 0.0) continue;
      const double r_star = s_r_[i] * s_r_[j] / (s_r_[i] + s_r_[j]);
      const PairLaw& law = materials_.law(s_mat_[i], s_mat_[j]);
      e.elastic_normal += hertz_energy(law.e_star, r_star, ov);
      e.elastic_tangential += 0.5 * pair_tan_[p].st * pair_tan_[p].xi.squaredNorm();
      if (pair_roll_[p].kr > 0.0) e.elastic_rolling += 0.5 * pair_roll_[p].mr.squaredNorm() / pair_roll_[p].kr;
    }
    for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p) {
      const Plane& pl = planes_[walls_[p].j];
      const double ov = s_r_[i] - (s_x_[i] - pl.point).dot(pl.normal);
      if (ov <= 0.0) continue;
      const PairLaw& law = materials_.law(s_mat_[i], pl.material);
      e.elastic_normal += hertz_energy(law.e_star, s_r_[i], ov);
      e.elastic_tangential += 0.5 * walls_[p].st * walls_[p].xi.squaredNorm();
      if (walls_[p].kr > 0.0) e.elastic_rolling += 0.5 * walls_[p].mr.squaredNorm() / walls_[p].kr;
    }
  }
  for (int i = 0; i < n && !mesh_contacts_.empty(); ++i)
    for (const MeshContact& mc : mesh_contacts_[i]) {
      const double ov = s_r_[i] - (s_x_[i] - mc.point).norm();
      if (ov <= 0.0) continue;
      const PairLaw& law = materials_.law(s_mat_[i], meshes_[mc.mesh].material);
      e.elastic_normal += hertz_energy(law.e_star, s_r_[i], ov);
      e.elastic_tangential += 0.5 * mc.h.st * mc.h.xi.squaredNorm();
      if (mc.h.kr > 0.0) e.elastic_rolling += 0.5 * mc.h.mr.squaredNorm() / mc.h.kr;
    }
  for (double d : s_diss_) e.dissipated += d;
  for (double d : s_model_) e.model_work += d;
  e.external_work = external_work_;
  return e;
}

ContactStats DemSystem::contact_stats() const {
  ContactStats c;
  for (int i = 0; i < sphere_count() && !pair_first_.empty(); ++i) {
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) {
      if (!pair_active_[p]) continue;
      ++c.sphere_sphere;
      const int j = pair_j_[p];
      const double ov = s_r_[i] + s_r_[j] - min_image(s_x_[i] - s_x_[j]).norm();
      c.max_overlap_fraction = std::max(c.max_overlap_fraction, ov / std::min(s_r_[i], s_r_[j]));
    }
    for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p) {
      if (!wall_active_[p]) continue;
      ++c.sphere_wall;
      const Plane& pl = planes_[walls_[p].j];
      const double ov = s_r_[i] - (s_x_[i] - pl.point).dot(pl.normal);
      c.max_overlap_fraction = std::max(c.max_overlap_fraction, ov / s_r_[i]);
    }
  }
  for (const auto& v : mesh_contacts_) c.sphere_wall += v.size();
  c.neighbour_pairs = pair_j_.size();
  if (sphere_count() > 0)
    c.mean_contacts_per_sphere = (2.0 * c.sphere_sphere + c.sphere_wall) / sphere_count();
  return c;
}

std::vector<DemSystem::ContactView> DemSystem::contacts() const {
  std::vector<ContactView> out;
  for (int i = 0; i < sphere_count() && !pair_first_.empty(); ++i) {
    for (int p = pair_first_[i]; p < pair_first_[i + 1]; ++p) {
      if (!pair_active_[p]) continue;
      const int j = pair_j_[p];
      const Vec3 d = min_image(s_x_[i] - s_x_[j]);
      const double dist = d.norm();
      const double ov = s_r_[i] + s_r_[j] - dist;
      const Vec3 n = d / dist;
      Vec3 f = pair_f_[p];
      if (!(s_frozen_[i] && s_frozen_[j]) && !pair_f_current_)
        throw std::logic_error(
            "contacts(): the sphere pairs' forces were not kept at the last force evaluation "
            "(keep_contact_forces was off)");
      if (s_frozen_[i] && s_frozen_[j]) {
        if (ov <= 0.0) continue;  // moved apart while frozen (set aside): no longer touching
        // Not evaluated while both stand still (and a rebuild clears what was last given out):
        // the force it holds at rest, Hertz plus the Mindlin spring on its history; at rest
        // the dashpots give nothing.
        const double sn = pair_const_[p].kn * std::sqrt(ov);
        Vec3 xi = pair_tan_[p].xi;
        project_onto_tangent_plane_dir(xi, d, d.squaredNorm());  // as the force loop turns it
        f = 2.0 / 3.0 * sn * ov * n - sn * materials_.law(s_mat_[i], s_mat_[j]).st_over_sn * xi;
      }
      out.push_back({i, j, s_x_[i] - (s_r_[i] - 0.5 * ov) * n, f, Vec3(s_x_[i] - d)});
    }
    for (int p = wall_first_[i]; p < wall_first_[i + 1]; ++p) {
      if (!wall_active_[p]) continue;
      const Plane& pl = planes_[walls_[p].j];
      const double dist = (s_x_[i] - pl.point).dot(pl.normal);
      out.push_back({i, -(walls_[p].j + 1), s_x_[i] - dist * pl.normal, wall_out_[p].f, Vec3(s_x_[i] - dist * pl.normal)});
    }
    if (!mesh_contacts_.empty())
      for (const MeshContact& mc : mesh_contacts_[i])
        out.push_back({i, -(static_cast<int>(planes_.size()) + mc.mesh + 1), mc.point, mc.force, mc.point});
  }
  return out;
}

std::vector<DemSystem::MeshLoad> DemSystem::mesh_loads(int m) const {
  std::vector<MeshLoad> out;
  auto add = [&](const std::vector<MeshContact>& list) {
    for (const MeshContact& mc : list)
      if (mc.mesh == m) out.push_back({mc.tri, mc.point, -mc.force, mc.bary, mc.normal, mc.stiffness, mc.damping, mc.tangent_stiffness,
                      mc.tangent_damping});
  };
  if (mesh_touching_valid_)
    for (int i : mesh_touching_) add(mesh_contacts_[static_cast<std::size_t>(i)]);
  else
    for (const auto& list : mesh_contacts_) add(list);
  return out;
}

}  // namespace bedtwin::dem
