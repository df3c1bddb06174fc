#pragma once
// Rails over the sleepers of a bed (docs/coupled-scene.md "Rails"): each rail an Euler–Bernoulli
// beam (mfbd::RailOnSupports, its deflection w down positive) joined at its rail seats by the rail
// pads, a spring k and a dashpot c, to the sleepers under it. A seat on a flexible sleeper acts on
// the sleeper's loading-plate nodes: its force is spread over them by the weights b (Σ b = 1, the
// nodal weights of a uniform pressure on the plate) and the seat's displacement is their
// work-conjugate bᵀu, so the pad does no work that the sleeper does not feel. A seat on a sleeper
// that is not flexible (a fixed rigid box of the bed) holds its end of the pad still.
//
// The rails and the sleepers are stepped apart (a partitioned scheme), each implicitly in its own
// part of the pads: the rail has k and c to ground at its seats, each sleeper k b bᵀ and c b bᵀ
// added to its matrices. What crosses is the pad's other end: per MFBD step the rails step first
// to t + Δt with the sleepers' seats predicted from t (z + Δt ż), then the sleepers step with the
// rails' seats at t + Δt (sleeper_load). The static state is that of the joined system exactly;
// the lag costs accuracy only in proportion to ω Δt, ω = √(k/m) of the pad on the lighter side
// (tests/coupling/test_rails.cpp measures it against the system solved as one).
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <memory>
#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

#include "solver/mfbd/model.h"
#include "solver/mfbd/rail.h"

namespace bedtwin::coupling {

struct RailSeat {
  int rail = 0;        // which rail (0, 1)
  double x = 0.0;      // along the rail, from the rail's start (m); must fall on a node
  int sleeper = -1;    // the flexible sleeper it joins (an index of the caller's), −1: a fixed sleeper
  std::vector<std::pair<int, double>> weights;  // the sleeper's vertical DOFs and their b (Σ = 1); empty when fixed
};

struct RailPad {
  double stiffness = 65e6;  // N/m per seat [literature: Zhai et al. 2004, the lumped rail pad]
  double damping = 75e3;    // N·s/m per seat [the same]
};

class TrackRails {
 public:
  // `rails` rails of `length` from x = 0, elements no longer than `max_element` and whole
  // divisions of every seat's position; `dt` the MFBD step; gravity (m/s², down) on the rails.
  TrackRails(const mfbd::RailSection& section, const RailPad& pad, int rails, double length, double max_element,
             std::vector<RailSeat> seats, double dt, const mfbd::AlphaParameters& integrator, double gravity);

  // The pads' own parts on flexible sleeper `sleeper`: k b bᵀ into its stiffness, c b bᵀ into
  // its damping (both full-size, before its first step). A body whose Rayleigh damping β K is
  // formed from the stiffness after this (CoupledBody) would give the pad β k b bᵀ more, a
  // dashpot to ground: `rayleigh_beta` takes it off again, so the pad's dashpot stays c.
  void add_seat_terms(int sleeper, mfbd::SpMat& K, mfbd::SpMat& C, double rayleigh_beta = 0.0) const;
  // One step of the rails to t + Δt; u[i], v[i]: flexible sleeper i's displacement and velocity at t.
  void step(const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v);
  // The pads' load on flexible sleeper `sleeper` that its matrices do not hold, b (k z_r + c ż_r)
  // with the rails' seats at time t (the rails' time, the one before it, or 0), added into F.
  void add_sleeper_load(int sleeper, double t, mfbd::Vec& F) const;
  // The pads' force on a flexible sleeper (N, down positive: k (z_s − z_r) + c (ż_s − ż_r) summed
  // over its seats) at the rails' time, for its displacement and velocity then.
  double seat_force(int sleeper, const mfbd::Vec& u, const mfbd::Vec& v) const;
  // The rail's deflection (m, down positive) at a seat, at the rails' time.
  double deflection(int seat) const;
  // Each seat's pad force on the rail (N, up positive) at the rails' time, fixed sleepers' too,
  // for sleeper displacements and velocities u, v at that time.
  std::vector<double> seat_forces(const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v) const;

  double time() const { return t_; }
  double dt() const { return dt_; }
  int rails() const { return static_cast<int>(rails_.size()); }
  int elements() const { return rails_.front().beam.nodes() - 1; }
  double mass() const;  // of all the rails (kg)
  const std::vector<RailSeat>& seats() const { return seats_; }

  nlohmann::json state() const;
  void restore(const nlohmann::json& st);

 private:
  struct Rail {
    mfbd::RailOnSupports beam;
    std::unique_ptr<mfbd::LinearDynamics> dyn;
    mfbd::Vec gravity;            // consistent nodal loads of the rail's weight
    mfbd::Vec u_prev, v_prev;     // the state one step back (a sleeper's first load is asked for at t)
  };
  double seat_z(const RailSeat& s, const mfbd::Vec& u) const;
  mfbd::Vec rail_load(int r, const std::vector<const mfbd::Vec*>& u, const std::vector<const mfbd::Vec*>& v) const;
  RailPad pad_;
  std::vector<RailSeat> seats_;
  std::vector<Rail> rails_;
  std::vector<int> seat_node_;
  double dt_, t_ = 0.0, t_prev_ = 0.0;
};

}  // namespace bedtwin::coupling
