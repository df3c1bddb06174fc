#pragma once
// A linear body reduced to its lowest free-interface modes with a static correction (the mode
// acceleration method, with MacNeal's residual flexibility; MacNeal 1971, Computers & Structures
// 1, 581–601; Craig & Kurdila, "Fundamentals of Structural Dynamics", 2006):
//
//   u = Φ q + r,   q̈ + C_q q̇ + Λ q = Φᵀ P,   r = G_r P,   G_r = Σ_{j>m} φ_j φ_jᵀ / ω_j²,
//
// Φ the m lowest mass-normalised modes of the body on its held DOFs (rigid ones included), C_q =
// Φᵀ C Φ, and G_r the residual flexibility: the static answer of the modes left out, so a load
// anywhere is answered exactly in the static limit and the local give under a contact (a pad
// under one stone) is kept without its modes. The left-out modes answer quasi-statically: their
// inertia is dropped (they lie far above the loads' frequencies); their damping may be kept as
// a Kelvin body, r + τ ṙ = G_r P (backward Euler), τ the stiffness-proportional part of the
// damping there (a pad's own loss under one stone): `residual_tau`, 0 for none.
//
// Craig–Bampton does not fit a sleeper on ballast: its interface is the whole bottom surface
// (hundreds of nodes). Here the interface stays physical through G_r's columns, one per loaded
// DOF, each computed when its DOF is first loaded and kept.
//
// The contact interface enters as in LinearDynamics::step_direct: K + diag(dk) in place of K for
// the step, dk ≥ 0 on a few DOFs A, solved exactly through a capacitance system of |A| unknowns
// (the step's flexibility H_AA = (1−αf) β h² Φ_A S_q⁻¹ Φ_Aᵀ + (1 − κ) G_r,AA, S_q the modal
// effective matrix, κ = τ/(τ + h) with the residual's time constant τ below). The modes are integrated by the same generalized-α method.
//
// G_r is applied as (K + σM)⁻¹ on loads made orthogonal to the kept modes (ψ = (I − MΦΦᵀ) e),
// iterated to the unshifted answer (x ← (K + σM)⁻¹(ψ + σ M x), contracting by σ/(ω_{m+1}² + σ))
// and cleaned of the kept modes; σ = 10⁻⁴ ω_m², at least 1 s⁻² (a held body's K may be singular:
// the heave of a sleeper resting on ballast). Every rigid mode must be kept.
#include <nlohmann/json.hpp>
#include <vector>

#include "solver/mfbd/model.h"

namespace bedtwin::mfbd {

class ModalDynamics {
 public:
  // The m lowest modes of the free DOFs (those not marked in `fixed`); by a dense eigensolver
  // up to 600 free DOFs (or m at least half of them), by shift-and-invert Lanczos otherwise.
  // Throws std::invalid_argument when m is not in [1, free DOFs] or the first mode left out is
  // a rigid motion (below 0.16 Hz).
  ModalDynamics(const SpMat& M, const SpMat& C, const SpMat& K, std::vector<char> fixed, double dt, int modes,
                AlphaParameters p = AlphaParameters::newmark_average_acceleration(), double residual_tau = 0.0);

  // The initial state: q = Φᵀ M u0, q̇ = Φᵀ M v0, the modal accelerations from the load F0, and
  // the static correction of F0 in place (u = Φ q + G_r F0).
  void set_state(const Vec& u0, const Vec& v0, const Vec& F0);
  // One step to t + dt under the load `spread` + `local` at t + dt with K + diag(dk) in place of K
  // (full-size vectors). `spread` is a load spread over the body (gravity, a loading plate): its
  // static correction comes from a basis of the spread loads met so far (each new shape one
  // solve, at most kSpreadShapes). `local` loads few DOFs (the contact interface), each answered
  // by its own column of G_r. Returns false, the state unchanged (its caches may have grown),
  // when dk has a negative or non-finite entry, the loaded DOFs' columns alone exceed the column
  // cache, or the capacitance system fails.
  bool step(const Vec& spread, const Vec& local, const Vec& dk);
  void shift_last_load(const Vec& delta);  // as LinearDynamics::shift_last_load

  // The state for a checkpoint (modal coordinates, the static correction, the last load, the
  // spread-load basis); `restore` on a body made the same way continues bit for bit.
  nlohmann::json state() const;
  void restore(const nlohmann::json& s);

  const Vec& u() const { return u_; }
  // Φ q̇ plus the static correction's change over the step, and Φ q̈ (the static correction
  // carries no acceleration): made when first asked for after a step.
  const Vec& v() const;
  const Vec& a() const;
  const Vec& last_load() const { return F_; }
  double time() const { return t_; }
  double dt() const { return dt_; }
  int modes() const { return static_cast<int>(lambda_.size()); }
  double highest_mode_hz() const;  // of the kept modes
  int last_dofs() const { return last_dofs_; }  // |A| of the last step
  int cached_columns() const { return static_cast<int>(columns_.size()); }
  int spread_shapes() const { return static_cast<int>(spread_basis_.size()); }
  long long spread_solves() const { return spread_solves_; }  // steps whose spread load needed a solve of its own

  static constexpr int kSpreadShapes = 8;
  static constexpr std::size_t kColumnCacheBytes = std::size_t{256} << 20;

 private:
  Vec residual(const Vec& load) const;  // G_r load (free DOFs)
  const Vec& column(int k);             // G_r e_k (free DOFs), cached
  void add_spread_shape(const Vec& e);
  void expand_state();
  std::vector<int> free_, slot_;  // free DOF k → full DOF; full DOF → free index or −1
  int n_full_;
  double dt_, t_ = 0.0, sigma_ = 0.0;
  double keep_ = 0.0;  // τ/(τ + h): the share of the static correction kept from the step before
  AlphaParameters p_;
  SpMat Mf_, Kf_;
  Eigen::SimplicialLDLT<SpMat> shifted_;  // K + σM on the free DOFs
  Eigen::MatrixXd phi_, phi_rows_;        // Φ (free DOFs × m) and Φᵀ (m × free DOFs, a DOF's modal row contiguous)
  Eigen::MatrixXd Mphi_;                  // M Φ
  Vec lambda_;                            // ω² of the kept modes
  Eigen::MatrixXd Cq_, Sinv_;             // Φᵀ C Φ and the inverse of the modal effective matrix
  Vec q_, qd_, qdd_, r_, r_before_, phiF_;  // modal state, static correction now and a step before (free DOFs), Φᵀ F of the last load
  Vec u_, F_;                               // full-size
  mutable Vec v_, a_;                       // full-size, made on demand
  mutable bool v_made_ = false, a_made_ = false;
  std::vector<int> column_of_;            // per free DOF: its column in columns_, or −1
  std::vector<Vec> columns_;
  std::vector<Vec> spread_basis_, spread_answer_;  // orthonormal spread shapes and G_r of each
  std::vector<Vec> spread_modal_;                  // Φᵀ of each
  long long spread_solves_ = 0;
  int last_dofs_ = 0;
};

}  // namespace bedtwin::mfbd
