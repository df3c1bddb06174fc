// Element-level properties of the hex8 and the assembled body.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <numeric>
#include <random>
#include <set>

#include "solver/mfbd/model.h"
#include "solver/mfbd/pad.h"

namespace bedtwin::mfbd {
namespace {

const Elastic kC60{36e9, 0.2, 2500.0};

HexMesh coarse_sleeper() {  // a type III sleeper of 12 × 3 × 2 elements
  SleeperGeometry g;
  g.nx = 12;
  g.ny = 3;
  g.nz = 2;
  return sleeper_mesh(g);
}

ElementNodes distorted() {
  ElementNodes x;
  for (int i = 0; i < 8; ++i) x[i] = 0.05 * (kHex8Natural[i] + Vec3(1, 1, 1));
  x[6] += Vec3(0.01, 0.004, 0.007);
  x[3] += Vec3(-0.003, 0.002, 0.0);
  return x;
}

TEST(Hex8, RigidBodyMotionsStoreNoEnergy) {
  const ElementNodes x = distorted();
  for (auto f : {Hex8Formulation::kStandard, Hex8Formulation::kIncompatible}) {
    const Mat24 K = hex8_stiffness(x, kC60, f);
    EXPECT_LT((K - K.transpose()).norm(), 1e-6 * K.norm());
    const Eigen::SelfAdjointEigenSolver<Mat24> es(K);
    // Six zero eigenvalues (3 translations, 3 rotations), the rest positive.
    for (int k = 0; k < 6; ++k) EXPECT_LT(std::abs(es.eigenvalues()(k)), 1e-6 * es.eigenvalues()(23));
    EXPECT_GT(es.eigenvalues()(6), 1e-4 * es.eigenvalues()(23));
  }
}

TEST(Hex8, ConsistentMassCarriesTheElementMass) {
  const ElementNodes x = distorted();
  const Mat24 M = hex8_mass(x, 2500.0);
  Eigen::Matrix<double, 24, 1> ux = Eigen::Matrix<double, 24, 1>::Zero();
  for (int i = 0; i < 8; ++i) ux(3 * i) = 1.0;
  EXPECT_NEAR(ux.dot(M * ux), 2500.0 * hex8_volume(x), 1e-9);
}

TEST(Hex8, StandardElementLocksInBendingTheIncompatibleOneDoesNot) {
  // One element through the depth of a slender cantilever: the standard hex8 is far too stiff.
  const double L = 2.0, b = 0.2, h = 0.2, P = 1e3;
  const HexMesh m = box_mesh(L, b, h, 10, 1, 1);
  const double I = b * h * h * h / 12, ref = P * L * L * L / (3 * kC60.youngs_modulus * I);
  double w[2];
  int k = 0;
  for (auto f : {Hex8Formulation::kStandard, Hex8Formulation::kIncompatible}) {
    const Assembled a = assemble(m, {kC60}, f);
    const int n = static_cast<int>(a.K.rows());
    std::vector<char> fixed(n, 0);
    Vec F = Vec::Zero(n);
    for (int i : m.nodes_where([](const Vec3& p) { return p.x() < 1e-9; }))
      for (int c = 0; c < 3; ++c) fixed[3 * i + c] = 1;
    const auto tip = m.nodes_where([&](const Vec3& p) { return p.x() > L - 1e-9; });
    for (int i : tip) F(3 * i + 2) = -P / tip.size();
    const Vec u = solve_static(a.K, F, fixed);
    w[k] = 0;
    for (int i : tip) w[k] -= u(3 * i + 2) / tip.size();
    ++k;
  }
  EXPECT_LT(w[0], 0.8 * ref);             // locked (about 30 % too stiff)
  EXPECT_NEAR(w[1] / ref, 1.0, 0.05);     // near beam theory (shear adds ~1 %)
}

// The monomial form of the map is the map Σ N_i x_i and its Jacobian Σ x_i ∂N_i/∂ξ, at points
// inside and outside the element, to rounding.
TEST(Hex8, TheMonomialMapIsTheShapeFunctionMap) {
  const ElementNodes x = distorted();
  const Hex8Map map(x);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int k = 0; k < 200; ++k) {
    const Vec3 xi(u(rng), u(rng), u(rng));
    const auto n = hex8_shape(xi);
    const auto dn = hex8_shape_derivatives(xi);
    Vec3 p = Vec3::Zero();
    Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
    for (int i = 0; i < 8; ++i) {
      p += n[i] * x[i];
      J += x[i] * dn.row(i);
    }
    EXPECT_LT((map.point(xi) - p).norm(), 1e-15);
    EXPECT_LT((map.jacobian(xi) - J).norm(), 1e-15);
    Vec3 back;
    ASSERT_TRUE(map.natural(p, back));
    EXPECT_LT((back - xi).norm(), 1e-12);
  }
}

TEST(Hex8, InverseMapOutsideTheElement) {
  const ElementNodes x = distorted();
  Vec3 xi;
  ASSERT_TRUE(hex8_natural_coordinates(x, Vec3(0.2, 0.05, 0.05), xi));
  EXPECT_GT(xi.cwiseAbs().maxCoeff(), 1.0);  // found, and reported as outside
}

TEST(Sleeper, SectionFollowsTheReferenceDimensions) {
  const SleeperGeometry g;
  const Section seat = sleeper_section(g, g.rail_seat_x), centre = sleeper_section(g, 0.0), end = sleeper_section(g, 1.3);
  EXPECT_DOUBLE_EQ(seat.height, 0.230);
  EXPECT_DOUBLE_EQ(centre.height, 0.185);
  EXPECT_DOUBLE_EQ(end.bottom_width, 0.320);
  EXPECT_DOUBLE_EQ(centre.bottom_width, 0.280);
  const HexMesh m = sleeper_mesh(g);
  double zmax = 0;
  for (const Vec3& p : m.nodes) zmax = std::max(zmax, p.z());
  EXPECT_DOUBLE_EQ(zmax, 0.230);
}

TEST(Pad, ElementsAreBondedUnderTheSleeper) {
  SleeperGeometry g;
  g.pad_thickness = 0.011;
  const HexMesh m = sleeper_mesh(g);
  int pad = 0;
  for (int mat : m.element_material) pad += mat == 1;

  EXPECT_EQ(pad, g.nx * g.ny * g.pad_layers);
  EXPECT_EQ(m.nodes.size(), static_cast<std::size_t>((g.nx + 1) * (g.ny + 1) * (g.nz + g.pad_layers + 1)));
  const PadCalibration c = calibrate_pad(SleeperGeometry{}, PadSpec{});
  // The bulging free edges make the element layer softer than the uniaxial-strain estimate.
  EXPECT_LT(c.estimate_stiffness, 80e6);
  EXPECT_GT(c.material.youngs_modulus, c.estimate_E);
  EXPECT_NEAR(c.area, 0.78, 0.03);  // the study's ≈ 0.78 m² sleeper base [derived]
}

TEST(Pad, SprungPadIsALayerOfItsOwnJoinedBySpringsOfThePadsStiffness) {
  // The study's joint: the pad elements get their own interface nodes, one spring joint per
  // sleeper bottom node, and pad and joints together are the pad's 80 kN/mm within 1 %.
  SleeperGeometry g;
  const PadSpec p;
  g.pad_thickness = p.thickness;
  HexMesh m = sleeper_mesh(g);
  const std::size_t before = m.nodes.size();
  const SprungPad sp = split_pad(m, g, p);
  const std::size_t bottom = static_cast<std::size_t>((g.nx + 1) * (g.ny + 1));
  EXPECT_EQ(sp.joints.size(), bottom);
  EXPECT_EQ(m.nodes.size(), before + bottom);
  std::set<int> sleeper_side;
  for (const auto& [s, c] : sp.joints) {
    sleeper_side.insert(s);
    EXPECT_EQ(m.nodes[s], m.nodes[c]);
  }
  for (std::size_t e = 0; e < m.elements.size(); ++e)
    for (int n : m.elements[e]) {
      if (m.element_material[e] == 1) {
        EXPECT_FALSE(sleeper_side.count(n)) << "pad element " << e << " still holds a sleeper node";
      }
    }
  double area = 0;
  for (double a : sp.area) area += a;
  EXPECT_NEAR(area, calibrate_pad(g, p).area, 1e-12);
  EXPECT_NEAR(sp.k_layer, 20 * p.stiffness, 0.01 * 20 * p.stiffness);  // the stiff layer (modulus × 20)
  const double k = sprung_pad_stiffness(m, sp);
  EXPECT_NEAR(k, p.stiffness, 0.01 * p.stiffness);
  // Its springs alone are a little stiffer than the pad: the layer is in series.
  EXPECT_GT(sp.k_springs, p.stiffness);
  EXPECT_LT(sp.k_springs, 1.1 * p.stiffness);
  // Half the sleeper (x ≥ 0, a symmetry plane at its centre): half the elements, the volume and
  // the pad's stiffness.
  HexMesh full = sleeper_mesh(g);
  HexMesh half = keep_elements(full, [](const Vec3& x) { return x.x() >= -1e-12; });
  EXPECT_EQ(2 * half.elements.size(), full.elements.size());
  EXPECT_NEAR(2 * half.volume(), full.volume(), 1e-12 * full.volume());
  const SprungPad hp = split_pad(half, g, p);
  EXPECT_NEAR(sprung_pad_stiffness(half, hp), 0.5 * p.stiffness, 0.01 * 0.5 * p.stiffness);
  // A mesh without pad elements is refused.
  HexMesh bare = sleeper_mesh(SleeperGeometry{});
  EXPECT_THROW(split_pad(bare, SleeperGeometry{}, p), std::invalid_argument);
}

// A step with a stiffness change dk on the diagonal (conjugate gradients on the old
// factorisation) follows the body whose matrix was factorised with K + diag(dk): a sleeper on
// ground springs of 10–100 MN/m under its bottom nodes, the springs 30 % stiffer than those
// factorised, 200 generalized-α steps under a random load.
TEST(Dynamics, AStepWithAStiffnessChangeFollowsTheRefactorisedBody) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ks(1e7, 1e8), f(-1e3, 1e3);
  Vec springs = Vec::Zero(n), load(n);
  for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i)
    if (m.nodes[i].z() < 1e-9)
      for (int d = 0; d < 3; ++d) springs(3 * i + d) = ks(rng);
  for (int i = 0; i < n; ++i) load(i) = f(rng);
  auto with = [&](const Vec& k) {
    SpMat K = a.K;
    for (int i = 0; i < n; ++i)
      if (k(i) != 0) K.coeffRef(i, i) += k(i);
    return K;
  };
  const auto p = AlphaParameters::from_rho_inf(0.5);
  const double dt = 1e-5;
  const SpMat C = rayleigh(a.M, a.K, 20.0, 1e-5);
  LinearDynamics exact(a.M, C, with(springs), {}, dt, p), iterated(a.M, C, with(springs / 1.3), {}, dt, p);
  exact.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  iterated.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  int iterations = 0;
  for (int k = 0; k < 200; ++k) {
    exact.step(load);
    iterated.step(load, springs - springs / 1.3);
    iterations = std::max(iterations, iterated.last_iterations());
  }
  EXPECT_GT(exact.u().norm(), 0.0);
  EXPECT_LT((iterated.u() - exact.u()).norm(), 1e-9 * exact.u().norm());
  EXPECT_LT((iterated.v() - exact.v()).norm(), 1e-8 * exact.v().norm());
  EXPECT_GT(iterations, 0);
  EXPECT_LT(iterations, 30);
  // The same step on the factorised body without the change is not the same body.
  LinearDynamics plain(a.M, C, with(springs / 1.3), {}, dt, p);
  plain.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  for (int k = 0; k < 200; ++k) plain.step(load);
  EXPECT_GT((plain.u() - exact.u()).norm(), 1e-3 * exact.u().norm());
}


// The direct step (capacitance on the factorisation without the springs) follows a body
// refactorised every step with K + diag(dk_k) for an interface whose springs come and go: a
// sleeper whose bottom nodes each carry, step by step, a spring of 10–100 MN/m or none (a
// third of them none each step), 150 generalized-α steps under a random load. On the vertical
// DOFs alone (52, a dense Cholesky) and on all three (156, conjugate gradients on the
// capacitance system).
TEST(Dynamics, ADirectStepIsTheBodyRefactorisedEveryStep) {
  const HexMesh m = coarse_sleeper();
  const Assembled a = assemble(m, {kC60});
  const int n = static_cast<int>(a.K.rows());
  const auto p = AlphaParameters::from_rho_inf(0.5);
  const double dt = 1e-5;
  const SpMat C = rayleigh(a.M, a.K, 20.0, 1e-5);
  for (const int dofs : {1, 3}) {
    std::mt19937 rng(5 + dofs);
    std::uniform_real_distribution<double> ks(1e7, 1e8), f(-1e3, 1e3), u01(0, 1);
    Vec load(n);
    for (int i = 0; i < n; ++i) load(i) = f(rng);
    std::vector<Vec> dk(150, Vec::Zero(n));
    for (auto& k : dk)
      for (int i = 0; i < static_cast<int>(m.nodes.size()); ++i)
        if (m.nodes[i].z() < 1e-9 && u01(rng) > 1.0 / 3.0)
          for (int d = 3 - dofs; d < 3; ++d) k(3 * i + d) = ks(rng);
    LinearDynamics direct(a.M, C, a.K, {}, dt, p);
    direct.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    auto ref = std::make_unique<LinearDynamics>(a.M, C, a.K, std::vector<char>{}, dt, p);
    ref->set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    int most = 0;
    for (const Vec& k : dk) {
      SpMat K = a.K;
      for (int i = 0; i < n; ++i)
        if (k(i) != 0) K.coeffRef(i, i) += k(i);
      auto next = std::make_unique<LinearDynamics>(a.M, C, K, std::vector<char>{}, dt, p);
      next->set_raw_state(ref->u(), ref->v(), ref->a(), ref->last_load(), ref->time());
      ref = std::move(next);
      ref->step(load);
      ASSERT_TRUE(direct.step_direct(load, k));
      most = std::max(most, direct.last_direct_dofs());
    }
    EXPECT_GT(most, dofs == 1 ? 30 : LinearDynamics::kDenseCapacitance) << dofs;
    EXPECT_LE(direct.cached_columns(), 52 * dofs);
    EXPECT_GT(ref->u().norm(), 0.0);
    EXPECT_LT((direct.u() - ref->u()).norm(), 1e-11 * ref->u().norm()) << dofs;
    EXPECT_LT((direct.v() - ref->v()).norm(), 1e-10 * ref->v().norm()) << dofs;
    EXPECT_LT((direct.a() - ref->a()).norm(), 1e-10 * ref->a().norm()) << dofs;
  }
  // A negative change is refused, the state unchanged.
  LinearDynamics body(a.M, C, a.K, {}, dt, p);
  body.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
  Vec neg = Vec::Zero(n);
  neg(2) = -1e6;
  EXPECT_FALSE(body.step_direct(Vec::Ones(n), neg));
  EXPECT_EQ(body.time(), 0.0);
  EXPECT_EQ(body.u().norm(), 0.0);
}


// The numbering of the nodes does not change the body: the coarse sleeper with its nodes in a
// random order (its factor then in minimum-degree order, the permuted solve) follows the sleeper
// in the mesher's order within 1e-11 over 100 generalized-α steps, with and without a direct
// interface change on its bottom nodes.
TEST(Dynamics, TheNodeNumberingDoesNotChangeTheBody) {
  const HexMesh m = coarse_sleeper();
  const int nn = static_cast<int>(m.nodes.size()), n = 3 * nn;
  std::vector<int> to(static_cast<std::size_t>(nn));  // old node → new node
  std::iota(to.begin(), to.end(), 0);
  std::mt19937 rng(21);
  std::shuffle(to.begin(), to.end(), rng);
  HexMesh r = m;
  for (int i = 0; i < nn; ++i) r.nodes[static_cast<std::size_t>(to[static_cast<std::size_t>(i)])] = m.nodes[static_cast<std::size_t>(i)];
  for (auto& e : r.elements)
    for (auto& v : e) v = to[static_cast<std::size_t>(v)];
  auto dof = [&](int d) { return 3 * to[static_cast<std::size_t>(d / 3)] + d % 3; };
  const Assembled a = assemble(m, {kC60}), b = assemble(r, {kC60});
  const auto p = AlphaParameters::from_rho_inf(0.5);
  std::uniform_real_distribution<double> f(-1e3, 1e3), ks(1e7, 1e8);
  Vec load(n), load_r(n), dk = Vec::Zero(n), dk_r = Vec::Zero(n);
  for (int i = 0; i < n; ++i) load_r(dof(i)) = load(i) = f(rng);
  for (int i = 0; i < nn; ++i)
    if (m.nodes[static_cast<std::size_t>(i)].z() < 1e-9) dk_r(dof(3 * i + 2)) = dk(3 * i + 2) = ks(rng);
  for (const bool with_interface : {false, true}) {
    LinearDynamics x(a.M, rayleigh(a.M, a.K, 20.0, 1e-5), a.K, {}, 1e-5, p), y(b.M, rayleigh(b.M, b.K, 20.0, 1e-5), b.K, {}, 1e-5, p);
    EXPECT_FALSE(y.natural_order());
    x.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    y.set_state(Vec::Zero(n), Vec::Zero(n), Vec::Zero(n));
    for (int k = 0; k < 100; ++k) {
      if (with_interface) {
        ASSERT_TRUE(x.step_direct(load, dk));
        ASSERT_TRUE(y.step_direct(load_r, dk_r));
      } else {
        x.step(load);
        y.step(load_r);
      }
    }
    Vec back(n);
    for (int i = 0; i < n; ++i) back(i) = y.u()(dof(i));
    EXPECT_GT(x.u().norm(), 0.0);
    EXPECT_LT((back - x.u()).norm(), 1e-11 * x.u().norm()) << with_interface;
  }
}

}  // namespace
}  // namespace bedtwin::mfbd
