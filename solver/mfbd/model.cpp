#include "solver/mfbd/model.h"

#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/MatOp/SymShiftInvert.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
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
  factorise_effective();
  const int nf = static_cast<int>(free_.size());
  // The right-hand side's matrices: with u_α = (1−αf)(u + h v + (½−β)h² a) + αf u and the C term's
  // (1−αf)(v + (1−γ)h a) + αf v, it is F_α − A_u u − A_v v − A_a a, where
  // A_u = K, A_v = C + (1−αf)h K, A_a = αm M + (1−αf)(1−γ)h C + (1−αf)(½−β)h² K.
  {
    using RowMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;
    const double h = dt_, am = p_.alpha_m, b = p_.beta, g = p_.gamma;
    const RowMat parts[3] = {RowMat(K_), RowMat(C_ + ((1 - af) * h) * K_),
                             RowMat(am * M_ + ((1 - af) * (1 - g) * h) * C_ + ((1 - af) * (0.5 - b) * h * h) * K_)};
    rhs_start_.assign(1, 0);
    std::map<int, std::array<double, 3>> row;
    for (int i = 0; i < nf; ++i) {
      row.clear();
      for (int m = 0; m < 3; ++m)
        for (RowMat::InnerIterator it(parts[m], i); it; ++it) row[static_cast<int>(it.col())][static_cast<std::size_t>(m)] = it.value();
      for (const auto& [j, c] : row) {
        rhs_col_.push_back(j);
        rhs_coef_.insert(rhs_coef_.end(), c.begin(), c.end());
      }
      rhs_start_.push_back(static_cast<int>(rhs_col_.size()));
    }
  }
  uf_ = vf_ = af_ = Ff_ = Vec::Zero(nf);
  u_ = v_ = a_ = F_ = Vec::Zero(n_full_);
}

namespace {
// The entries of the strict lower Cholesky factor of a symmetric matrix in its own numbering,
// counted from its elimination tree without computing the factor (row k of L reaches, from each
// entry S(i, k), i < k, up the tree to k; Liu's row-subtree count, as a symbolic LDLᵀ does).
// It reads the upper triangle; the effective matrix's pattern is symmetric (M, C, K and a
// diagonal), so that is the lower triangle Eigen factorises.
long long natural_fill(const SpMat& S) {
  const auto n = static_cast<std::size_t>(S.rows());
  std::vector<int> parent(n, -1), mark(n, -1);
  long long count = 0;
  for (int k = 0; k < static_cast<int>(n); ++k) {
    mark[static_cast<std::size_t>(k)] = k;
    for (SpMat::InnerIterator it(S, k); it; ++it)
      for (auto j = static_cast<int>(it.row()); j < k && mark[static_cast<std::size_t>(j)] != k; j = parent[static_cast<std::size_t>(j)]) {
        if (parent[static_cast<std::size_t>(j)] < 0) parent[static_cast<std::size_t>(j)] = k;
        mark[static_cast<std::size_t>(j)] = k;
        ++count;
      }
  }
  return count;
}
}  // namespace

void LinearDynamics::factorise_effective() {
  Eigen::SimplicialLDLT<SpMat> amd(S_);
  if (amd.info() != Eigen::Success) throw std::runtime_error("cannot factorise the effective matrix");
  const auto amd_fill = amd.matrixL().nestedExpression().nonZeros();
  // The mesh's own numbering where its factor is the smaller (counted before it is computed).
  natural_order_ = natural_fill(S_) < amd_fill;
  if (natural_order_) {
    Eigen::SimplicialLDLT<SpMat, Eigen::Lower, Eigen::NaturalOrdering<int>> natural(S_);
    if (natural.info() != Eigen::Success) throw std::runtime_error("cannot factorise the effective matrix");
    lay_out_factor(natural.matrixL().nestedExpression(), natural.vectorD(), nullptr);
    return;
  }
  lay_out_factor(amd.matrixL().nestedExpression(), amd.vectorD(), amd.permutationP().size() ? &amd.permutationP().indices() : nullptr);
}

void LinearDynamics::lay_out_factor(const SpMat& L, const Vec& D, const Eigen::VectorXi* perm) {
  const int n = static_cast<int>(L.rows());
  Factor f;
  f.order.resize(static_cast<std::size_t>(n));
  if (!perm)
    std::iota(f.order.begin(), f.order.end(), 0);
  else
    for (int i = 0; i < n; ++i) f.order[static_cast<std::size_t>(i)] = (*perm)(i);
  f.inv_d.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) f.inv_d[static_cast<std::size_t>(i)] = 1.0 / D(i);
  std::vector<std::vector<std::pair<int, double>>> rows(static_cast<std::size_t>(n));
  f.col_start.assign(1, 0);
  for (int j = 0; j < n; ++j) {
    for (SpMat::InnerIterator it(L, j); it; ++it) {
      const int i = static_cast<int>(it.row());
      if (i <= j) continue;  // unit diagonal, not stored (nothing above it)
      f.col_row.push_back(i);
      f.col_val.push_back(it.value());
      rows[static_cast<std::size_t>(i)].emplace_back(j, it.value());
    }
    f.col_start.push_back(static_cast<int>(f.col_row.size()));
  }
  f.row_start.assign(1, 0);
  for (const auto& r : rows) {
    for (const auto& [j, v] : r) {
      f.row_col.push_back(j);
      f.row_val.push_back(v);
    }
    f.row_start.push_back(static_cast<int>(f.row_col.size()));
  }
  factor_ = std::move(f);
}

Vec LinearDynamics::solve(const Vec& b) {
  // x = Pᵀ L⁻ᵀ D⁻¹ L⁻¹ P b.
  const Factor& f = factor_;
  const int n = static_cast<int>(b.size());
  scratch_.resize(n);
  double* y = scratch_.data();
  for (int i = 0; i < n; ++i) y[f.order[static_cast<std::size_t>(i)]] = b(i);
  for (int i = 0; i < n; ++i) {  // L y = P b, row by row
    double s = y[i];
    for (int p = f.row_start[static_cast<std::size_t>(i)]; p < f.row_start[static_cast<std::size_t>(i) + 1]; ++p)
      s -= f.row_val[static_cast<std::size_t>(p)] * y[f.row_col[static_cast<std::size_t>(p)]];
    y[i] = s;
  }
  for (int i = n - 1; i >= 0; --i) {  // Lᵀ x = D⁻¹ y, from the last unknown
    double s = y[i] * f.inv_d[static_cast<std::size_t>(i)];
    for (int p = f.col_start[static_cast<std::size_t>(i)]; p < f.col_start[static_cast<std::size_t>(i) + 1]; ++p)
      s -= f.col_val[static_cast<std::size_t>(p)] * y[f.col_row[static_cast<std::size_t>(p)]];
    y[i] = s;
  }
  Vec x(n);
  for (int i = 0; i < n; ++i) x(i) = y[f.order[static_cast<std::size_t>(i)]];
  return x;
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

Vec LinearDynamics::right_hand_side(const Vec& Fn, const Vec& d) const {
  const double af = p_.alpha_f, b = p_.beta, h = dt_;
  Vec rhs = (1 - af) * Fn + af * Ff_;
  const double *u = uf_.data(), *v = vf_.data(), *a = af_.data(), *c = rhs_coef_.data();
  const int* col = rhs_col_.data();
  for (Eigen::Index i = 0; i < rhs.size(); ++i) {
    double sum = 0.0;
    for (int p = rhs_start_[static_cast<std::size_t>(i)], end = rhs_start_[static_cast<std::size_t>(i) + 1]; p < end; ++p) {
      const int j = col[p];
      sum += c[3 * p] * u[j] + c[3 * p + 1] * v[j] + c[3 * p + 2] * a[j];
    }
    rhs(i) -= sum;
  }
  if (d.size()) rhs -= d.cwiseProduct((1 - af) * (uf_ + h * vf_ + (0.5 - b) * h * h * af_) + af * uf_);
  return rhs;
}

void LinearDynamics::step(const Vec& F_next) {
  const Vec Fn = restrict(F_next);
  iterations_ = direct_dofs_ = 0;
  advance(F_next, Fn, solve(right_hand_side(Fn, Vec())));
}

bool solve_capacitance(const Eigen::MatrixXd& cap, const Vec& y, Vec& s) {
  if (cap.rows() <= LinearDynamics::kDenseCapacitance) {
    const Eigen::LLT<Eigen::MatrixXd> llt(cap);
    if (llt.info() != Eigen::Success) return false;
    s = llt.solve(y);
    return true;
  }
  // Conjugate gradients: the eigenvalues are ≥ 1, and a contact interface adds little to a
  // node's effective mass, so a few iterations reach rounding.
  s = y;
  Vec r = y - cap * s, p = r;
  double rr = r.squaredNorm();
  const double goal = 1e-28 * y.squaredNorm();
  for (int it = 0; rr > goal; ++it) {
    if (it == 200) return false;
    const Vec q = cap * p;
    const double pq = p.dot(q);
    if (!(pq > 0.0)) return false;
    const double alpha = rr / pq;
    s += alpha * p;
    r -= alpha * q;
    const double next = r.squaredNorm();
    p = r + (next / rr) * p;
    rr = next;
  }
  return true;
}

bool LinearDynamics::step_direct(const Vec& F_next, const Vec& dk) {
  const double af = p_.alpha_f, b = p_.beta, h = dt_;
  const Vec d = restrict(dk);
  std::vector<int> A;
  for (int k = 0; k < static_cast<int>(d.size()); ++k) {
    if (d(k) < 0.0 || !std::isfinite(d(k))) return false;
    if (d(k) > 0.0) A.push_back(k);
  }
  const int na = static_cast<int>(A.size());
  if (column_of_.empty()) column_of_.assign(free_.size(), -1);
  // The cache is bounded (kColumnCacheBytes): when this step's new columns would pass it, it
  // starts over. A column is the same whenever it is computed, so this changes no result.
  std::size_t fresh = 0;
  for (int k : A) fresh += column_of_[static_cast<std::size_t>(k)] < 0 ? 1 : 0;
  const std::size_t column_bytes = sizeof(double) * free_.size();
  if (static_cast<std::size_t>(na) * column_bytes > kColumnCacheBytes) return false;
  if ((columns_.size() + fresh) * column_bytes > kColumnCacheBytes) {
    columns_.clear();
    column_of_.assign(free_.size(), -1);
  }
  std::vector<const Vec*> Z;  // S⁻¹e_k for the DOFs of A
  for (int k : A) {
    int& c = column_of_[static_cast<std::size_t>(k)];
    if (c < 0) {
      Vec e = Vec::Zero(static_cast<Eigen::Index>(free_.size()));
      e(k) = 1.0;
      c = static_cast<int>(columns_.size());
      columns_.push_back(solve(e));
    }
  }
  for (int k : A) Z.push_back(&columns_[static_cast<std::size_t>(column_of_[static_cast<std::size_t>(k)])]);
  const Vec Fn = restrict(F_next);
  Vec x = solve(right_hand_side(Fn, d));
  if (na > 0) {
    // D = (1 − αf) β h² diag(d) on A; the capacitance matrix I + D^½ G D^½ is symmetric positive
    // definite for D ≥ 0.
    Vec sd(na), y(na);
    Eigen::MatrixXd cap(na, na);
    for (int i = 0; i < na; ++i) sd(i) = std::sqrt((1 - af) * b * h * h * d(A[static_cast<std::size_t>(i)]));
    for (int j = 0; j < na; ++j) {
      for (int i = 0; i < na; ++i) cap(i, j) = sd(i) * (*Z[static_cast<std::size_t>(j)])(A[static_cast<std::size_t>(i)]) * sd(j);
      cap(j, j) += 1.0;
      y(j) = sd(j) * x(A[static_cast<std::size_t>(j)]);
    }
    Vec s;
    if (!solve_capacitance(cap, y, s)) return false;
    const Vec w = sd.cwiseProduct(s);
    for (int j = 0; j < na; ++j) x -= w(j) * *Z[static_cast<std::size_t>(j)];
  }
  iterations_ = 0;
  direct_dofs_ = na;
  advance(F_next, Fn, x);
  return true;
}

void LinearDynamics::step(const Vec& F_next, const Vec& dk) {
  const double af = p_.alpha_f, b = p_.beta, h = dt_;
  const Vec Fn = restrict(F_next);
  const Vec d = restrict(dk);
  const Vec rhs = right_hand_side(Fn, d);
  const Vec ds = ((1 - af) * b * h * h) * d;  // the change of the effective matrix's diagonal
  auto apply = [&](const Vec& x) { return Vec(S_ * x + ds.cwiseProduct(x)); };
  // Preconditioned conjugate gradients from the factorised matrix's answer.
  Vec x = solve(rhs);
  Vec r = rhs - apply(x);
  const double goal = 1e-9 * rhs.norm();
  iterations_ = direct_dofs_ = 0;
  if (r.norm() > goal) {
    Vec z = solve(r), p = z;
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
      z = solve(r);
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
  for (std::size_t k = 0; k < free_.size(); ++k) {  // the held DOFs stay at zero
    const auto i = static_cast<Eigen::Index>(k);
    u_(free_[k]) = uf_(i);
    v_(free_[k]) = vf_(i);
    a_(free_[k]) = af_(i);
  }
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
