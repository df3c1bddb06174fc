#pragma once
// A linear finite-element body: assembled sparse stiffness and consistent mass of a hex8 mesh,
// springs to ground, constraints, Rayleigh damping, modal analysis and implicit time
// integration (generalized-α, which contains Newmark's average acceleration and HHT-α).
#include <Eigen/Sparse>
#include <vector>

#include "solver/mfbd/mesh.h"

namespace bedtwin::mfbd {

using SpMat = Eigen::SparseMatrix<double>;
using Vec = Eigen::VectorXd;

struct Assembled {
  SpMat K, M;  // 3 DOFs per node: (ux, uy, uz) of node n at 3n, 3n+1, 3n+2
};

Assembled assemble(const HexMesh& mesh, const std::vector<Elastic>& materials,
                   Hex8Formulation f = Hex8Formulation::kIncompatible);

// Adds k to the diagonal entry of a DOF (a spring to ground).
void add_ground_spring(SpMat& K, int dof, double k);

// Tributary areas of the nodes on the face z = z0 (projected on the x–y plane, each bottom
// quad's area split equally to its four nodes). Keys: node index.
std::vector<std::pair<int, double>> bottom_tributary_areas(const HexMesh& mesh, double z0, double tol = 1e-9);

struct Modes {
  Vec omega2;         // eigenvalues ω² ascending (rad²/s²)
  Eigen::MatrixXd shapes;  // mass-normalised columns
  Vec frequency_hz() const;
};

// The `count` eigenpairs of K φ = ω² M φ nearest above `shift` (ω², use a small negative value
// for free bodies), by shift-and-invert Lanczos (Spectra).
Modes lowest_modes(const SpMat& K, const SpMat& M, int count, double shift);

// Parameters of the generalized-α method (Chung & Hulbert 1993):
//   M a_{n+1−αm} + C v_{n+1−αf} + K u_{n+1−αf} = F_{n+1−αf}, with Newmark updates (β, γ).
struct AlphaParameters {
  double alpha_m = 0.0, alpha_f = 0.0, beta = 0.25, gamma = 0.5;
  static AlphaParameters newmark_average_acceleration() { return {}; }
  // HHT-α with α in [−1/3, 0] (Hilber, Hughes & Taylor 1977): αf = −α, αm = 0.
  static AlphaParameters hht(double alpha);
  // Generalized-α with spectral radius ρ∞ at infinite frequency, in [0, 1].
  static AlphaParameters from_rho_inf(double rho_inf);
};

// M ü + C u̇ + K u = F(t) for a linear system with some DOFs held at zero. The effective
// matrix is factorised once (sparse LDLᵀ); each step is one back-substitution.
class LinearDynamics {
 public:
  LinearDynamics(const SpMat& M, const SpMat& C, const SpMat& K, std::vector<char> fixed, double dt,
                 AlphaParameters p = AlphaParameters::newmark_average_acceleration());

  // Initial state; the initial acceleration follows from the equation of motion with F0.
  void set_state(const Vec& u0, const Vec& v0, const Vec& F0);
  // The full state as saved (restart): displacement, velocity, acceleration and the last load.
  void set_raw_state(const Vec& u, const Vec& v, const Vec& a, const Vec& F, double t);
  // Advances one step to t + dt under the load F at t + dt (linear in time over the step).
  void step(const Vec& F_next);
  // The same with K + diag(dk) in place of K for this step (dk on the full DOFs, K + diag(dk)
  // positive definite): the effective system is solved by conjugate gradients preconditioned
  // with the factorisation of K's, so a stiffness that moves a little every step (a contact
  // interface) is exact without a refactorisation. Throws, with the state unchanged, if it does
  // not converge in 200 iterations or meets a matrix that is not positive definite.
  void step(const Vec& F_next, const Vec& dk);
  // The same step solved directly, for a change dk ≥ 0 on a few DOFs (a contact interface):
  // (S + D) x = b, D the change of the effective matrix on the DOFs A where dk ≠ 0, by the
  // capacitance (Woodbury) identity on the one factorisation of S,
  //   x = S⁻¹b − Z_A w,  w = D^½ (I + D^½ G_AA D^½)⁻¹ D^½ (S⁻¹b)_A,
  // Z_A the columns S⁻¹e_k of those DOFs and G_AA their rows on A. The capacitance system is
  // solved by a dense Cholesky up to kDenseCapacitance DOFs, beyond by conjugate gradients to
  // 1e-14 (its eigenvalues are ≥ 1). A column is computed when its DOF first carries a change
  // and kept (up to kColumnCacheBytes), so a run that touches the same surface nodes pays for
  // each once. No refactorisation: the result depends only on this step's dk, whatever came
  // before, so a resumed run follows bit for bit. Returns false with the state unchanged when dk has a
  // negative or non-finite entry, its DOFs' columns alone exceed the cache, or the solve fails.
  bool step_direct(const Vec& F_next, const Vec& dk);
  // Above 96 DOFs a dense Cholesky of the capacitance system costs more than its iterations
  // (Eigen's LLT and solve, measured here: 34 µs at 96, 91 µs at 128, 1.3 ms at 192).
  static constexpr int kDenseCapacitance = 96;
  static constexpr std::size_t kColumnCacheBytes = std::size_t{256} << 20;  // the cached columns S⁻¹e_k at most
  int last_iterations() const { return iterations_; }  // of the last step(F, dk); 0 otherwise
  int last_direct_dofs() const { return direct_dofs_; }  // |A| of the last step_direct; 0 otherwise
  int cached_columns() const { return static_cast<int>(columns_.size()); }
  bool natural_order() const { return natural_order_; }  // the factor in the mesh's own numbering
  // Adds delta to the stored last load (a load that carries K_x u_n of a stiffness K_x that
  // changes: the load at t_n stays the same force once K_x moves).
  void shift_last_load(const Vec& delta);

  const Vec& u() const { return u_; }
  const Vec& v() const { return v_; }
  const Vec& a() const { return a_; }
  const Vec& last_load() const { return F_; }
  double time() const { return t_; }
  double dt() const { return dt_; }
  double kinetic_energy() const;
  double strain_energy() const;

 private:
  Vec restrict(const Vec& full) const;
  Vec expand(const Vec& free) const;
  SpMat M_, C_, K_;  // free DOFs only
  std::vector<int> free_;
  int n_full_;
  double dt_, t_ = 0.0;
  AlphaParameters p_;
  // The effective matrix's LDLᵀ, laid out for solving by rows both ways (each unknown a dot
  // product of those before it; Eigen's forward pass scatters): L's strict lower part by rows and
  // by columns, D⁻¹, and the ordering (the unknown at position order[i] of the factor's order is
  // unknown i). The ordering is approximate minimum degree, or the mesh's own numbering where
  // that factor is smaller (its fill counted from the elimination tree before it is computed).
  struct Factor {
    std::vector<int> row_start, row_col, col_start, col_row, order;
    std::vector<double> row_val, col_val, inv_d;
  } factor_;
  bool natural_order_ = false;
  Vec scratch_;
  void factorise_effective();
  void lay_out_factor(const SpMat& L, const Vec& D, const Eigen::VectorXi* order);
  Vec solve(const Vec& b);
  SpMat S_;  // the factorised effective matrix
  int iterations_ = 0, direct_dofs_ = 0;
  // The state's part of the right-hand side, A_u u + A_v v + A_a a (free DOFs), in one pass: per
  // row, the union of the three matrices' columns with their three coefficients side by side.
  std::vector<int> rhs_start_, rhs_col_;
  std::vector<double> rhs_coef_;
  std::vector<int> column_of_;  // per free DOF: its column S⁻¹e_k in columns_, or −1
  std::vector<Vec> columns_;
  // The right-hand side of the effective system for the load Fn (free DOFs) at the next step,
  // with K + diag(d) in place of K (d empty: K).
  Vec right_hand_side(const Vec& Fn, const Vec& d) const;
  void advance(const Vec& F_next, const Vec& Fn, const Vec& a1);
  Vec u_, v_, a_, F_;  // full-size state; F_ is the last load
  Vec uf_, vf_, af_, Ff_;  // free DOFs
};

// The capacitance system (I + D^½ G D^½) s = y of a direct interface step (symmetric positive
// definite, eigenvalues ≥ 1): a dense Cholesky up to LinearDynamics::kDenseCapacitance unknowns,
// beyond by conjugate gradients to 1e-14. False when it fails.
bool solve_capacitance(const Eigen::MatrixXd& cap, const Vec& y, Vec& s);

// A's rows and columns of the DOFs `free` (in that order), of a matrix of n_full DOFs.
SpMat restrict_matrix(const SpMat& A, const std::vector<int>& free, int n_full);

// Static solution of K u = F with the DOFs marked in `fixed` held at `prescribed` (zero when
// `prescribed` is empty). Returns the full displacement vector.
Vec solve_static(const SpMat& K, const Vec& F, const std::vector<char>& fixed, const Vec& prescribed = Vec());

// Rayleigh damping C = α M + β K, and the (α, β) that give damping ratio ζ at two frequencies.
SpMat rayleigh(const SpMat& M, const SpMat& K, double alpha, double beta);
std::pair<double, double> rayleigh_coefficients(double zeta, double f1_hz, double f2_hz);

}  // namespace bedtwin::mfbd
