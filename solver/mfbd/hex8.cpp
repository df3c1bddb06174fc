#include "solver/mfbd/hex8.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::mfbd {

const std::array<Vec3, 8> kHex8Natural = {Vec3(-1, -1, -1), Vec3(1, -1, -1), Vec3(1, 1, -1), Vec3(-1, 1, -1),
                                          Vec3(-1, -1, 1),  Vec3(1, -1, 1),  Vec3(1, 1, 1),  Vec3(-1, 1, 1)};

std::array<double, 8> hex8_shape(const Vec3& xi) {
  std::array<double, 8> n{};
  for (int i = 0; i < 8; ++i) {
    const Vec3& c = kHex8Natural[i];
    n[i] = 0.125 * (1 + xi.x() * c.x()) * (1 + xi.y() * c.y()) * (1 + xi.z() * c.z());
  }
  return n;
}

Eigen::Matrix<double, 8, 3> hex8_shape_derivatives(const Vec3& xi) {
  Eigen::Matrix<double, 8, 3> d;
  for (int i = 0; i < 8; ++i) {
    const Vec3& c = kHex8Natural[i];
    const double a = 1 + xi.x() * c.x(), b = 1 + xi.y() * c.y(), e = 1 + xi.z() * c.z();
    d(i, 0) = 0.125 * c.x() * b * e;
    d(i, 1) = 0.125 * a * c.y() * e;
    d(i, 2) = 0.125 * a * b * c.z();
  }
  return d;
}

Eigen::Matrix<double, 6, 6> elasticity_matrix(const Elastic& m) {
  const double E = m.youngs_modulus, nu = m.poisson_ratio;
  if (!(E > 0) || !(nu > -1 && nu < 0.5)) throw std::invalid_argument("elastic material needs E > 0 and -1 < nu < 0.5");
  const double lam = E * nu / ((1 + nu) * (1 - 2 * nu)), mu = E / (2 * (1 + nu));
  Eigen::Matrix<double, 6, 6> D = Eigen::Matrix<double, 6, 6>::Zero();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) D(a, b) = lam;
    D(a, a) = lam + 2 * mu;
    D(3 + a, 3 + a) = mu;
  }
  return D;
}

namespace {

constexpr double kGauss = 0.57735026918962576451;  // 1/√3

Eigen::Matrix3d jacobian(const ElementNodes& x, const Eigen::Matrix<double, 8, 3>& dN) {
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 8; ++i) J += x[i] * dN.row(i);
  return J;
}

// Strain-displacement rows for one "node" with physical gradient g.
void fill_b(Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> B, int col, const Eigen::RowVector3d& g) {
  B(0, col) = g(0);
  B(1, col + 1) = g(1);
  B(2, col + 2) = g(2);
  B(3, col) = g(1);
  B(3, col + 1) = g(0);
  B(4, col + 1) = g(2);
  B(4, col + 2) = g(1);
  B(5, col) = g(2);
  B(5, col + 2) = g(0);
}

template <class F>
void for_gauss_points(F&& f) {
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      for (int c = 0; c < 2; ++c) f(Vec3((2 * a - 1) * kGauss, (2 * b - 1) * kGauss, (2 * c - 1) * kGauss));
}

}  // namespace

double hex8_volume(const ElementNodes& x) {
  double v = 0;
  for_gauss_points([&](const Vec3& xi) { v += jacobian(x, hex8_shape_derivatives(xi)).determinant(); });
  return v;
}

Mat24 hex8_stiffness(const ElementNodes& x, const Elastic& m, Hex8Formulation f) {
  const Eigen::Matrix<double, 6, 6> D = elasticity_matrix(m);
  Mat24 Kcc = Mat24::Zero();
  Eigen::Matrix<double, 24, 9> Kci = Eigen::Matrix<double, 24, 9>::Zero();
  Eigen::Matrix<double, 9, 9> Kii = Eigen::Matrix<double, 9, 9>::Zero();
  const Eigen::Matrix3d J0 = jacobian(x, hex8_shape_derivatives(Vec3::Zero()));
  const double det0 = J0.determinant();
  const Eigen::Matrix3d J0inv = J0.inverse();
  bool bad = false;
  for_gauss_points([&](const Vec3& xi) {
    const auto dN = hex8_shape_derivatives(xi);
    const Eigen::Matrix3d J = jacobian(x, dN);
    const double det = J.determinant();
    if (!(det > 0)) bad = true;
    const Eigen::Matrix3d Jinv = J.inverse();
    Eigen::Matrix<double, 6, 24> Bc = Eigen::Matrix<double, 6, 24>::Zero();
    for (int i = 0; i < 8; ++i) fill_b(Bc, 3 * i, dN.row(i) * Jinv);
    Kcc += Bc.transpose() * D * Bc * det;
    if (f == Hex8Formulation::kIncompatible) {
      Eigen::Matrix<double, 6, 9> Bi = Eigen::Matrix<double, 6, 9>::Zero();
      for (int k = 0; k < 3; ++k) {
        Eigen::RowVector3d dP = Eigen::RowVector3d::Zero();
        dP(k) = -2.0 * xi(k);
        fill_b(Bi, 3 * k, (det0 / det) * (dP * J0inv));
      }
      Kci += Bc.transpose() * D * Bi * det;
      Kii += Bi.transpose() * D * Bi * det;
    }
  });
  if (bad) throw std::invalid_argument("hex8 element is inverted or degenerate (det J <= 0 at a Gauss point)");
  if (f == Hex8Formulation::kStandard) return Kcc;
  return Kcc - Kci * Kii.ldlt().solve(Kci.transpose());
}

Mat24 hex8_mass(const ElementNodes& x, double density) {
  Eigen::Matrix<double, 8, 8> m = Eigen::Matrix<double, 8, 8>::Zero();
  for_gauss_points([&](const Vec3& xi) {
    const auto n = hex8_shape(xi);
    const double det = jacobian(x, hex8_shape_derivatives(xi)).determinant();
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j) m(i, j) += density * n[i] * n[j] * det;
  });
  Mat24 M = Mat24::Zero();
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      for (int a = 0; a < 3; ++a) M(3 * i + a, 3 * j + a) = m(i, j);
  return M;
}

Hex8Map::Hex8Map(const ElementNodes& x) {
  for (auto& a : a_) a.setZero();
  double size2 = 0;
  for (int i = 0; i < 8; ++i) {
    const Vec3& c = kHex8Natural[i];
    const Vec3 y = 0.125 * x[i];
    a_[0] += y;
    a_[1] += c.x() * y;
    a_[2] += c.y() * y;
    a_[3] += c.z() * y;
    a_[4] += (c.x() * c.y()) * y;
    a_[5] += (c.y() * c.z()) * y;
    a_[6] += (c.z() * c.x()) * y;
    a_[7] += (c.x() * c.y() * c.z()) * y;
    if (i) size2 = std::max(size2, (x[i] - x[0]).squaredNorm());
  }
  size_ = std::sqrt(size2);
}

Vec3 Hex8Map::point(const Vec3& xi) const {
  const double u = xi.x(), v = xi.y(), w = xi.z();
  return a_[0] + u * a_[1] + v * a_[2] + w * a_[3] + (u * v) * a_[4] + (v * w) * a_[5] + (w * u) * a_[6] + (u * v * w) * a_[7];
}

Eigen::Matrix3d Hex8Map::jacobian(const Vec3& xi) const {
  const double u = xi.x(), v = xi.y(), w = xi.z();
  Eigen::Matrix3d J;
  J.col(0) = a_[1] + v * a_[4] + w * a_[6] + (v * w) * a_[7];
  J.col(1) = a_[2] + u * a_[4] + w * a_[5] + (u * w) * a_[7];
  J.col(2) = a_[3] + v * a_[5] + u * a_[6] + (u * v) * a_[7];
  return J;
}

bool Hex8Map::natural(const Vec3& p, Vec3& xi, bool use_guess) const {
  if (!use_guess) xi.setZero();
  const double tol2 = 1e-26 * size_ * size_;  // (1e-13 of the size)²
  for (int it = 0; it < 50; ++it) {
    const Vec3 r = point(xi) - p;
    if (r.squaredNorm() <= tol2) return true;
    const Eigen::Matrix3d J = jacobian(xi);
    // J⁻¹ r by cofactors: the rows of J⁻¹ are the cross products of J's columns over det J.
    const Vec3 c0 = J.col(1).cross(J.col(2)), c1 = J.col(2).cross(J.col(0)), c2 = J.col(0).cross(J.col(1));
    const double det = J.col(0).dot(c0);
    if (!(std::abs(det) > 0)) return false;
    xi -= Vec3(c0.dot(r), c1.dot(r), c2.dot(r)) / det;
    if (!xi.allFinite() || xi.cwiseAbs().maxCoeff() > 1e3) return false;
  }
  return false;
}

bool hex8_natural_coordinates(const ElementNodes& x, const Vec3& p, Vec3& xi, bool use_guess) {
  return Hex8Map(x).natural(p, xi, use_guess);
}

}  // namespace bedtwin::mfbd
