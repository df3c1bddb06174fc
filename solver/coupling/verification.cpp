#include "solver/coupling/verification.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>

#include "solver/coupling/rails.h"
#include "solver/mfbd/mesh.h"
#include "solver/mfbd/model.h"

namespace bedtwin::coupling {

namespace {

using mfbd::SpMat;
using mfbd::Vec;

struct Track {
  static constexpr int kSleepers = 3;
  static constexpr double kSpacing = 0.6, kOverhang = 0.3, kBed = 100e6 /* N/m per sleeper */, kBedDamping = 60e3;
  mfbd::HexMesh mesh;
  mfbd::Assembled body;
  SpMat C;                    // the sleeper's own damping and the bed's dashpots
  std::vector<char> fixed;    // guided: only z free
  std::vector<int> plate[2];  // top nodes at the two rail seats
  Vec gravity;
  int n = 0;
  Track() {
    mfbd::SleeperGeometry g;
    g.nx = 16, g.ny = 2, g.nz = 2;
    mesh = mfbd::sleeper_mesh(g);
    body = mfbd::assemble(mesh, {mfbd::Elastic{}});
    n = static_cast<int>(body.K.rows());
    fixed.assign(static_cast<std::size_t>(n), 0);
    for (int i = 0; i < n; i += 3) fixed[static_cast<std::size_t>(i)] = fixed[static_cast<std::size_t>(i) + 1] = 1;
    const auto bottom = mfbd::bottom_tributary_areas(mesh, 0.0);
    double area = 0;
    for (const auto& [i, a] : bottom) area += a;
    SpMat Cb(n, n);
    for (const auto& [i, a] : bottom) {
      mfbd::add_ground_spring(body.K, 3 * i + 2, kBed * a / area);
      Cb.coeffRef(3 * i + 2, 3 * i + 2) += kBedDamping * a / area;
    }
    C = mfbd::rayleigh(body.M, body.K, 0.0, 1e-5) + Cb;
    for (int i = 0; i < static_cast<int>(mesh.nodes.size()); ++i) {
      const auto& x = mesh.nodes[static_cast<std::size_t>(i)];
      if (std::abs(x.z() - mfbd::sleeper_section(g, x.x()).height) > 1e-9) continue;
      for (int s = 0; s < 2; ++s)
        if (std::abs(x.x() - (s == 0 ? -g.rail_seat_x : g.rail_seat_x)) <= 0.1) plate[s].push_back(i);
    }
    Vec gz = Vec::Zero(n);
    for (int i = 2; i < n; i += 3) gz(i) = -9.81;
    gravity = body.M * gz;
  }
  std::vector<RailSeat> seats() const {
    std::vector<RailSeat> out;
    for (int k = 0; k < kSleepers; ++k)
      for (int r = 0; r < 2; ++r) {
        RailSeat s{r, kOverhang + kSpacing * k, k, {}};
        for (int i : plate[r]) s.weights.push_back({3 * i + 2, 1.0 / static_cast<double>(plate[r].size())});
        out.push_back(s);
      }
    return out;
  }
  double length() const { return 2 * kOverhang + kSpacing * (kSleepers - 1); }
  // The actuator's force on the middle sleeper: ramped in over 20 ms, then 50 ± 50 kN at 10 Hz.
  static double force(double t) { return std::min(1.0, t / 0.02) * 5e4 * (1 - std::cos(2 * std::numbers::pi * 10 * t)) + 0.0; }
  Vec plate_load(double P) const {
    Vec F = Vec::Zero(n);
    for (const auto& p : plate)
      for (int i : p) F(3 * i + 2) -= 0.5 * P / static_cast<double>(p.size());
    return F;
  }
};

// The track as one system: the sleepers' DOFs in turn, then each rail's; the pads' k (z_s + w_r)²/2
// and c (ż_s + ẇ_r)²/2 coupling them.
struct Joined {
  std::unique_ptr<mfbd::LinearDynamics> dyn;
  Vec gravity;
  int n_rail = 0;
  Joined(const Track& tr, const mfbd::RailSection& sec, const RailPad& pad, int elements, double dt, const mfbd::AlphaParameters& p) {
    const mfbd::RailOnSupports beam(sec, tr.length(), elements, {});
    n_rail = beam.dofs();
    const int N = Track::kSleepers * tr.n + 2 * n_rail;
    std::vector<Eigen::Triplet<double>> tk, tm, tc;
    const auto add = [](std::vector<Eigen::Triplet<double>>& t, const SpMat& A, int off) {
      for (int k = 0; k < A.outerSize(); ++k)
        for (SpMat::InnerIterator it(A, k); it; ++it) t.emplace_back(off + static_cast<int>(it.row()), off + static_cast<int>(it.col()), it.value());
    };
    for (int s = 0; s < Track::kSleepers; ++s) {
      add(tk, tr.body.K, s * tr.n), add(tm, tr.body.M, s * tr.n), add(tc, tr.C, s * tr.n);
    }
    for (int r = 0; r < 2; ++r) {
      const int off = Track::kSleepers * tr.n + r * n_rail;
      add(tk, beam.K(), off), add(tm, beam.M(), off);
    }
    for (const RailSeat& s : tr.seats()) {
      std::vector<std::pair<int, double>> a = {{Track::kSleepers * tr.n + s.rail * n_rail + mfbd::RailOnSupports::w_dof(beam.node_at(s.x)), 1.0}};
      for (const auto& [d, b] : s.weights) a.push_back({s.sleeper * tr.n + d, b});
      for (const auto& [i, bi] : a)
        for (const auto& [j, bj] : a) tk.emplace_back(i, j, pad.stiffness * bi * bj), tc.emplace_back(i, j, pad.damping * bi * bj);
    }
    SpMat K(N, N), M(N, N), C(N, N);
    K.setFromTriplets(tk.begin(), tk.end()), M.setFromTriplets(tm.begin(), tm.end()), C.setFromTriplets(tc.begin(), tc.end());
    std::vector<char> fixed(static_cast<std::size_t>(N), 0);
    gravity = Vec::Zero(N);
    for (int s = 0; s < Track::kSleepers; ++s) {
      for (int i = 0; i < tr.n; ++i) fixed[static_cast<std::size_t>(s * tr.n + i)] = tr.fixed[static_cast<std::size_t>(i)];
      gravity.segment(s * tr.n, tr.n) = tr.gravity;
    }
    Vec ones = Vec::Zero(n_rail);
    for (int i = 0; i < beam.nodes(); ++i) ones(mfbd::RailOnSupports::w_dof(i)) = 1.0;
    for (int r = 0; r < 2; ++r) gravity.segment(Track::kSleepers * tr.n + r * n_rail, n_rail) = 9.81 * (beam.M() * ones);
    dyn = std::make_unique<mfbd::LinearDynamics>(M, C, K, fixed, dt, p);
    dyn->set_state(Vec::Zero(N), Vec::Zero(N), load(tr, 0.0));
  }
  Vec load(const Track& tr, double t) const {
    Vec F = gravity;
    F.segment(tr.n, tr.n) += tr.plate_load(Track::force(t));  // the middle sleeper
    return F;
  }
};

// The middle sleeper's seat and the rail over it, both ways, over 0.15 s (1.5 load cycles) at the
// MFBD step of the study's mesh in the coupled examples and at half of it. Measured: the largest
// difference of the loaded sleeper's seat and of the first sleeper's seat (the one the rail lifts
// and pushes) from the joined solution, relative to each one's largest motion.
}  // namespace

RailsDeviation rails_against_joined(double dt, double duration) {
  const Track tr;
  const mfbd::RailSection sec;
  const RailPad pad;
  const auto p = mfbd::AlphaParameters::newmark_average_acceleration();
  TrackRails rails(sec, pad, 2, tr.length(), 0.1, tr.seats(), dt, p, 9.81);
  const Joined joined(tr, sec, pad, rails.elements(), dt, p);
  std::vector<std::unique_ptr<mfbd::LinearDynamics>> sl;
  for (int s = 0; s < Track::kSleepers; ++s) {
    SpMat K = tr.body.K, C = tr.C;
    rails.add_seat_terms(s, K, C);
    sl.push_back(std::make_unique<mfbd::LinearDynamics>(tr.body.M, C, K, tr.fixed, dt, p));
    Vec F0 = tr.gravity + (s == 1 ? tr.plate_load(Track::force(0.0)) : Vec::Zero(tr.n));
    rails.add_sleeper_load(s, 0.0, F0);
    sl.back()->set_state(Vec::Zero(tr.n), Vec::Zero(tr.n), F0);
  }
  const auto seat = [&](const Vec& u, int r) {
    double z = 0;
    for (int i : tr.plate[r]) z += u(3 * i + 2) / static_cast<double>(tr.plate[r].size());
    return z;
  };
  const mfbd::RailOnSupports beam(sec, tr.length(), rails.elements(), {});
  const int middle_w = Track::kSleepers * tr.n + mfbd::RailOnSupports::w_dof(beam.node_at(Track::kOverhang + Track::kSpacing));
  RailsDeviation run;
  double d_loaded = 0, d_neighbour = 0, d_rail = 0, rail_peak = 0;
  const int steps = static_cast<int>(std::lround(duration / dt));
  for (int k = 1; k <= steps; ++k) {
    std::vector<const Vec*> u, v;
    for (const auto& s : sl) u.push_back(&s->u()), v.push_back(&s->v());
    rails.step(u, v);
    const double t = rails.time();
    for (int s = 0; s < Track::kSleepers; ++s) {
      Vec F = tr.gravity + (s == 1 ? tr.plate_load(Track::force(t)) : Vec::Zero(tr.n));
      rails.add_sleeper_load(s, t, F);
      sl[static_cast<std::size_t>(s)]->step(F);
    }
    joined.dyn->step(joined.load(tr, t));
    const Vec& J = joined.dyn->u();
    const double zl = seat(J.segment(tr.n, tr.n), 1), zn = seat(J.segment(0, tr.n), 1), wr = J(middle_w);
    run.loaded_peak = std::max(run.loaded_peak, std::abs(zl));
    run.neighbour_peak = std::max(run.neighbour_peak, std::abs(zn));
    rail_peak = std::max(rail_peak, std::abs(wr));
    d_loaded = std::max(d_loaded, std::abs(seat(sl[1]->u(), 1) - zl));
    d_neighbour = std::max(d_neighbour, std::abs(seat(sl[0]->u(), 1) - zn));
    // Seat 2 (from 0) is the middle sleeper's on rail 0 (seats go sleeper by sleeper, rail 0 then 1).
    d_rail = std::max(d_rail, std::abs(rails.deflection(2) - wr));
  }
  run.loaded = d_loaded / run.loaded_peak;
  run.neighbour = d_neighbour / run.neighbour_peak;
  run.rail = d_rail / rail_peak;
  return run;
}


std::vector<verify::Case> verification_cases() {
  return {{"coupling/rails", [] {
    // At the MFBD step of the study's mesh in the coupled examples (8 DEM steps of 8 µs: ω Δt =
    // 0.09 for the pad on a 0.6 m bay of rail): within 1 % of each seat's motion (the suite's
    // Rails.SteppedApartFollowTheTrackSolvedAsOne checks the order too).
    const RailsDeviation a = rails_against_joined(64e-6, 0.15);
    const std::string ref = "rails stepped apart from three sleepers vs the track solved as one, 64 us: largest difference / largest motion";
    return std::vector<verify::Result>{
        verify::absolute("coupling/rails/loaded_seat", ref + ", the loaded sleeper's seat", 0.0, a.loaded, 0.01),
        verify::absolute("coupling/rails/neighbour_seat", ref + ", the unloaded neighbour's seat", 0.0, a.neighbour, 0.01),
        verify::absolute("coupling/rails/rail", ref + ", the rail over the load", 0.0, a.rail, 0.01)};
  }}};
}

}  // namespace bedtwin::coupling
