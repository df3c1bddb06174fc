// The modal body (free-interface modes with a static correction) against the full body.
#include <gtest/gtest.h>

#include <random>

#include "solver/mfbd/modal.h"

namespace bedtwin::mfbd {
namespace {

const Elastic kC60{36e9, 0.2, 2500.0};

HexMesh coarse_sleeper() {  // a type III sleeper of 12 × 3 × 2 elements (156 nodes)
  SleeperGeometry g;
  g.nx = 12;
  g.ny = 3;
  g.nz = 2;
  return sleeper_mesh(g);
}

std::vector<char> guided(int n) {  // vertical motion only, as the coupled scenes hold a sleeper
  std::vector<char> f(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; i += 3) f[static_cast<std::size_t>(i)] = f[static_cast<std::size_t>(i) + 1] = 1;
  return f;
}

// The bottom nodes' vertical DOFs, each with a random spring of 10–100 MN/m or none (a third
// none), step by step: a contact interface whose contacts come and go.
std::vector<Vec> interface_history(const HexMesh& m, int steps, unsigned seed, int dofs = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ks(1e7, 1e8), u01(0, 1);
  const int n = 3 * static_cast<int>(m.nodes.size());
  std::vector<Vec> dk(static_cast<std::size_t>(steps), Vec::Zero(n));
  for (auto& k : dk)
    for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i)
      if (m.nodes[static_cast<std::size_t>(i)].z() < 1e-9 && u01(rng) > 1.0 / 3.0)
        for (int d = 3 - dofs; d < 3; ++d) k(3 * i + d) = ks(rng);
  return dk;
}

double relative(const Vec& a, const Vec& b) { return (a - b).norm() / b.norm(); }

// With every mode kept the static correction is empty and the modal body is the full body: the
// unheld coarse sleeper (six rigid modes), 150 generalized-α steps under a spread load and a
// local load on the bottom nodes, with an interface that changes every step on all three DOFs
// of the bottom nodes and the stored last load shifted every step, against
// LinearDynamics::step_direct (itself checked against the body refactorised every step).
TEST(Modal, AllModesAreTheFullBody) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  const auto p = AlphaParameters::from_rho_inf(0.5);
  const double dt = 1e-5;
  const SpMat C = rayleigh(a.M, a.K, 20.0, 1e-5);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> f(-1e3, 1e3);
  Vec spread(n);
  for (int i = 0; i < n; ++i) spread(i) = f(rng);
  const auto dk = interface_history(m, 150, 9, 3);
  LinearDynamics full(a.M, C, a.K, {}, dt, p);
  ModalDynamics modal(a.M, C, a.K, {}, dt, n, p);
  full.set_state(Vec::Zero(n), Vec::Zero(n), spread);
  modal.set_state(Vec::Zero(n), Vec::Zero(n), spread);
  for (const Vec& k : dk) {
    Vec local = Vec::Zero(n), shift = Vec::Zero(n);
    for (int i = 0; i < n; ++i)
      if (k(i) > 0) local(i) = f(rng), shift(i) = 0.1 * f(rng);
    // The stored last load shifted as a coupled body shifts it when its tangent moves.
    full.shift_last_load(shift);
    modal.shift_last_load(shift);
    ASSERT_TRUE(full.step_direct(spread + local, k));
    ASSERT_TRUE(modal.step(spread, local, k));
  }
  EXPECT_GT(modal.last_dofs(), 60);
  EXPECT_LT(relative(modal.u(), full.u()), 1e-9);
  EXPECT_LT(relative(modal.v(), full.v()), 1e-8);
  EXPECT_LT(relative(modal.a(), full.a()), 1e-8);
}

// Few modes with the static correction are exact in the static limit: the guided sleeper on a
// Winkler bed (springs on its bottom nodes, through the interface), loaded at the rail seats and
// by point loads on its bottom and on its sides (DOFs without a spring), heavily damped, settles
// to the static answer of the full body, (K + k) u = F. The modes alone (a Rayleigh–Ritz answer
// on the same four modes) miss it. On the coarse sleeper (156 free DOFs, dense eigensolver) and
// on a longer mesh of 732 (Lanczos).
TEST(Modal, FewModesWithTheStaticCorrectionAreStaticallyExact) {
  for (const int nx : {12, 60}) {
    SleeperGeometry geo;
    geo.nx = nx;
    geo.ny = 3;
    geo.nz = 2;
    const HexMesh m = sleeper_mesh(geo);
    const Assembled a = assemble(m, {kC60});
    const int n = static_cast<int>(a.K.rows());
    const std::vector<char> fixed = guided(n);
    Vec k = Vec::Zero(n), spread = Vec::Zero(n), local = Vec::Zero(n);
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> ks(1e7, 1e8), f(1e3, 5e3);
    int seats = 0, sides = 0;
    for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
      const Vec3& x = m.nodes[static_cast<std::size_t>(i)];
      const Section sec = sleeper_section(geo, x.x());
      if (x.z() < 1e-9) {
        k(3 * i + 2) = ks(rng);
        if (i % 5 == 0) local(3 * i + 2) = -f(rng);
      } else if (x.z() < sec.height - 1e-9 && i % 7 == 0) {
        local(3 * i + 2) = f(rng);  // on a side or inside: no spring there
        ++sides;
      }
      if (x.z() > sec.height - 1e-9 && std::abs(std::abs(x.x()) - 0.754) < 0.12) {
        spread(3 * i + 2) = -2e4;
        ++seats;
      }
    }
    ASSERT_GT(seats, 4);
    ASSERT_GT(sides, 2);
    SpMat Kk = a.K;
    for (int i = 0; i < n; ++i)
      if (k(i) > 0) Kk.coeffRef(i, i) += k(i);
    const Vec exact = solve_static(Kk, spread + local, fixed);
    // Critically damped about the body's heave on its springs and beyond: C = αM + βK.
    const SpMat C = rayleigh(a.M, a.K, 3000.0, 1e-4);
    ModalDynamics modal(a.M, C, a.K, fixed, 1e-4, 4);
    modal.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    for (int s = 0; s < 3000; ++s) ASSERT_TRUE(modal.step(spread, local, k));
    EXPECT_LT(relative(modal.u(), exact), 1e-9) << nx;
    EXPECT_GT(modal.cached_columns(), modal.last_dofs()) << nx;  // the side loads' columns too
    // The four modes alone: u = Φ (Φᵀ(K + k)Φ)⁻¹ Φᵀ F.
    std::vector<int> free;
    for (int i = 0; i < n; ++i)
      if (!fixed[static_cast<std::size_t>(i)]) free.push_back(i);
    const SpMat Kf = restrict_matrix(Kk, free, n), Mf = restrict_matrix(a.M, free, n);
    const Eigen::MatrixXd Kd(restrict_matrix(a.K, free, n)), Md(Mf);
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kd, Md);
    const Eigen::MatrixXd phi = es.eigenvectors().leftCols(4);
    Vec Ff(static_cast<Eigen::Index>(free.size()));
    for (std::size_t j = 0; j < free.size(); ++j) Ff(static_cast<Eigen::Index>(j)) = (spread + local)(free[j]);
    const Vec ritz_f = phi * (phi.transpose() * Kf * phi).ldlt().solve(phi.transpose() * Ff);
    Vec ritz = Vec::Zero(n);
    for (std::size_t j = 0; j < free.size(); ++j) ritz(free[j]) = ritz_f(static_cast<Eigen::Index>(j));
    EXPECT_GT(relative(ritz, exact), 1e-2) << nx;
  }
}

// Few modes follow the full body in time: the guided sleeper under gravity and a 10 Hz load at
// the rail seats on an interface of contacts that come and go (a 10–100 MN/m spring on a bottom
// node switched on or off with probability 0.02 a step: 5 ms on average, as stones under a
// sleeper do), 2000 steps of 0.1 ms. The bottom nodes' mean displacement with 20 modes stays
// within 0.5 % of its peak of the full body's (measured 0.16 %), and more modes come nearer.
TEST(Modal, FewModesFollowTheFullBody) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  const std::vector<char> fixed = guided(n);
  const SpMat C = rayleigh(a.M, a.K, 20.0, 2e-6);
  const double dt = 1e-4;
  Vec shape = Vec::Zero(n), gravity = Vec::Zero(n);
  std::vector<int> bottom;
  for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i) {
    const Vec3& x = m.nodes[static_cast<std::size_t>(i)];
    if (x.z() < 1e-9) bottom.push_back(i);
    if (x.z() > sleeper_section(SleeperGeometry{}, x.x()).height - 1e-9 && std::abs(std::abs(x.x()) - 0.754) < 0.12)
      shape(3 * i + 2) = -1.0;
  }
  for (int i = 2; i < n; i += 3) gravity(i) = -9.81;
  gravity = a.M * gravity;
  shape *= 5e4 / -shape.sum();
  std::vector<Vec> dk(2000, Vec::Zero(n));
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> ks(1e7, 1e8), u01(0, 1);
  Vec now = Vec::Zero(n);
  for (int i : bottom) now(3 * i + 2) = u01(rng) > 1.0 / 3.0 ? ks(rng) : 0.0;
  for (auto& k : dk) {
    for (int i : bottom)
      if (u01(rng) < 0.02) now(3 * i + 2) = now(3 * i + 2) > 0 ? 0.0 : ks(rng);
    k = now;
  }
  auto mean_z = [&](const Vec& u) {
    double s = 0;
    for (int i : bottom) s += u(3 * i + 2);
    return s / static_cast<double>(bottom.size());
  };
  double worst[2] = {0, 0}, peak = 0;
  for (const int modes : {20, 80}) {
    LinearDynamics full(a.M, C, a.K, fixed, dt);
    ModalDynamics modal(a.M, C, a.K, fixed, dt, modes);
    full.set_state(Vec::Zero(n), Vec::Zero(n), gravity);
    modal.set_state(Vec::Zero(n), Vec::Zero(n), gravity);
    for (int s = 0; s < 2000; ++s) {
      const double t = (s + 1) * dt;
      const Vec spread = gravity + (0.5 * (1 - std::cos(2 * M_PI * 10 * t))) * shape;
      ASSERT_TRUE(full.step_direct(spread, dk[static_cast<std::size_t>(s)]));
      ASSERT_TRUE(modal.step(spread, Vec(), dk[static_cast<std::size_t>(s)]));
      worst[modes == 80] = std::max(worst[modes == 80], std::abs(mean_z(modal.u()) - mean_z(full.u())));
      peak = std::max(peak, std::abs(mean_z(full.u())));
    }
    EXPECT_EQ(modal.spread_shapes(), 2);  // gravity and the plates
    EXPECT_EQ(modal.spread_solves(), 0);
  }
  EXPECT_GT(peak, 1e-4);
  EXPECT_LT(worst[0], 5e-3 * peak) << worst[0] << " of " << peak;
  EXPECT_LT(worst[1], 0.5 * worst[0]) << worst[1] << " against " << worst[0];
}

// The modes left out keep their damping as a Kelvin body: under stiffness-proportional damping
// C = βK (a pad's own loss, β = 3.2e-4 s) the modes above 2/β are overdamped and creep with time
// constant β. The guided coarse sleeper on a Winkler bed, a step load on one bottom node: its
// displacement over the first 300 steps of 10 µs with 12 modes and τ = β follows the full body's
// within 2 % of its final value (measured 0.8 %); with τ = 0 (the quasi-static answer) it
// jumps ahead (measured 45 %).
TEST(Modal, ResidualDampingFollowsTheFullBody) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  const std::vector<char> fixed = guided(n);
  const double beta = 0.2 / (2 * M_PI * 100), dt = 1e-5;
  const SpMat C = rayleigh(a.M, a.K, 0.0, beta);
  Vec k = Vec::Zero(n), local = Vec::Zero(n);
  int loaded = -1;
  for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i)
    if (m.nodes[static_cast<std::size_t>(i)].z() < 1e-9) {
      k(3 * i + 2) = 5e7;
      if (loaded < 0 && std::abs(m.nodes[static_cast<std::size_t>(i)].x()) < 0.15) loaded = 3 * i + 2;
    }
  ASSERT_GE(loaded, 0);
  local(loaded) = 1e4;
  LinearDynamics full(a.M, C, a.K, fixed, dt);
  full.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  std::vector<double> ref;
  for (int s = 0; s < 300; ++s) {
    ASSERT_TRUE(full.step_direct(local, k));
    ref.push_back(full.u()(loaded));
  }
  double err[2] = {0, 0};
  for (const int with_tau : {0, 1}) {
    ModalDynamics modal(a.M, C, a.K, fixed, dt, 12, AlphaParameters::newmark_average_acceleration(), with_tau ? beta : 0.0);
    modal.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    for (int s = 0; s < 300; ++s) {
      ASSERT_TRUE(modal.step(Vec::Zero(n), local, k));
      err[with_tau] = std::max(err[with_tau], std::abs(modal.u()(loaded) - ref[static_cast<std::size_t>(s)]));
    }
  }
  const double final = std::abs(ref.back());
  std::printf("residual damping: worst %.4g of %.4g with tau, %.4g without\n", err[1], final, err[0]);
  EXPECT_GT(final, 1e-5);
  EXPECT_LT(err[1], 0.02 * final);
  EXPECT_GT(err[0], 3 * err[1]);
}

// A modal body saved and restored continues bit for bit, with its column cache empty.
TEST(Modal, ARestoredBodyContinuesBitForBit) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  const SpMat C = rayleigh(a.M, a.K, 20.0, 2e-6);
  const auto dk = interface_history(m, 100, 23);
  Vec spread = Vec::Zero(n);
  for (int i = 2; i < n; i += 3) spread(i) = -9.81;
  spread = a.M * spread;
  const auto p = AlphaParameters::hht(-0.1);
  ModalDynamics one(a.M, C, a.K, guided(n), 1e-4, 12, p);
  one.set_state(Vec::Zero(n), Vec::Zero(n), spread);
  for (int s = 0; s < 50; ++s) ASSERT_TRUE(one.step(spread * (1 + 0.01 * s), Vec(), dk[static_cast<std::size_t>(s)]));
  ModalDynamics two(a.M, C, a.K, guided(n), 1e-4, 12, p);
  two.restore(nlohmann::json::parse(one.state().dump()));
  EXPECT_EQ(two.cached_columns(), 0);
  for (int s = 50; s < 100; ++s) {
    ASSERT_TRUE(one.step(spread * (1 + 0.01 * s), Vec(), dk[static_cast<std::size_t>(s)]));
    ASSERT_TRUE(two.step(spread * (1 + 0.01 * s), Vec(), dk[static_cast<std::size_t>(s)]));
  }
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(one.u()(i), two.u()(i)) << i;
    ASSERT_EQ(one.v()(i), two.v()(i)) << i;
  }
  ModalDynamics other(a.M, C, a.K, guided(n), 1e-4, 10, p);
  EXPECT_THROW(other.restore(one.state()), std::runtime_error);
}

TEST(Modal, BadInputIsRefused) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  EXPECT_THROW(ModalDynamics(a.M, SpMat(), a.K, guided(n), 1e-4, 0), std::invalid_argument);
  EXPECT_THROW(ModalDynamics(a.M, SpMat(), a.K, guided(n), 1e-4, n / 3 + 1), std::invalid_argument);
  EXPECT_THROW(ModalDynamics(a.M, SpMat(), a.K, guided(n), 0.0, 4), std::invalid_argument);
  // The unheld sleeper has six rigid modes: all of them must be kept.
  EXPECT_THROW(ModalDynamics(a.M, SpMat(), a.K, {}, 1e-4, 5), std::invalid_argument);
  EXPECT_NO_THROW(ModalDynamics(a.M, SpMat(), a.K, {}, 1e-4, 6));
  // The same on a body of 2196 DOFs (Lanczos): refused at once, or at the first static correction.
  SleeperGeometry longer;
  longer.nx = 60;
  longer.ny = 3;
  longer.nz = 2;
  const Assembled b = assemble(sleeper_mesh(longer), {kC60});
  const int nb = static_cast<int>(b.K.rows());
  EXPECT_ANY_THROW({
    ModalDynamics big(b.M, SpMat(), b.K, {}, 1e-4, 5);
    big.set_state(Vec::Zero(nb), Vec::Zero(nb), Vec::LinSpaced(nb, -1.0, 2.0));
  });
  ModalDynamics body(a.M, SpMat(), a.K, guided(n), 1e-4, 4);
  body.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  Vec neg = Vec::Zero(n);
  neg(2) = -1e6;
  EXPECT_FALSE(body.step(Vec::Ones(n), Vec(), neg));
  EXPECT_EQ(body.time(), 0.0);
  EXPECT_EQ(body.u().norm(), 0.0);
}

}  // namespace
}  // namespace bedtwin::mfbd
