// Rails as Euler–Bernoulli beams on discrete supports (solver/mfbd/rail.h) against closed forms:
// the simply supported beam's deflection and frequencies, Hetényi's beam on a Winkler
// foundation, and Zimmermann's continuous approximation of a rail on sleepers.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "solver/mfbd/beam_theory.h"
#include "solver/mfbd/model.h"
#include "solver/mfbd/rail.h"

namespace bedtwin::mfbd {
namespace {

// Rigid motions store no energy; a translation carries the element's mass.
TEST(Rail, ElementMatricesKeepRigidMotionsAndMass) {
  const double EI = 6.6e6, m = 60.64, L = 0.3;
  const Eigen::Matrix4d k = beam_stiffness(EI, L), M = beam_consistent_mass(m, L);
  const Eigen::Vector4d translate(1, 0, 1, 0), rotate(-L / 2, 1, L / 2, 1);
  EXPECT_LT((k * translate).norm(), 1e-9 * EI);
  EXPECT_LT((k * rotate).norm(), 1e-9 * EI);
  EXPECT_NEAR(translate.dot(M * translate), m * L, 1e-12 * m * L);
  // Rotary inertia of the consistent mass about the centre: m L³/12 of the cubic's rigid rotation.
  EXPECT_NEAR(rotate.dot(M * rotate), m * L * L * L / 12.0, 1e-12 * m * L * L * L);
}

// Two stiff supports at the ends: w = P a² b² / (3 EI L) under the load (exact for nodal loads,
// whatever the element count), and the supports carry P b / L and P a / L.
TEST(Rail, SimplySupportedDeflectionIsExact) {
  const RailSection s;
  const double L = 3.0, P = 1e5;
  for (int elements : {3, 12, 30}) {
    const RailOnSupports rail(s, L, elements, {{0.0, 1e16}, {L, 1e16}});
    const double a = L / 3.0, b = L - a;
    const Eigen::VectorXd u = rail.static_deflection({{a, P}});
    EXPECT_NEAR(u(RailOnSupports::w_dof(rail.node_at(a))), P * a * a * b * b / (3 * s.EI() * L), 1e-8 * P * L * L * L / s.EI())
        << elements;
    const auto r = rail.support_forces(u);
    EXPECT_NEAR(r[0], P * b / L, 1e-6 * P);
    EXPECT_NEAR(r[1], P * a / L, 1e-6 * P);
  }
}

// Free vibration of the simply supported rail: f_n = (nπ/L)² √(EI/m) / 2π. Consistent-mass Hermite
// elements converge as h⁴ from above; 40 elements: within 1e-4 for the first three.
TEST(Rail, SimplySupportedFrequencies) {
  const RailSection s;
  const double L = 4.8;
  const RailOnSupports rail(s, L, 40, {{0.0, 1e15}, {L, 1e15}});
  const Modes modes = lowest_modes(rail.K(), rail.M(), 3, -1.0);
  const Eigen::VectorXd f = modes.frequency_hz();
  for (int n = 1; n <= 3; ++n) {
    const double exact = std::pow(n * std::numbers::pi / L, 2) * std::sqrt(s.EI() / s.mass_per_m) / (2 * std::numbers::pi);
    EXPECT_GE(f(n - 1), exact * (1 - 1e-9)) << n;  // from above
    EXPECT_NEAR(f(n - 1), exact, 1e-4 * exact) << n;
  }
}

// Supports every 50 mm of the stiffness a continuous foundation k gives them (half at the ends)
// behave as that foundation: Hetényi's finite free–free beam on a Winkler bed (beam_theory.h)
// under a point load, within 0.5 % of the deflection under the load (β a = 0.07).
TEST(Rail, DenseSupportsAreAWinklerFoundation) {
  const RailSection s;
  const double L = 12.0, a = 0.05, k = 65e6 / 0.6, P = 1e5, x0 = 5.0;
  std::vector<RailSupport> sup;
  for (int i = 0; i <= static_cast<int>(std::lround(L / a)); ++i) sup.push_back({i * a, k * a * (i == 0 || i * a > L - 1e-9 ? 0.5 : 1.0)});
  const RailOnSupports rail(s, L, static_cast<int>(std::lround(L / a)), sup);
  const Eigen::VectorXd u = rail.static_deflection({{x0, P}});
  const WinklerBeam ref(s.EI(), k, L, {x0}, {P});
  const double w0 = ref.deflection(x0);
  for (double x : {0.0, 3.0, 4.5, 5.0, 5.5, 6.0, 7.0, 12.0})
    EXPECT_NEAR(u(RailOnSupports::w_dof(rail.node_at(x))), ref.deflection(x), 5e-3 * w0) << "x = " << x;
}

// The CHN60 rail on rail pads of 65 MN/m at the study's 600 mm spacing, a wheel load over one
// sleeper: against Zimmermann's continuous approximation (β a = 0.85): deflection and the loaded
// support's share within 1 % (measured: both 0.5 % below it, 0.653 mm and 42.4 % of the load
// against 0.656 mm and 42.7 %). The shares of all supports add up to the load.
TEST(Rail, ATrackOnSleepersAgainstZimmermann) {
  const RailSection s;
  const double a = 0.6, k = 65e6, P = 1e5;
  const int bays = 30;
  std::vector<RailSupport> sup;
  for (int i = 0; i <= bays; ++i) sup.push_back({i * a, k, 75e3});
  const double x0 = 15 * a;
  const RailOnSupports coarse(s, bays * a, bays, sup), fine(s, bays * a, 6 * bays, sup);
  const Eigen::VectorXd uc = coarse.static_deflection({{x0, P}}), uf = fine.static_deflection({{x0, P}});
  const ZimmermannRail z(s.EI(), k, a);
  const double w0 = uf(RailOnSupports::w_dof(fine.node_at(x0)));
  EXPECT_NEAR(w0, uc(RailOnSupports::w_dof(coarse.node_at(x0))), 1e-9 * w0);  // nodal exactness
  EXPECT_NEAR(w0, P * z.deflection_per_N, 0.01 * w0);
  const auto r = fine.support_forces(uf);
  EXPECT_NEAR(r[15] / P, z.support_share, 0.01 * z.support_share);
  double sum = 0;
  for (double f : r) sum += f;
  EXPECT_NEAR(sum, P, 1e-9 * P);
  EXPECT_EQ(fine.C().nonZeros(), bays + 1);  // the pads' dashpots
}

TEST(Rail, BadInputIsRefused) {
  const RailSection s;
  EXPECT_THROW(RailOnSupports(s, 1.0, 10, {{0.05, 1e7}}), std::invalid_argument);   // not a node
  EXPECT_THROW(RailOnSupports(s, 1.0, 10, {{0.0, -1.0}}), std::invalid_argument);   // negative stiffness
  EXPECT_THROW(RailOnSupports(s, 0.0, 10, {}), std::invalid_argument);
  const RailOnSupports one(s, 1.0, 10, {{0.5, 1e7}});
  EXPECT_THROW(one.static_deflection({{0.2, 1e3}}), std::runtime_error);  // one support: a mechanism
}

}  // namespace
}  // namespace bedtwin::mfbd
