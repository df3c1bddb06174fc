#pragma once
// One flexible body two-way coupled with a DEM system, the study's staggered scheme: per
// coupling step the MFBD advances first under its external loads and the DEM forces averaged
// over the previous sub-cycle; its displacements move the DEM mesh (linearly over the step);
// the DEM then runs `substeps` steps and its contact forces, carried to the nodes by Eq. 9, are
// averaged for the next MFBD step.
//
// The interface energy is audited: the work of the contact forces on the DEM side,
// Σ_DEM steps Σ_contacts F·v_point Δt_DEM, against the work of the nodal forces on the MFBD side,
// Σ_coupling steps F_Iᵀ Δu with F_I the interface force the MFBD step used at its end (F̄, or its
// prediction with the implicit interface). They differ by the scheme's lag; the ratio is reported.
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>

#include "solver/coupling/interface.h"
#include "solver/mfbd/modal.h"

namespace bedtwin::coupling {

struct CouplingOptions {
  int substeps = 10;                 // DEM steps per MFBD step (the ratio of time steps)
  mfbd::AlphaParameters integrator = mfbd::AlphaParameters::newmark_average_acceleration();
  double rayleigh_alpha = 0.0;       // C = α M + β K
  double rayleigh_beta = 0.0;
  dem::Vec3 gravity = dem::Vec3(0, 0, -9.81);
  int dem_material = 0;
  // Implicit interface: the bed's contact stiffness (measured over the last sub-cycle) is added
  // to the MFBD matrix and the DEM force is predicted as F̄ − K_c (u − u_n) over the step, which
  // keeps the exchange stable with light surface nodes (a pad). Each step solves with the
  // current K_c (conjugate gradients preconditioned with the last factorisation); the matrix is
  // refactorised when a step needed more than `refactor_iterations` iterations or K_c has moved
  // by more than `refactor_tolerance` (relative) from the factorised one. Both only trade
  // refactorisations (a few milliseconds each on a sleeper) for iterations (a back-substitution).
  // With `implicit_damping` the contacts' tangential springs and both dashpots are part of it:
  // a dashpot c answers the mesh's velocity du/Δt, so it enters the matrix as c/Δt, and the
  // predicted force is F̄ − K_c Δu − C_c (Δu/Δt − v_n) (v_n: the mesh velocity F̄ was measured
  // at). Without it only S_n n nᵀ is (the scheme before; kept for comparisons).
  bool implicit_interface = true;
  bool implicit_damping = true;
  // How a step solves with the current interface tangent. Direct (default): the matrix is
  // factorised once without the interface, and every step adds the tangent exactly on the DOFs
  // it touches (LinearDynamics::step_direct, a dense system of their number), so the result does
  // not depend on when the matrix was factorised; a step it cannot take (counted as a
  // fallback) is solved on a factorisation of its own. Iterative: conjugate gradients on the
  // last factorisation, refactorised by the two settings below.
  bool direct_interface = true;
  // > 0: the body reduced to its lowest `modes` modes with a static correction
  // (mfbd::ModalDynamics), the interface solved directly on it; needs the implicit interface.
  // 0: the full body.
  int modes = 0;
  // The modal body's modes left out answer as a Kelvin body with this time constant (s): the
  // stiffness-proportional damping there (Rayleigh β plus a pad's own). 0: quasi-statically.
  double modal_residual_tau = 0.0;
  double refactor_tolerance = 0.5;
  int refactor_iterations = 8;
};

class CoupledBody {
 public:
  // `fixed`: DOFs held at zero (3 per node). `keep` picks the surface faces the DEM sees.
  CoupledBody(dem::DemSystem& dem, HexMesh mesh, const std::vector<mfbd::Elastic>& materials, std::vector<char> fixed,
              const std::function<bool(const mfbd::Vec3&, const mfbd::Vec3&)>& keep, CouplingOptions o);

  // External nodal loads (besides gravity and the DEM) as a function of time.
  void set_load(std::function<Vec(double t)> f) { load_ = std::move(f); }
  // Extra stiffness (springs) added before the factorisation: call before the first step.
  mfbd::SpMat& stiffness() { return asm_.K; }
  // Extra damping (a pad's own, C_pad = β_pad K_pad) added to the Rayleigh C = αM + βK: call
  // before the first step. Empty until first used.
  mfbd::SpMat& damping() {
    if (extra_c_.rows() == 0) extra_c_.resize(asm_.K.rows(), asm_.K.cols());
    return extra_c_;
  }

  void step();  // one coupling step (the DEM advances `substeps` steps): step_bodies({this})

  // The body's state for a checkpoint (the DEM's goes to its own): displacement, velocity,
  // acceleration, last load and time of the MFBD; the averaged DEM forces and the interface
  // stiffness; the works. `restore` on a body made the same way continues bit for bit (the
  // effective matrix is factorised again from the same numbers).
  nlohmann::json state() const;
  void restore(const nlohmann::json& state);

  double time() const { return fe_ ? fe_->time() : modal_ ? modal_->time() : 0.0; }
  const mfbd::ModalDynamics* modal() const { return modal_.get(); }  // the reduced body, once started with modes
  const HexMesh& mesh() const { return mesh_; }
  const Surface& surface() const { return surface_; }
  int dem_mesh() const { return mesh_id_; }
  const Vec& u() const;
  const Vec& v() const;
  const Vec& a() const;
  const Vec& dem_forces() const { return f_dem_; }  // averaged over the last sub-cycle
  dem::Vec3 dem_resultant() const;                   // of dem_forces()
  double mass() const;
  double work_dem() const { return w_dem_; }
  double work_fe() const { return w_fe_; }
  double wall_fe_s() const { return wall_fe_; }
  double wall_dem_s() const { return wall_dem_; }  // of bodies stepped together, on the first
  double wall_transfer_s() const { return wall_transfer_; }
  int refactorisations() const { return refactorisations_; }
  std::int64_t solver_iterations() const { return iterations_; }  // conjugate-gradient iterations, all steps
  // Steps solved directly, the DOFs they touched (summed) and the most one step touched.
  std::int64_t direct_steps() const { return direct_steps_; }
  std::int64_t direct_dofs() const { return direct_dofs_; }
  int direct_dofs_max() const { return direct_dofs_max_; }
  std::int64_t direct_fallbacks() const { return direct_fallbacks_; }  // steps the direct way handed to a refactorisation

 private:
  friend void step_bodies(const std::vector<CoupledBody*>& bodies);
  // The phases of a coupling step: the MFBD step; per DEM sub-step the mesh placed at the
  // sub-step's displacement before it and the contact loads collected after it; the average.
  void advance_fe();
  void place_mesh(int k);
  void collect_loads();
  void finish_step();
  void start();
  void factorise(const Vec& kc);
  std::unique_ptr<mfbd::LinearDynamics> dynamics(const Vec& kc) const;  // K + diag(kc)
  dem::DemSystem& dem_;
  HexMesh mesh_;
  mfbd::Assembled asm_;
  mfbd::SpMat extra_c_;
  std::vector<char> fixed_;
  CouplingOptions o_;
  Surface surface_;
  int mesh_id_ = -1;
  std::unique_ptr<mfbd::LinearDynamics> fe_;     // the full body, or
  std::unique_ptr<mfbd::ModalDynamics> modal_;   // the reduced one (CouplingOptions::modes)
  std::function<Vec(double)> load_;
  Vec f_gravity_, f_dem_, zero_;  // zero_: the state before the first step
  // Interface stiffness and dashpots summed over the sub-cycle; the effective stiffness
  // K_c + C_c/Δt of the factorised matrix and of the last step; the mesh velocity of the last step.
  Vec kc_sum_, cc_sum_, kc_used_, kc_last_, vel_;
  TransferScratch transfer_scratch_;
  Vec kc_, cc_, f_interface_, F_, local_;  // this step's tangent, dashpots, interface force and load (kept to reuse their storage)
  Vec u0_, du_, uk_, fk_, sum_;    // the step's start and increment, a sub-step's displacement and nodal forces, their sum
  std::vector<dem::Vec3> x_, xv_;  // the surface's vertices and their velocities
  mfbd::SpMat C_;
  int refactorisations_ = 0;
  std::int64_t iterations_ = 0, direct_steps_ = 0, direct_dofs_ = 0, direct_fallbacks_ = 0;
  int last_iterations_ = 0, direct_dofs_max_ = 0;
  double w_dem_ = 0, w_fe_ = 0, wall_fe_ = 0, wall_dem_ = 0, wall_transfer_ = 0;
};

// One coupling step of several bodies on one DEM system (the sleepers of a bed): every body's
// MFBD step, then each DEM sub-step with every body's mesh in place and every body's loads
// collected after it. One body stepped alone is CoupledBody::step. The bodies must share the
// DEM system and the number of DEM steps per MFBD step.
void step_bodies(const std::vector<CoupledBody*>& bodies);

}  // namespace bedtwin::coupling
