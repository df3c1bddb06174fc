#pragma once
// Rails as Euler–Bernoulli beams on discrete supports (the rail seats), for vertical bending:
// each node has a deflection w (down positive) and a rotation θ = dw/dx. Two-node elements with
// Hermite cubic shape functions: their stiffness is exact for a beam loaded at its nodes, their
// mass is the consistent one (Przemieniecki 1968). Supports are springs and dashpots to ground
// at nodes (rail pads over the sleepers, or a pad in series with what carries the sleeper).
//
// Defaults: the CHN60 rail [literature] (60.64 kg/m, A = 7.745e-3 m², I = 3.217e-5 m⁴,
// E = 2.059e11 Pa) on the lumped rail pad of Chinese practice (Zhai et al. 2004: 65 MN/m,
// 75 kN·s/m) at the study's 600 mm sleeper spacing.
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <vector>

namespace bedtwin::mfbd {

struct RailSection {
  double youngs_modulus = 2.059e11;  // Pa
  double inertia = 3.217e-5;         // m⁴, bending about the horizontal axis
  double mass_per_m = 60.64;         // kg/m
  double EI() const { return youngs_modulus * inertia; }
};

// Element matrices in the DOF order (w1, θ1, w2, θ2) of an element of length L.
Eigen::Matrix4d beam_stiffness(double EI, double L);
Eigen::Matrix4d beam_consistent_mass(double mass_per_m, double L);

struct RailSupport {
  double x;              // position along the rail (m); must fall on a node
  double stiffness;      // N/m
  double damping = 0.0;  // N·s/m
};

// A rail of `length` from x = 0, `elements` equal elements, free ends, on `supports`.
class RailOnSupports {
 public:
  RailOnSupports(const RailSection& s, double length, int elements, std::vector<RailSupport> supports);

  int nodes() const { return elements_ + 1; }
  int dofs() const { return 2 * nodes(); }
  static int w_dof(int node) { return 2 * node; }
  static int theta_dof(int node) { return 2 * node + 1; }
  double node_x(int node) const { return h_ * node; }
  // The node at x, which must be one (within 1e-9 of an element); throws naming x otherwise.
  int node_at(double x) const;

  const Eigen::SparseMatrix<double>& K() const { return K_; }  // beam + supports
  const Eigen::SparseMatrix<double>& M() const { return M_; }
  const Eigen::SparseMatrix<double>& C() const { return C_; }  // the supports' dashpots
  const std::vector<RailSupport>& supports() const { return supports_; }

  // Static deflection under vertical point loads (N, down positive) at nodes; throws if the
  // supports cannot carry the rail (fewer than two, a mechanism).
  Eigen::VectorXd static_deflection(const std::vector<std::pair<double, double>>& loads) const;
  // The support forces k·w (N, positive pushing the rail up) for a deflection.
  std::vector<double> support_forces(const Eigen::VectorXd& u) const;

 private:
  RailSection s_;
  int elements_;
  double h_;
  std::vector<RailSupport> supports_;
  Eigen::SparseMatrix<double> K_, M_, C_;
};

// The continuous approximation of a rail on supports of stiffness k at spacing a (Zimmermann):
// a Winkler beam of modulus k/a, β = (k / (4 a EI))^¼. Under a point load P the deflection is
// w0 = P β a / (2k) and the support under the load carries R0 = P β a / 2.
struct ZimmermannRail {
  double beta, deflection_per_N, support_share;
  ZimmermannRail(double EI, double k, double a);
};

}  // namespace bedtwin::mfbd
