#include "solver/coupling/coupled.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "solver/mfbd/state_json.h"

namespace bedtwin::coupling {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

CoupledBody::CoupledBody(dem::DemSystem& dem, HexMesh mesh, const std::vector<mfbd::Elastic>& materials,
                         std::vector<char> fixed, const std::function<bool(const mfbd::Vec3&, const mfbd::Vec3&)>& keep,
                         CouplingOptions o)
    : dem_(dem), mesh_(std::move(mesh)), asm_(mfbd::assemble(mesh_, materials)), fixed_(std::move(fixed)), o_(o),
      surface_(extract_surface(mesh_, keep)) {
  if (o_.substeps < 1) throw std::invalid_argument("coupling needs at least one DEM step per MFBD step");
  if (o_.modes < 0) throw std::invalid_argument("a modal body needs at least one mode");
  if (o_.modes > 0 && !(o_.implicit_interface && o_.direct_interface))
    throw std::invalid_argument("a modal body needs the implicit interface, solved directly");
  const int n = static_cast<int>(asm_.K.rows());
  if (fixed_.empty()) fixed_.assign(n, 0);
  Vec g = Vec::Zero(n);
  for (int i = 0; i < n; i += 3) g.segment<3>(i) = o_.gravity;
  f_gravity_ = asm_.M * g;  // consistent nodal gravity loads
  f_dem_ = Vec::Zero(n);
  zero_ = Vec::Zero(n);
  mesh_id_ = dem_.add_mesh(surface_.mesh, o_.dem_material);
}

void CoupledBody::start() {
  const int n = static_cast<int>(asm_.K.rows());
  C_ = mfbd::rayleigh(asm_.M, asm_.K, o_.rayleigh_alpha, o_.rayleigh_beta);
  if (extra_c_.rows() > 0) C_ += extra_c_;
  kc_used_ = Vec::Zero(n);
  kc_last_ = Vec::Zero(n);
  kc_sum_ = Vec::Zero(n);
  cc_sum_ = Vec::Zero(n);
  vel_ = Vec::Zero(n);
  const Vec F0 = f_gravity_ + (load_ ? load_(0.0) : Vec::Zero(n));
  const double h = dem_.settings().dt * o_.substeps;
  if (o_.modes > 0) {
    modal_ = std::make_unique<mfbd::ModalDynamics>(asm_.M, C_, asm_.K, fixed_, h, o_.modes, o_.integrator, o_.modal_residual_tau);
    modal_->set_state(Vec::Zero(n), Vec::Zero(n), F0);
    return;
  }
  fe_ = std::make_unique<mfbd::LinearDynamics>(asm_.M, C_, asm_.K, fixed_, h, o_.integrator);
  fe_->set_state(Vec::Zero(n), Vec::Zero(n), F0);
}

std::unique_ptr<mfbd::LinearDynamics> CoupledBody::dynamics(const Vec& kc) const {
  mfbd::SpMat K = asm_.K;
  for (int i = 0; i < kc.size(); ++i)
    if (kc(i) != 0.0) K.coeffRef(i, i) += kc(i);
  return std::make_unique<mfbd::LinearDynamics>(asm_.M, C_, K, fixed_, dem_.settings().dt * o_.substeps, o_.integrator);
}

void CoupledBody::factorise(const Vec& kc) {
  // The same state, a new effective matrix with the interface stiffness on its diagonal.
  auto next = dynamics(kc);
  next->set_raw_state(fe_->u(), fe_->v(), fe_->a(), fe_->last_load(), fe_->time());
  fe_ = std::move(next);
  kc_used_ = kc;
  ++refactorisations_;
}

namespace {
nlohmann::json vec_json(const Vec& v) { return mfbd::vector_to_json(v); }
Vec json_vec(const nlohmann::json& j, Eigen::Index n, const char* what) { return mfbd::vector_from_json(j, what, n, "coupled state"); }
}  // namespace

nlohmann::json CoupledBody::state() const {
  if (!fe_ && !modal_) return {{"started", false}};
  nlohmann::json st = {{"started", true},       {"u", vec_json(u())},        {"v", vec_json(v())},
          {"a", vec_json(a())}, {"F", vec_json(fe_ ? fe_->last_load() : modal_->last_load())}, {"t", time()},
          {"f_dem", vec_json(f_dem_)}, {"kc_sum", vec_json(kc_sum_)},   {"kc_used", vec_json(kc_used_)},
          {"cc_sum", vec_json(cc_sum_)}, {"kc_last", vec_json(kc_last_)}, {"mesh_velocity", vec_json(vel_)},
          {"w_dem", w_dem_},         {"w_fe", w_fe_},                   {"refactorisations", refactorisations_}, {"solver_iterations", iterations_},
          {"last_iterations", last_iterations_}, {"direct_steps", direct_steps_}, {"direct_dofs", direct_dofs_},
          {"direct_dofs_max", direct_dofs_max_}, {"direct_fallbacks", direct_fallbacks_}};
  if (modal_) st["modal"] = modal_->state();
  return st;
}

void CoupledBody::restore(const nlohmann::json& st) {
  if (!st.at("started").get<bool>()) return;
  const Eigen::Index n = asm_.K.rows();
  if (st.contains("modal") != (o_.modes > 0))
    throw std::runtime_error(o_.modes > 0 ? "coupled state: saved by the full body, to be continued by a modal one (coupling.modes)"
                                          : "coupled state: saved by a modal body, to be continued by the full one (coupling.modes)");
  start();
  kc_used_ = json_vec(st, n, "kc_used");
  kc_sum_ = json_vec(st, n, "kc_sum");
  f_dem_ = json_vec(st, n, "f_dem");
  // States saved before the dashpots were part of the interface have none (zero), and their
  // last step used the factorised stiffness.
  kc_last_ = st.contains("kc_last") ? json_vec(st, n, "kc_last") : kc_used_;
  for (auto [v, key] : {std::pair{&cc_sum_, "cc_sum"}, {&vel_, "mesh_velocity"}})
    if (st.contains(key)) *v = json_vec(st, n, key);
  // The direct way solves on the first factorisation whatever a saved iterative run had
  // factorised (its steps do not depend on it).
  if (o_.implicit_interface && o_.direct_interface) kc_used_.setZero();
  if (modal_) {
    modal_->restore(st.at("modal"));
  } else {
    if (kc_used_.cwiseAbs().maxCoeff() > 0) fe_ = dynamics(kc_used_);
    fe_->set_raw_state(json_vec(st, n, "u"), json_vec(st, n, "v"), json_vec(st, n, "a"), json_vec(st, n, "F"), st.at("t").get<double>());
  }
  w_dem_ = st.at("w_dem");
  w_fe_ = st.at("w_fe");
  refactorisations_ = st.at("refactorisations");
  iterations_ = st.value("solver_iterations", std::int64_t{0});
  last_iterations_ = st.value("last_iterations", 0);
  direct_steps_ = st.value("direct_steps", std::int64_t{0});
  direct_dofs_ = st.value("direct_dofs", std::int64_t{0});
  direct_dofs_max_ = st.value("direct_dofs_max", 0);
  direct_fallbacks_ = st.value("direct_fallbacks", std::int64_t{0});
}

const Vec& CoupledBody::u() const { return fe_ ? fe_->u() : modal_ ? modal_->u() : zero_; }
const Vec& CoupledBody::v() const { return fe_ ? fe_->v() : modal_ ? modal_->v() : zero_; }
const Vec& CoupledBody::a() const { return fe_ ? fe_->a() : modal_ ? modal_->a() : zero_; }

double CoupledBody::mass() const {
  Vec ones = Vec::Zero(asm_.M.rows());
  for (int i = 2; i < ones.size(); i += 3) ones(i) = 1.0;
  return ones.dot(asm_.M * ones);
}

dem::Vec3 CoupledBody::dem_resultant() const {
  dem::Vec3 r = dem::Vec3::Zero();
  for (int i = 0; i < f_dem_.size(); i += 3) r += f_dem_.segment<3>(i);
  return r;
}

void CoupledBody::advance_fe() {
  if (!fe_ && !modal_) start();
  const int n = static_cast<int>(asm_.K.rows());
  auto t0 = Clock::now();
  // The interface's tangent of the last sub-cycle: stiffness K_c and dashpots C_c, in the
  // matrix as K_c + C_c/Δt. The direct way adds it to the first factorisation exactly; the
  // iterative way keeps the factorised one while it is within the tolerance and solves with the
  // exact one by conjugate gradients on it.
  const double per_step = 1.0 / o_.substeps, per_dt = 1.0 / (dem_.settings().dt * o_.substeps);
  kc_.setZero(n);
  cc_.setZero(n);
  if (o_.implicit_interface) {
    kc_.noalias() = per_step * kc_sum_;  // (this is every step's fixed cost: vectorised)
    if (o_.implicit_damping) {
      cc_.noalias() = per_step * cc_sum_;
      kc_.noalias() += per_dt * cc_;
    }
  }
  const bool moved = (kc_.array() != kc_last_.array()).any();
  const Vec& kc = kc_;
  const Vec& cc = cc_;
  // The direct way keeps the first factorisation (without the interface); the iterative way
  // refactorises by its two settings.
  const bool direct = o_.implicit_interface && o_.direct_interface;
  if (o_.implicit_interface && !direct && !modal_) {
    const double ref = std::max(kc.norm(), kc_used_.norm());
    if (ref > 0 && (last_iterations_ > o_.refactor_iterations || (kc - kc_used_).norm() > o_.refactor_tolerance * ref))
      factorise(kc);
  }
  // 1. MFBD first, under its loads and the DEM forces of the last sub-cycle, predicted over the
  //    step as F̄ − K_c Δu − C_c (Δu/Δt − v_n) = F̄ + C_c v_n − (K_c + C_c/Δt) Δu; the last term's
  //    u_{n+1} part is in the matrix. The stored load at t_n carries the last step's K_c u_{n−1}:
  //    shifted by the change of K_c, it stays the force predicted for t_n.
  u0_ = u();
  const Vec& u0 = u0_;
  if (moved) {
    if (modal_) modal_->shift_last_load((kc - kc_last_).cwiseProduct(u0));
    else fe_->shift_last_load((kc - kc_last_).cwiseProduct(u0));
  }
  kc_last_ = kc;
  const double h = modal_ ? modal_->dt() : fe_->dt(), t1 = time() + h;
  f_interface_.resize(n);
  F_.resize(n);
  f_interface_.noalias() = f_dem_ + cc.cwiseProduct(vel_);
  const Vec& f_interface = f_interface_;
  const Vec& F = F_;
  last_iterations_ = 0;
  if (modal_) {
    // The load split for the static correction: spread (gravity, the plates), local (the interface).
    local_.resize(n);
    local_.noalias() = f_interface_ + kc.cwiseProduct(u0);
    F_ = f_gravity_;
    if (load_) F_ += load_(t1);
    if (!modal_->step(F_, local_, kc))
      throw std::runtime_error(
          "the modal body could not take this step: a negative or non-finite interface tangent, more loaded DOFs than its "
          "column cache holds, or a failed capacitance solve");
    if (modal_->last_dofs() > 0) {  // counted as the full body counts its direct steps: those with a tangent
      ++direct_steps_;
      direct_dofs_ += modal_->last_dofs();
      direct_dofs_max_ = std::max(direct_dofs_max_, modal_->last_dofs());
    }
  } else {
    F_.noalias() = f_gravity_ + f_interface_ + kc.cwiseProduct(u0);
    if (load_) F_ += load_(t1);
    if (kc == kc_used_)
      fe_->step(F);
    else if (direct) {
      if (fe_->step_direct(F, kc)) {
        ++direct_steps_;
        direct_dofs_ += fe_->last_direct_dofs();
        direct_dofs_max_ = std::max(direct_dofs_max_, fe_->last_direct_dofs());
      } else {
        // The capacitance could not take this tangent: this step alone on a factorisation with
        // it, the first one kept for the next.
        auto exact = dynamics(kc);
        exact->set_raw_state(fe_->u(), fe_->v(), fe_->a(), fe_->last_load(), fe_->time());
        exact->step(F);
        fe_->set_raw_state(exact->u(), exact->v(), exact->a(), exact->last_load(), exact->time());
        ++direct_fallbacks_;
      }
    } else {
      try {
        fe_->step(F, kc - kc_used_);
        last_iterations_ = fe_->last_iterations();
        iterations_ += last_iterations_;
      } catch (const std::runtime_error&) {
        // The factorised matrix is too far from the current one to precondition it: factorise
        // the current one (the stored load is already shifted to it) and take the plain step.
        factorise(kc);
        fe_->step(F);
      }
    }
  }
  du_ = u() - u0;
  const Vec& du = du_;
  // The interface force the MFBD side felt, and the mesh velocity of the DEM sub-cycles.
  w_fe_ += (f_interface - kc.cwiseProduct(du)).dot(du);
  vel_ = du / h;
  wall_fe_ += since(t0);
  // The DEM sub-cycles with the mesh moving linearly from u0 to u1.
  sum_.setZero(n);
  kc_sum_.setZero(n);
  cc_sum_.setZero(n);
}

void CoupledBody::place_mesh(int k) {
  const auto t0 = Clock::now();
  const double s = static_cast<double>(k) / o_.substeps;
  uk_ = u0_ + s * du_;
  surface_state(mesh_, surface_, uk_, vel_, x_, xv_);
  dem_.set_mesh_vertices(mesh_id_, x_, xv_);
  wall_transfer_ += since(t0);
}

void CoupledBody::collect_loads() {
  const auto t0 = Clock::now();
  const int n = static_cast<int>(asm_.K.rows());
  auto loads = dem_.mesh_loads(mesh_id_);
  if (!o_.implicit_damping)
    for (auto& l : loads) l.tangent_stiffness = 0.0;
  fk_.setZero(n);
  Vec none, none2;
  transfer(mesh_, surface_, uk_, loads, fk_, o_.implicit_interface ? kc_sum_ : none,
           o_.implicit_interface && o_.implicit_damping ? cc_sum_ : none2, transfer_scratch_);
  // DEM-side work: contact forces times the velocity of the material point under them
  // (Σ F·Σ N_i v_i = Σ (N_i F)·v_i, so the nodal forces give it exactly).
  w_dem_ += fk_.dot(vel_) * dem_.settings().dt;
  sum_ += fk_;
  wall_transfer_ += since(t0);
}

void CoupledBody::finish_step() { f_dem_ = sum_ / o_.substeps; }

void CoupledBody::step() { step_bodies({this}); }

void step_bodies(const std::vector<CoupledBody*>& bodies) {
  if (bodies.empty()) return;
  CoupledBody& first = *bodies.front();
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const CoupledBody* b = bodies[i];
    if (&b->dem_ != &first.dem_ || b->o_.substeps != first.o_.substeps)
      throw std::invalid_argument("bodies stepped together need one DEM system and one number of DEM steps per MFBD step");
    if (std::find(bodies.begin(), bodies.begin() + static_cast<std::ptrdiff_t>(i), b) != bodies.begin() + static_cast<std::ptrdiff_t>(i))
      throw std::invalid_argument("a body is listed twice among the bodies stepped together");
  }
  for (CoupledBody* b : bodies) b->advance_fe();
  for (int k = 1; k <= first.o_.substeps; ++k) {
    for (CoupledBody* b : bodies) b->place_mesh(k);
    const auto t0 = Clock::now();
    first.dem_.step();
    first.wall_dem_ += since(t0);
    for (CoupledBody* b : bodies) b->collect_loads();
  }
  for (CoupledBody* b : bodies) b->finish_step();
}

}  // namespace bedtwin::coupling
