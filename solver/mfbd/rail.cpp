#include "solver/mfbd/rail.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::mfbd {

Eigen::Matrix4d beam_stiffness(double EI, double L) {
  const double L2 = L * L;
  Eigen::Matrix4d k;
  k << 12, 6 * L, -12, 6 * L,      //
      6 * L, 4 * L2, -6 * L, 2 * L2,  //
      -12, -6 * L, 12, -6 * L,        //
      6 * L, 2 * L2, -6 * L, 4 * L2;
  return EI / (L2 * L) * k;
}

Eigen::Matrix4d beam_consistent_mass(double m, double L) {
  const double L2 = L * L;
  Eigen::Matrix4d k;
  k << 156, 22 * L, 54, -13 * L,       //
      22 * L, 4 * L2, 13 * L, -3 * L2,   //
      54, 13 * L, 156, -22 * L,          //
      -13 * L, -3 * L2, -22 * L, 4 * L2;
  return m * L / 420.0 * k;
}

RailOnSupports::RailOnSupports(const RailSection& s, double length, int elements, std::vector<RailSupport> supports)
    : s_(s), elements_(elements), supports_(std::move(supports)) {
  if (!(length > 0) || elements < 1) throw std::invalid_argument("rail: length must be > 0 and elements ≥ 1");
  if (!(s.EI() > 0) || !(s.mass_per_m > 0)) throw std::invalid_argument("rail: EI and the mass per metre must be > 0");
  h_ = length / elements;
  const int n = dofs();
  std::vector<Eigen::Triplet<double>> tk, tm, tc;
  const Eigen::Matrix4d ke = beam_stiffness(s.EI(), h_), me = beam_consistent_mass(s.mass_per_m, h_);
  for (int e = 0; e < elements_; ++e)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        tk.emplace_back(2 * e + r, 2 * e + c, ke(r, c));
        tm.emplace_back(2 * e + r, 2 * e + c, me(r, c));
      }
  for (const auto& sp : supports_) {
    if (!(sp.stiffness >= 0) || !(sp.damping >= 0)) throw std::invalid_argument("rail: a support's stiffness and damping must be ≥ 0");
    const int d = w_dof(node_at(sp.x));
    tk.emplace_back(d, d, sp.stiffness);
    if (sp.damping > 0) tc.emplace_back(d, d, sp.damping);
  }
  K_.resize(n, n), M_.resize(n, n), C_.resize(n, n);
  K_.setFromTriplets(tk.begin(), tk.end());
  M_.setFromTriplets(tm.begin(), tm.end());
  C_.setFromTriplets(tc.begin(), tc.end());
}

int RailOnSupports::node_at(double x) const {
  const double i = x / h_;
  const double r = std::round(i);
  if (std::abs(i - r) > 1e-9 || r < 0 || r > elements_)
    throw std::invalid_argument("rail: x = " + std::to_string(x) + " m is not a node (elements of " + std::to_string(h_) + " m from 0)");
  return static_cast<int>(r);
}

Eigen::VectorXd RailOnSupports::static_deflection(const std::vector<std::pair<double, double>>& loads) const {
  Eigen::VectorXd F = Eigen::VectorXd::Zero(dofs());
  for (const auto& [x, P] : loads) F(w_dof(node_at(x))) += P;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(K_);
  if (ldlt.info() != Eigen::Success) throw std::runtime_error("rail: the supports do not hold the rail (a mechanism)");
  Eigen::VectorXd u = ldlt.solve(F);
  if (ldlt.info() != Eigen::Success || !u.allFinite() || (ldlt.vectorD().array() <= 0).any())
    throw std::runtime_error("rail: the supports do not hold the rail (a mechanism)");
  return u;
}

std::vector<double> RailOnSupports::support_forces(const Eigen::VectorXd& u) const {
  std::vector<double> f;
  for (const auto& sp : supports_) f.push_back(sp.stiffness * u(w_dof(node_at(sp.x))));
  return f;
}

ZimmermannRail::ZimmermannRail(double EI, double k, double a) {
  beta = std::pow(k / (4.0 * a * EI), 0.25);
  deflection_per_N = beta * a / (2.0 * k);
  support_share = beta * a / 2.0;
}

}  // namespace bedtwin::mfbd
