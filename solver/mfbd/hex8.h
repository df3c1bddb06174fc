#pragma once
// The 8-node isoparametric hexahedron (trilinear), linear isotropic elasticity.
//
// Node order (natural coordinates ξ, η, ζ ∈ [−1, 1]): the bottom face ζ = −1 counter-clockwise
// (−−−, +−−, ++−, −+−), then the top face ζ = +1 in the same order; shape functions
// N_i = ⅛(1 + ξξ_i)(1 + ηη_i)(1 + ζζ_i) (the study's Eq. 9).
//
// Stiffness, two formulations:
//  - kStandard: full 2×2×2 Gauss integration. Locks in bending (too stiff when the element is
//    not small against the beam depth).
//  - kIncompatible (default): Wilson's incompatible bending modes (1 − ξ²), (1 − η²), (1 − ζ²)
//    per displacement component, their derivatives taken with the centre Jacobian and scaled by
//    det J₀ / det J (Taylor, Beresford & Wilson 1976, so the patch test passes), condensed out
//    statically. Exact for pure bending of a rectangular element.
// Mass: consistent, ∫ ρ NᵀN dV by 2×2×2 Gauss (exact for parallelepipeds).
#include <Eigen/Dense>
#include <array>

namespace bedtwin::mfbd {

using Vec3 = Eigen::Vector3d;
using Mat24 = Eigen::Matrix<double, 24, 24>;
using ElementNodes = std::array<Vec3, 8>;

struct Elastic {
  double youngs_modulus = 36e9;  // Pa (C60 concrete [literature], paper.md)
  double poisson_ratio = 0.2;
  double density = 2500.0;       // kg/m³
};

enum class Hex8Formulation { kStandard, kIncompatible };

// Natural coordinates of the nodes.
extern const std::array<Vec3, 8> kHex8Natural;

std::array<double, 8> hex8_shape(const Vec3& xi);
// dN_i/dξ_j as an 8×3 matrix.
Eigen::Matrix<double, 8, 3> hex8_shape_derivatives(const Vec3& xi);

// Isotropic elasticity matrix (Voigt order xx, yy, zz, xy, yz, zx; engineering shear strains).
Eigen::Matrix<double, 6, 6> elasticity_matrix(const Elastic& m);

Mat24 hex8_stiffness(const ElementNodes& x, const Elastic& m, Hex8Formulation f = Hex8Formulation::kIncompatible);
Mat24 hex8_mass(const ElementNodes& x, double density);
double hex8_volume(const ElementNodes& x);

// The isoparametric map of one element in monomial form,
//   x(ξ, η, ζ) = a₀ + a₁ξ + a₂η + a₃ζ + a₄ξη + a₅ηζ + a₆ζξ + a₇ξηζ,
// with a_k = ⅛ Σ_i m_k(ξ_i) x_i: the same map as Σ N_i x_i, its point and Jacobian in a few
// dozen operations (the coupling inverts it for every contact point every step).
class Hex8Map {
 public:
  Hex8Map() { for (auto& a : a_) a.setZero(); }
  explicit Hex8Map(const ElementNodes& x);
  Vec3 point(const Vec3& xi) const;
  Eigen::Matrix3d jacobian(const Vec3& xi) const;
  // Natural coordinates of a physical point (Newton, from `xi` as the first guess when
  // `use_guess`, until the residual is below 1e-13 of the element's size). Returns false when
  // it does not converge; the point is inside the element when every |ξ_j| <= 1.
  bool natural(const Vec3& point, Vec3& xi, bool use_guess = false) const;

 private:
  std::array<Vec3, 8> a_;
  double size_ = 0;  // the largest distance from node 0 to another node
};

// Hex8Map(x).natural(point, xi, use_guess).
bool hex8_natural_coordinates(const ElementNodes& x, const Vec3& point, Vec3& xi, bool use_guess = false);

}  // namespace bedtwin::mfbd
