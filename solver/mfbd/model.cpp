#include "solver/mfbd/model.h"

#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/MatOp/SymShiftInvert.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string>

namespace bedtwin::mfbd {

Assembled assemble(const HexMesh& mesh, const std::vector<Elastic>& materials, Hex8Formulation f) {
  const int n = 3 * static_cast<int>(mesh.nodes.size());
  std::vector<Eigen::Triplet<double>> tk, tm;
  tk.reserve(mesh.elements.size() * 576);
  tm.reserve(mesh.elements.size() * 576);
  for (int e = 0; e < static_cast<int>(mesh.elements.size()); ++e) {
    const int mat = mesh.element_material.empty() ? 0 : mesh.element_material[e];
    if (mat < 0 || mat >= static_cast<int>(materials.size()))
      throw std::invalid_argument("element " + std::to_string(e) + " has no material " + std::to_string(mat));
    const ElementNodes x = mesh.element_nodes(e);
    const Mat24 ke = hex8_stiffness(x, materials[mat], f);
    const Mat24 me = hex8_mass(x, materials[mat].density);
    for (int a = 0; a < 8; ++a)
      for (int b = 0; b < 8; ++b)
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) {
            const int r = 3 * mesh.elements[e][a] + i, c = 3 * mesh.elements[e][b] + j;
            tk.emplace_back(r, c, ke(3 * a + i, 3 * b + j));
            if (me(3 * a + i, 3 * b + j) != 0.0) tm.emplace_back(r, c, me(3 * a + i, 3 * b + j));
          }
  }
  Assembled out;
  out.K.resize(n, n);
  out.M.resize(n, n);
  out.K.setFromTriplets(tk.begin(), tk.end());
  out.M.setFromTriplets(tm.begin(), tm.end());
  return out;
}

void add_ground_spring(SpMat& K, int dof, double k) { K.coeffRef(dof, dof) += k; }

std::vector<std::pair<int, double>> bottom_tributary_areas(const HexMesh& mesh, double z0, double tol) {
  std::map<int, double> area;
  for (const auto& el : mesh.elements) {
    // The bottom face of a structured element is nodes 0–3.
    bool on = true;
    for (int i = 0; i < 4; ++i) on = on && std::abs(mesh.nodes[el[i]].z() - z0) <= tol;
    if (!on) continue;
    const Vec3 &a = mesh.nodes[el[0]], &b = mesh.nodes[el[1]], &c = mesh.nodes[el[2]], &d = mesh.nodes[el[3]];
    const double A = 0.5 * std::abs((c - a).x() * (d - b).y() - (c - a).y() * (d - b).x());
    for (int i = 0; i < 4; ++i) area[el[i]] += 0.25 * A;
  }
  return {area.begin(), area.end()};
}

Vec Modes::frequency_hz() const {
  Vec f(omega2.size());
  for (int k = 0; k < omega2.size(); ++k) f(k) = std::sqrt(std::max(0.0, omega2(k))) / (2 * M_PI);
  return f;
}

Modes lowest_modes(const SpMat& K, const SpMat& M, int count, double shift) {
  using Op = Spectra::SymShiftInvert<double, Eigen::Sparse, Eigen::Sparse>;
  using BOp = Spectra::SparseSymMatProd<double>;
  Op op(K, M);
  BOp bop(M);
  const int n = static_cast<int>(K.rows());
  const int ncv = std::min(n, std::max(2 * count + 1, count + 20));
  Spectra::SymGEigsShiftSolver<Op, BOp, Spectra::GEigsMode::ShiftInvert> eig(op, bop, count, ncv, shift);
  eig.init();
  eig.compute(Spectra::SortRule::LargestMagn, 2000, 1e-12);
  if (eig.info() != Spectra::CompInfo::Successful) throw std::runtime_error("modal analysis did not converge");
  Vec w = eig.eigenvalues();
  Eigen::MatrixXd v = eig.eigenvectors();
  std::vector<int> order(w.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return w(a) < w(b); });
  Modes m;
  m.omega2.resize(w.size());
  m.shapes.resize(n, w.size());
  for (int k = 0; k < w.size(); ++k) {
    m.omega2(k) = w(order[k]);
    Vec phi = v.col(order[k]);
    phi /= std::sqrt(phi.dot(M * phi));
    m.shapes.col(k) = phi;
  }
  return m;
}

AlphaParameters AlphaParameters::hht(double alpha) {
  if (!(alpha >= -1.0 / 3.0 && alpha <= 0.0)) throw std::invalid_argument("HHT alpha must be in [-1/3, 0]");
  return {0.0, -alpha, 0.25 * (1 - alpha) * (1 - alpha), 0.5 - alpha};
}

AlphaParameters AlphaParameters::from_rho_inf(double r) {
  if (!(r >= 0.0 && r <= 1.0)) throw std::invalid_argument("generalized-alpha needs 0 <= rho_inf <= 1");
  const double am = (2 * r - 1) / (r + 1), af = r / (r + 1);
  return {am, af, 0.25 * (1 - am + af) * (1 - am + af), 0.5 - am + af};
}

namespace {
SpMat restrict_matrix(const SpMat& A, const std::vector<int>& free, int n_full) {
  std::vector<int> map(n_full, -1);
  for (int k = 0; k < static_cast<int>(free.size()); ++k) map[free[k]] = k;
  std::vector<Eigen::Triplet<double>> t;
  for (int c = 0; c < A.outerSize(); ++c)
    for (SpMat::InnerIterator it(A, c); it; ++it)
      if (map[it.row()] >= 0 && map[it.col()] >= 0) t.emplace_back(map[it.row()], map[it.col()], it.value());
  SpMat R(static_cast<int>(free.size()), static_cast<int>(free.size()));
  R.setFromTriplets(t.begin(), t.end());
  return R;
}
}  // namespace

LinearDynamics::LinearDynamics(const SpMat& M, const SpMat& C, const SpMat& K, std::vector<char> fixed, double dt,
                               AlphaParameters p)
    : n_full_(static_cast<int>(K.rows())), dt_(dt), p_(p) {
  if (!(dt > 0)) throw std::invalid_argument("time step must be > 0");
  if (fixed.empty()) fixed.assign(n_full_, 0);
  if (static_cast<int>(fixed.size()) != n_full_) throw std::invalid_argument("fixed-DOF list has the wrong size");
  for (int i = 0; i < n_full_; ++i)
    if (!fixed[i]) free_.push_back(i);
  M_ = restrict_matrix(M, free_, n_full_);
  C_ = C.size() ? restrict_matrix(C, free_, n_full_) : SpMat(M_.rows(), M_.cols());
  K_ = restrict_matrix(K, free_, n_full_);
  const double af = p_.alpha_f;
  S_ = (1 - p_.alpha_m) * M_ + ((1 - af) * p_.gamma * dt_) * C_ + ((1 - af) * p_.beta * dt_ * dt_) * K_;
  solver_.compute(S_);
  if (solver_.info() != Eigen::Success) throw std::runtime_error("cannot factorise the effective matrix");
  const int nf = static_cast<int>(free_.size());
  uf_ = vf_ = af_ = Ff_ = Vec::Zero(nf);
  u_ = v_ = a_ = F_ = Vec::Zero(n_full_);
}

Vec LinearDynamics::restrict(const Vec& full) const {
  Vec r(static_cast<int>(free_.size()));
  for (int k = 0; k < static_cast<int>(free_.size()); ++k) r(k) = full(free_[k]);
  return r;
}

Vec LinearDynamics::expand(const Vec& f) const {
  Vec r = Vec::Zero(n_full_);
  for (int k = 0; k < static_cast<int>(free_.size()); ++k) r(free_[k]) = f(k);
  return r;
}

void LinearDynamics::set_state(const Vec& u0, const Vec& v0, const Vec& F0) {
  uf_ = restrict(u0);
  vf_ = restrict(v0);
  Ff_ = restrict(F0);
  Eigen::SimplicialLDLT<SpMat> m(M_);
  if (m.info() != Eigen::Success) throw std::runtime_error("the mass matrix is singular on the free DOFs");
  af_ = m.solve(Ff_ - C_ * vf_ - K_ * uf_);
  u_ = expand(uf_);
  v_ = expand(vf_);
  a_ = expand(af_);
  F_ = expand(Ff_);
  t_ = 0.0;
}

void LinearDynamics::set_raw_state(const Vec& u, const Vec& v, const Vec& a, const Vec& F, double t) {
  uf_ = restrict(u);
  vf_ = restrict(v);
  af_ = restrict(a);
  Ff_ = restrict(F);
  u_ = expand(uf_);
  v_ = expand(vf_);
  a_ = expand(af_);
  F_ = expand(Ff_);
  t_ = t;
}

void LinearDynamics::step(const Vec& F_next) {
  const double am = p_.alpha_m, af = p_.alpha_f, b = p_.beta, g = p_.gamma, h = dt_;
  const Vec Fn = restrict(F_next);
  const Vec rhs = ((1 - af) * Fn + af * Ff_) - am * (M_ * af_) -
                  C_ * ((1 - af) * (vf_ + (1 - g) * h * af_) + af * vf_) -
                  K_ * ((1 - af) * (uf_ + h * vf_ + (0.5 - b) * h * h * af_) + af * uf_);
  iterations_ = 0;
  advance(F_next, Fn, solver_.solve(rhs));
}

void LinearDynamics::step(const Vec& F_next, const Vec& dk) {
  const double am = p_.alpha_m, af = p_.alpha_f, b = p_.beta, g = p_.gamma, h = dt_;
  const Vec Fn = restrict(F_next);
  const Vec d = restrict(dk);
  const Vec u_alpha = (1 - af) * (uf_ + h * vf_ + (0.5 - b) * h * h * af_) + af * uf_;
  const Vec rhs = ((1 - af) * Fn + af * Ff_) - am * (M_ * af_) -
                  C_ * ((1 - af) * (vf_ + (1 - g) * h * af_) + af * vf_) - K_ * u_alpha - d.cwiseProduct(u_alpha);
  const Vec ds = ((1 - af) * b * h * h) * d;  // the change of the effective matrix's diagonal
  auto apply = [&](const Vec& x) { return Vec(S_ * x + ds.cwiseProduct(x)); };
  // Preconditioned conjugate gradients from the factorised matrix's answer.
  Vec x = solver_.solve(rhs);
  Vec r = rhs - apply(x);
  const double goal = 1e-9 * rhs.norm();
  iterations_ = 0;
  if (r.norm() > goal) {
    Vec z = solver_.solve(r), p = z;
    double rz = r.dot(z);
    for (;;) {
      if (++iterations_ > 200)
        throw std::runtime_error("conjugate gradients with a stiffness change: no convergence in 200 iterations");
      const Vec q = apply(p);
      const double pq = p.dot(q);
      if (!(pq > 0.0) || !std::isfinite(rz))
        throw std::runtime_error("conjugate gradients with a stiffness change: the changed matrix is not positive definite");
      const double alpha = rz / pq;
      x += alpha * p;
      r -= alpha * q;
      if (r.norm() <= goal) break;
      z = solver_.solve(r);
      const double rz_next = r.dot(z);
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
  }
  advance(F_next, Fn, x);
}

void LinearDynamics::advance(const Vec& F_next, const Vec& Fn, const Vec& a1) {
  const double b = p_.beta, g = p_.gamma, h = dt_;
  uf_ += h * vf_ + h * h * ((0.5 - b) * af_ + b * a1);
  vf_ += h * ((1 - g) * af_ + g * a1);
  af_ = a1;
  Ff_ = Fn;
  t_ += h;
  u_ = expand(uf_);
  v_ = expand(vf_);
  a_ = expand(af_);
  F_ = F_next;
}

void LinearDynamics::shift_last_load(const Vec& delta) {
  F_ += delta;
  Ff_ += restrict(delta);
}

double LinearDynamics::kinetic_energy() const { return 0.5 * vf_.dot(M_ * vf_); }
double LinearDynamics::strain_energy() const { return 0.5 * uf_.dot(K_ * uf_); }

Vec solve_static(const SpMat& K, const Vec& F, const std::vector<char>& fixed, const Vec& prescribed) {
  const int n = static_cast<int>(K.rows());
  Vec up = prescribed.size() ? prescribed : Vec::Zero(n);
  std::vector<int> free;
  for (int i = 0; i < n; ++i)
    if (!fixed[i]) free.push_back(i);
  for (int i = 0; i < n; ++i)
    if (!fixed[i]) up(i) = 0.0;
  const Vec rhs_full = F - K * up;  // the prescribed values moved to the right-hand side
  SpMat Kf = restrict_matrix(K, free, n);
  Vec rhs(static_cast<int>(free.size()));
  for (int k = 0; k < static_cast<int>(free.size()); ++k) rhs(k) = rhs_full(free[k]);
  Eigen::SimplicialLDLT<SpMat> ldlt(Kf);
  if (ldlt.info() != Eigen::Success) throw std::runtime_error("the stiffness matrix is singular: the body is not held");
  const Vec x = ldlt.solve(rhs);
  Vec u = up;
  for (int k = 0; k < static_cast<int>(free.size()); ++k) u(free[k]) = x(k);
  return u;
}

SpMat rayleigh(const SpMat& M, const SpMat& K, double alpha, double beta) { return alpha * M + beta * K; }

std::pair<double, double> rayleigh_coefficients(double zeta, double f1, double f2) {
  if (!(f1 > 0 && f2 > f1)) throw std::invalid_argument("Rayleigh damping needs 0 < f1 < f2");
  const double w1 = 2 * M_PI * f1, w2 = 2 * M_PI * f2;
  // ζ(ω) = α/(2ω) + βω/2, equal to ζ at ω1 and ω2.
  return {2 * zeta * w1 * w2 / (w1 + w2), 2 * zeta / (w1 + w2)};
}

}  // namespace bedtwin::mfbd
