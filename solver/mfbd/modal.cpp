#include "solver/mfbd/modal.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "solver/mfbd/state_json.h"

namespace bedtwin::mfbd {

namespace {
nlohmann::json to_json(const Vec& v) { return vector_to_json(v); }
Vec from_json(const nlohmann::json& j, const char* key, Eigen::Index n) { return vector_from_json(j, key, n, "modal state"); }
}  // namespace

ModalDynamics::ModalDynamics(const SpMat& M, const SpMat& C, const SpMat& K, std::vector<char> fixed, double dt, int modes,
                             AlphaParameters p, double residual_tau)
    : n_full_(static_cast<int>(K.rows())), dt_(dt), p_(p) {
  if (!(dt > 0)) throw std::invalid_argument("time step must be > 0");
  if (!(residual_tau >= 0.0) || !std::isfinite(residual_tau)) throw std::invalid_argument("the residual's time constant must be >= 0");
  keep_ = residual_tau / (residual_tau + dt);
  if (fixed.empty()) fixed.assign(static_cast<std::size_t>(n_full_), 0);
  if (static_cast<int>(fixed.size()) != n_full_) throw std::invalid_argument("fixed-DOF list has the wrong size");
  slot_.assign(static_cast<std::size_t>(n_full_), -1);
  for (int i = 0; i < n_full_; ++i)
    if (!fixed[static_cast<std::size_t>(i)]) {
      slot_[static_cast<std::size_t>(i)] = static_cast<int>(free_.size());
      free_.push_back(i);
    }
  const int nf = static_cast<int>(free_.size());
  if (modes < 1 || modes > nf)
    throw std::invalid_argument("a modal body needs between 1 and " + std::to_string(nf) + " modes (its free DOFs), not " +
                                std::to_string(modes));
  Mf_ = restrict_matrix(M, free_, n_full_);
  const SpMat Cf = C.size() ? restrict_matrix(C, free_, n_full_) : SpMat(nf, nf);
  Kf_ = restrict_matrix(K, free_, n_full_);
  const SpMat& Kf = Kf_;
  // One mode more than kept: the first mode left out must carry strain energy (a rigid motion
  // left out has no static answer).
  const int count = std::min(modes + 1, nf);
  double next = std::numeric_limits<double>::infinity();  // ω² of the first mode left out
  if (nf <= 600 || 2 * modes >= nf) {  // small: every mode at once
    const Eigen::MatrixXd Kd(Kf), Md(Mf_);
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kd, Md);
    if (es.info() != Eigen::Success) throw std::runtime_error("modal analysis of the body failed");
    lambda_ = es.eigenvalues().head(modes);
    phi_ = es.eigenvectors().leftCols(modes);  // mass-normalised
    if (count > modes) next = es.eigenvalues()(modes);
  } else {
    const Modes md = lowest_modes(Kf, Mf_, count, -std::pow(2 * M_PI * 1.0, 2));
    lambda_ = md.omega2.head(modes);
    phi_ = md.shapes.leftCols(modes);
    next = md.omega2(modes);
  }
  // Below 0.16 Hz (ω² < 1) a mode is taken for a rigid motion.
  if (next < 1.0)
    throw std::invalid_argument("the first mode left out of a modal body is a rigid-body motion (" + std::to_string(modes) +
                                " modes kept): keep every rigid mode of the body, or hold it");
  sigma_ = std::max(1e-4 * lambda_.maxCoeff(), 1.0);
  shifted_.compute(Kf + sigma_ * Mf_);
  if (shifted_.info() != Eigen::Success) throw std::runtime_error("cannot factorise the shifted stiffness of the modal body");
  phi_rows_ = phi_.transpose();
  Mphi_.resize(nf, modes);
  Cq_.resize(modes, modes);
  for (int j = 0; j < modes; ++j) {
    Mphi_.col(j) = Mf_ * phi_.col(j);
    Cq_.col(j) = phi_rows_ * (Cf * phi_.col(j));
  }
  // The modal effective matrix (1−αm) I + (1−αf) γ h C_q + (1−αf) β h² Λ, inverted once.
  const double af = p_.alpha_f, h = dt_;
  Eigen::MatrixXd S = ((1 - af) * p_.gamma * h) * Cq_;
  for (int j = 0; j < modes; ++j) S(j, j) += (1 - p_.alpha_m) + (1 - af) * p_.beta * h * h * lambda_(j);
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) throw std::runtime_error("the modal effective matrix is not positive definite");
  Sinv_ = llt.solve(Eigen::MatrixXd::Identity(modes, modes));
  q_ = qd_ = qdd_ = phiF_ = Vec::Zero(modes);
  r_ = r_before_ = Vec::Zero(nf);
  u_ = v_ = a_ = F_ = Vec::Zero(n_full_);
  column_of_.assign(static_cast<std::size_t>(nf), -1);
}

double ModalDynamics::highest_mode_hz() const { return std::sqrt(std::max(0.0, lambda_.maxCoeff())) / (2 * M_PI); }

Vec ModalDynamics::residual(const Vec& load) const {
  // ψ = (I − MΦΦᵀ) load has no part on the kept modes; x = K⁻¹ψ on the modes left out, from
  // (K + σM) x = ψ + σ M x.
  const Vec psi = load - Mphi_ * (phi_rows_ * load);
  auto clean = [&](Vec x) {
    x -= phi_ * (Mphi_.transpose() * x);
    return x;
  };
  // Each pass contracts the error by σ/(ω_{m+1}² + σ) (≤ 10⁻⁴ unless σ is at its floor of 1):
  // done when the change is 1e-12 of the answer (the error left is that times the contraction), or
  // when it stops falling, at rounding (a load the kept modes carry whole, as gravity on a guided
  // sleeper, leaves only rounding). The answer solves K x = ψ; a stall that does not (a rigid
  // motion among the modes left out) is an error.
  Vec x = clean(shifted_.solve(psi));
  double last = std::numeric_limits<double>::infinity();
  for (int it = 0; it < 40; ++it) {
    const Vec next = clean(shifted_.solve(Vec(psi + sigma_ * (Mf_ * x))));
    const double change = (next - x).norm(), size = next.norm();
    x = next;
    if (change <= 1e-12 * size) return x;
    if (change >= 0.5 * last) {
      if ((Kf_ * x - psi).norm() <= 1e-9 * load.norm()) return x;
      break;
    }
    last = change;
  }
  throw std::runtime_error("the static correction of the modal body did not converge (a rigid motion among the modes left out?)");
}

const Vec& ModalDynamics::column(int k) {
  int& c = column_of_[static_cast<std::size_t>(k)];
  if (c < 0) {
    Vec e = Vec::Zero(static_cast<Eigen::Index>(free_.size()));
    e(k) = 1.0;
    c = static_cast<int>(columns_.size());
    columns_.push_back(residual(e));
  }
  return columns_[static_cast<std::size_t>(c)];
}

void ModalDynamics::add_spread_shape(const Vec& x) {
  Vec e = x;
  for (int pass = 0; pass < 2; ++pass)  // Gram–Schmidt, twice
    for (const Vec& b : spread_basis_) e -= b.dot(e) * b;
  e /= e.norm();
  spread_basis_.push_back(e);
  spread_answer_.push_back(residual(e));
  spread_modal_.push_back(phi_rows_ * e);
}

void ModalDynamics::expand_state() {
  const Vec uf = phi_ * q_ + r_;
  for (std::size_t k = 0; k < free_.size(); ++k) u_(free_[k]) = uf(static_cast<Eigen::Index>(k));
  v_made_ = a_made_ = false;
}

const Vec& ModalDynamics::v() const {
  if (!v_made_) {
    const Vec vf = phi_ * qd_ + (r_ - r_before_) / dt_;
    for (std::size_t k = 0; k < free_.size(); ++k) v_(free_[k]) = vf(static_cast<Eigen::Index>(k));
    v_made_ = true;
  }
  return v_;
}

const Vec& ModalDynamics::a() const {
  if (!a_made_) {
    const Vec af = phi_ * qdd_;
    for (std::size_t k = 0; k < free_.size(); ++k) a_(free_[k]) = af(static_cast<Eigen::Index>(k));
    a_made_ = true;
  }
  return a_;
}

void ModalDynamics::set_state(const Vec& u0, const Vec& v0, const Vec& F0) {
  Vec uf(static_cast<Eigen::Index>(free_.size())), vf(uf.size()), Ff(uf.size());
  for (std::size_t k = 0; k < free_.size(); ++k) {
    uf(static_cast<Eigen::Index>(k)) = u0(free_[k]);
    vf(static_cast<Eigen::Index>(k)) = v0(free_[k]);
    Ff(static_cast<Eigen::Index>(k)) = F0(free_[k]);
  }
  q_ = Mphi_.transpose() * uf;
  qd_ = Mphi_.transpose() * vf;
  phiF_ = phi_rows_ * Ff;
  qdd_ = phiF_ - Cq_ * qd_ - lambda_.cwiseProduct(q_);
  r_ = residual(Ff);
  r_before_ = r_;
  F_ = F0;
  t_ = 0.0;
  expand_state();
}

bool ModalDynamics::step(const Vec& spread, const Vec& local, const Vec& dk) {
  const double af = p_.alpha_f, am = p_.alpha_m, b = p_.beta, g = p_.gamma, h = dt_;
  const int nf = static_cast<int>(free_.size());
  // The DOFs of the interface change (A) and of the local load (L ⊇ A), in order.
  std::vector<int> A, L;
  Vec d(nf), s(nf), l(nf);
  for (int k = 0; k < nf; ++k) {
    const int i = free_[static_cast<std::size_t>(k)];
    d(k) = dk.size() ? dk(i) : 0.0;
    s(k) = spread(i);
    l(k) = local.size() ? local(i) : 0.0;
    if (d(k) < 0.0 || !std::isfinite(d(k))) return false;
    if (d(k) > 0.0) A.push_back(k);
    if (d(k) > 0.0 || l(k) != 0.0) L.push_back(k);
  }
  const int m = modes(), na = static_cast<int>(A.size());
  const std::size_t column_bytes = sizeof(double) * static_cast<std::size_t>(nf);
  if (L.size() * column_bytes > kColumnCacheBytes) return false;
  // The spread load as a combination of the shapes met so far (a new shape joins the basis).
  const double s_norm = s.norm();
  auto split = [&](Vec& c) {
    c.resize(static_cast<Eigen::Index>(spread_basis_.size()));
    Vec e = s;
    for (std::size_t i = 0; i < spread_basis_.size(); ++i) {
      c(static_cast<Eigen::Index>(i)) = spread_basis_[i].dot(s);
      e -= c(static_cast<Eigen::Index>(i)) * spread_basis_[i];
    }
    return e.norm() <= 1e-12 * s_norm;
  };
  Vec c;
  bool in_basis = split(c);
  if (!in_basis && spread_basis_.size() < static_cast<std::size_t>(kSpreadShapes)) {
    add_spread_shape(s - [&] {
      Vec p = Vec::Zero(nf);
      for (std::size_t i = 0; i < spread_basis_.size(); ++i) p += c(static_cast<Eigen::Index>(i)) * spread_basis_[i];
      return p;
    }());
    in_basis = split(c);
  }
  Vec r1 = Vec::Zero(nf), phiF = Vec::Zero(m);
  if (in_basis) {
    for (std::size_t i = 0; i < spread_basis_.size(); ++i) {
      r1 += c(static_cast<Eigen::Index>(i)) * spread_answer_[i];
      phiF += c(static_cast<Eigen::Index>(i)) * spread_modal_[i];
    }
  } else {
    r1 = residual(s);
    phiF = phi_rows_ * s;
    ++spread_solves_;
  }
  // The columns of G_r for L, all present before any is read (the cache may start over).
  std::size_t fresh = 0;
  for (int k : L) fresh += column_of_[static_cast<std::size_t>(k)] < 0 ? 1 : 0;
  if ((columns_.size() + fresh) * column_bytes > kColumnCacheBytes) {
    columns_.clear();
    column_of_.assign(static_cast<std::size_t>(nf), -1);
  }
  for (int k : L) column(k);
  std::vector<const Vec*> G;
  for (int k : L) G.push_back(&columns_[static_cast<std::size_t>(column_of_[static_cast<std::size_t>(k)])]);
  for (int k : L) phiF += l(k) * phi_rows_.col(k);
  // The modal right-hand side without the step's load, with D u_n in the α-weighted load.
  const Vec qhat = q_ + h * qd_ + ((0.5 - b) * h * h) * qdd_;
  Vec phiDu = Vec::Zero(m);
  for (int k : A) phiDu += (d(k) * u_(free_[static_cast<std::size_t>(k)])) * phi_rows_.col(k);
  const Vec bq = af * (phiF_ - phiDu) - am * qdd_ - Cq_ * Vec((1 - af) * (qd_ + ((1 - g) * h) * qdd_) + af * qd_) -
                 lambda_.cwiseProduct((1 - af) * qhat + af * q_);
  Vec w = Vec::Zero(na);  // D u_A at t + h
  Vec phiP = phiF;        // Φᵀ of the load with the interface's −D u_A
  if (na > 0) {
    // u_A without the change, and the step's flexibility H_AA on A.
    const Vec qdd0 = Sinv_ * Vec(bq + (1 - af) * phiF);
    const Vec q0 = qhat + (b * h * h) * qdd0;
    Eigen::MatrixXd PA(m, na);
    for (int j = 0; j < na; ++j) PA.col(j) = phi_rows_.col(A[static_cast<std::size_t>(j)]);
    // Coefficient-wise products: a blocked matrix product's summation order may depend on the
    // thread count where a translation unit with OpenMP instantiated it; these do not.
    const Eigen::MatrixXd T = Sinv_.lazyProduct(PA);
    std::vector<int> at(static_cast<std::size_t>(na));  // A's entries' places in L
    for (int j = 0, p = 0; j < na; ++j) {
      while (L[static_cast<std::size_t>(p)] != A[static_cast<std::size_t>(j)]) ++p;
      at[static_cast<std::size_t>(j)] = p;
    }
    // The static correction at t + h is keep r_n + (1 − keep) G_r P_{n+1}.
    Vec sd(na), y(na);
    for (int i = 0; i < na; ++i) {
      const int ki = A[static_cast<std::size_t>(i)];
      double static_answer = r1(ki);
      for (std::size_t p = 0; p < L.size(); ++p) static_answer += (*G[p])(ki)*l(L[p]);
      sd(i) = std::sqrt(d(ki));
      y(i) = sd(i) * (PA.col(i).dot(q0) + keep_ * r_(ki) + (1 - keep_) * static_answer);
    }
    Eigen::MatrixXd cap = ((1 - af) * b * h * h) * PA.transpose().lazyProduct(T);
    for (int j = 0; j < na; ++j) {
      const Vec& Gj = *G[static_cast<std::size_t>(at[static_cast<std::size_t>(j)])];
      for (int i = 0; i < na; ++i) cap(i, j) = sd(i) * (cap(i, j) + (1 - keep_) * Gj(A[static_cast<std::size_t>(i)])) * sd(j);
      cap(j, j) += 1.0;
    }
    Vec z;
    if (!solve_capacitance(cap, y, z)) return false;
    w = sd.cwiseProduct(z);
    for (int j = 0; j < na; ++j) phiP -= w(j) * PA.col(j);
  }
  // The step with the interface's force: modal accelerations, the static correction of the
  // whole load, the state. Φᵀ F of the load itself (without D u) is kept for the next step.
  const Vec qdd1 = Sinv_ * Vec(bq + (1 - af) * phiP);
  for (std::size_t p = 0, j = 0; p < L.size(); ++p) {
    double P = l(L[p]);
    if (j < A.size() && A[j] == L[p]) P -= w(static_cast<Eigen::Index>(j++));
    r1 += P * *G[p];
  }
  if (keep_ > 0) r1 = keep_ * r_ + (1 - keep_) * r1;
  qd_ += h * ((1 - g) * qdd_ + g * qdd1);
  q_ = qhat + (b * h * h) * qdd1;
  qdd_ = qdd1;
  r_before_ = std::move(r_);
  r_ = std::move(r1);
  phiF_ = phiF;
  F_ = spread;
  if (local.size()) F_ += local;
  t_ += h;
  expand_state();
  last_dofs_ = na;
  return true;
}

void ModalDynamics::shift_last_load(const Vec& delta) {
  F_ += delta;
  for (std::size_t k = 0; k < free_.size(); ++k)
    if (delta(free_[k]) != 0.0) phiF_ += delta(free_[k]) * phi_rows_.col(static_cast<Eigen::Index>(k));
}

nlohmann::json ModalDynamics::state() const {
  nlohmann::json basis = nlohmann::json::array();
  for (const Vec& e : spread_basis_) basis.push_back(to_json(e));
  return {{"modes", modes()},  {"q", to_json(q_)},   {"qd", to_json(qd_)},         {"qdd", to_json(qdd_)},
          {"r", to_json(r_)},   {"r_before", to_json(r_before_)},   {"phi_F", to_json(phiF_)},    {"F", to_json(F_)},
          {"t", t_},            {"spread_basis", basis}, {"spread_solves", spread_solves_}};
}

void ModalDynamics::restore(const nlohmann::json& s) {
  const int m = modes();
  const auto nf = static_cast<Eigen::Index>(free_.size());
  if (s.at("modes").get<int>() != m)
    throw std::runtime_error("modal state: saved with " + std::to_string(s.at("modes").get<int>()) + " modes, the body has " +
                             std::to_string(m));
  q_ = from_json(s, "q", m);
  qd_ = from_json(s, "qd", m);
  qdd_ = from_json(s, "qdd", m);
  phiF_ = from_json(s, "phi_F", m);
  r_ = from_json(s, "r", nf);
  r_before_ = from_json(s, "r_before", nf);
  F_ = from_json(s, "F", n_full_);
  t_ = s.at("t").get<double>();
  spread_solves_ = s.value("spread_solves", 0LL);
  spread_basis_.clear();
  spread_answer_.clear();
  spread_modal_.clear();
  for (const auto& e : s.at("spread_basis")) {
    const auto x = e.get<std::vector<double>>();
    if (static_cast<Eigen::Index>(x.size()) != nf) throw std::runtime_error("modal state: a spread shape of the wrong size");
    spread_basis_.push_back(Eigen::Map<const Vec>(x.data(), nf));
    spread_answer_.push_back(residual(spread_basis_.back()));
    spread_modal_.push_back(phi_rows_ * spread_basis_.back());
  }
  expand_state();
}

}  // namespace bedtwin::mfbd
