// Rails over flexible sleepers (solver/coupling/rails.h), stepped apart from the sleepers,
// against the same track solved as one system: three type III sleepers (hex8, guided) on a
// Winkler bed under their bottoms, two CHN60 rails on the rail pads of Zhai et al. (65 MN/m,
// 75 kN·s/m) at 600 mm, the middle sleeper loaded on its plates as an actuator loads it.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "solver/coupling/rails.h"
#include "solver/coupling/verification.h"

namespace bedtwin::coupling {
namespace {

// The study's mesh at 8 DEM steps per MFBD step of 8 µs: 64 µs (ω Δt = 0.09 for the pad on the
// rail's 36 kg a bay). Bounds: 1 % of each seat's motion at 64 µs, and the error at 32 µs at most
// 0.6 of it (a scheme one step late is first order).
TEST(Rails, SteppedApartFollowTheTrackSolvedAsOne) {
  const RailsDeviation a = rails_against_joined(64e-6, 0.15), b = rails_against_joined(32e-6, 0.15);
  EXPECT_LT(a.loaded, 0.01);
  EXPECT_LT(a.neighbour, 0.01);
  EXPECT_LT(a.rail, 0.01);
  EXPECT_LT(b.loaded, 0.6 * a.loaded);
  EXPECT_LT(b.neighbour, 0.6 * a.neighbour);
  // The rails carry load to the neighbours: the unloaded sleeper moves by more than a tenth of
  // the loaded one (its bed alone would leave it still but for its weight).
  EXPECT_GT(a.neighbour_peak, 0.1 * a.loaded_peak);
  std::printf("[ measured ] 64 us: loaded %.3g, neighbour %.3g, rail %.3g; 32 us: %.3g, %.3g, %.3g; peaks %.4g / %.4g mm\n",
              a.loaded, a.neighbour, a.rail, b.loaded, b.neighbour, b.rail, 1e3 * a.loaded_peak, 1e3 * a.neighbour_peak);
}

// A body that forms its Rayleigh damping β K after the seats are in K (CoupledBody) keeps the
// pad's dashpot at c: C_Rayleigh(K + k b bᵀ) + the seat terms = C_Rayleigh(K) + c b bᵀ.
TEST(Rails, TheSeatsDashpotIsThePadsUnderRayleighDamping) {
  const mfbd::RailSection sec;
  const RailPad pad;
  const auto p = mfbd::AlphaParameters::newmark_average_acceleration();
  const int n = 12;
  const std::vector<RailSeat> seats = {{0, 0.3, 0, {{2, 0.25}, {5, 0.75}}}, {0, 0.9, -1, {}}};
  const TrackRails rails(sec, pad, 1, 1.2, 0.1, seats, 1e-4, p, 9.81);
  mfbd::SpMat K(n, n), M(n, n), C(n, n);
  for (int i = 0; i < n; ++i) K.coeffRef(i, i) = 1e8 * (1 + i), M.coeffRef(i, i) = 10.0;
  const double beta = 2e-3;  // β k = 1.3e5 N·s/m, more than the pad's own 7.5e4
  const mfbd::SpMat before = mfbd::rayleigh(M, K, 0.0, beta);
  rails.add_seat_terms(0, K, C, beta);
  const Eigen::MatrixXd total = Eigen::MatrixXd(mfbd::rayleigh(M, K, 0.0, beta) + C) - Eigen::MatrixXd(before);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  b(2) = 0.25, b(5) = 0.75;
  EXPECT_LT((total - pad.damping * b * b.transpose()).norm(), 1e-9 * pad.damping);
  const Eigen::MatrixXd dk = Eigen::MatrixXd(K) - Eigen::MatrixXd(Eigen::VectorXd(Eigen::VectorXd::LinSpaced(n, 1, n) * 1e8).asDiagonal());
  EXPECT_LT((dk - pad.stiffness * b * b.transpose()).norm(), 1e-9 * pad.stiffness);
  mfbd::SpMat small(3, 3), small_c(3, 3);  // the seat's DOF 5 is not on a body of three
  EXPECT_THROW(rails.add_seat_terms(0, small, small_c), std::invalid_argument);
}

// Bad rails are refused: seats off a common grid, one seat on a rail, a pad without stiffness.
TEST(Rails, BadInputIsRefused) {
  const mfbd::RailSection sec;
  const auto p = mfbd::AlphaParameters::newmark_average_acceleration();
  const std::vector<RailSeat> two = {{0, 0.3, -1, {}}, {0, 0.9, -1, {}}};
  EXPECT_NO_THROW(TrackRails(sec, RailPad{}, 1, 1.2, 0.1, two, 1e-4, p, 9.81));
  EXPECT_THROW(TrackRails(sec, RailPad{}, 1, 1.2, 0.1, {{0, 0.3, -1, {}}}, 1e-4, p, 9.81), std::invalid_argument);
  EXPECT_THROW(TrackRails(sec, RailPad{0.0, 1.0}, 1, 1.2, 0.1, two, 1e-4, p, 9.81), std::invalid_argument);
  EXPECT_THROW(TrackRails(sec, RailPad{}, 1, 1.2, 0.1, {{0, 0.3, -1, {}}, {0, 0.3 + 1.0 / 3e4 * M_PI, -1, {}}}, 1e-4, p, 9.81),
               std::invalid_argument);
  EXPECT_THROW(TrackRails(sec, RailPad{}, 1, 1.2, 0.1, {{0, 0.3, 0, {{2, 0.5}}}, {0, 0.9, -1, {}}}, 1e-4, p, 9.81), std::invalid_argument);
}

}  // namespace
}  // namespace bedtwin::coupling
