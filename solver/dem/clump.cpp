#include "solver/dem/clump.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace bedtwin::dem {

UnionMassProperties union_mass_properties(const std::vector<Eigen::Vector3d>& c,
                                          const std::vector<double>& r, int n) {
  if (c.empty() || c.size() != r.size()) throw std::invalid_argument("clump needs matching centres and radii");
  for (double ri : r)
    if (!(ri > 0.0)) throw std::invalid_argument("clump sphere radius must be > 0");
  Eigen::Vector3d lo = c[0] - Eigen::Vector3d::Constant(r[0]);
  Eigen::Vector3d hi = c[0] + Eigen::Vector3d::Constant(r[0]);
  for (std::size_t k = 1; k < c.size(); ++k) {
    lo = lo.cwiseMin(c[k] - Eigen::Vector3d::Constant(r[k]));
    hi = hi.cwiseMax(c[k] + Eigen::Vector3d::Constant(r[k]));
  }
  const double hx = (hi.x() - lo.x()) / n, hy = (hi.y() - lo.y()) / n, da = hx * hy;
  // Raw moments about the origin: m0 = ∫1, m1 = ∫r, m2 = ∫ r rᵀ.
  double m0 = 0.0;
  Eigen::Vector3d m1 = Eigen::Vector3d::Zero();
  Eigen::Matrix3d m2 = Eigen::Matrix3d::Zero();
  std::vector<std::pair<double, double>> iv;
  for (int a = 0; a < n; ++a) {
    const double x = lo.x() + (a + 0.5) * hx;
    for (int b = 0; b < n; ++b) {
      const double y = lo.y() + (b + 0.5) * hy;
      iv.clear();
      for (std::size_t k = 0; k < c.size(); ++k) {
        const double rho2 = (x - c[k].x()) * (x - c[k].x()) + (y - c[k].y()) * (y - c[k].y());
        const double h2 = r[k] * r[k] - rho2;
        if (h2 > 0.0) {
          const double h = std::sqrt(h2);
          iv.emplace_back(c[k].z() - h, c[k].z() + h);
        }
      }
      if (iv.empty()) continue;
      std::sort(iv.begin(), iv.end());
      double z0 = iv[0].first, z1 = iv[0].second;
      auto flush = [&](double za, double zb) {
        const double l = zb - za;
        const double sz = 0.5 * (zb * zb - za * za);
        const double szz = (zb * zb * zb - za * za * za) / 3.0;
        m0 += l * da;
        m1 += Eigen::Vector3d(x * l, y * l, sz) * da;
        m2(0, 0) += x * x * l * da;
        m2(1, 1) += y * y * l * da;
        m2(2, 2) += szz * da;
        m2(0, 1) += x * y * l * da;
        m2(0, 2) += x * sz * da;
        m2(1, 2) += y * sz * da;
      };
      for (std::size_t k = 1; k < iv.size(); ++k) {
        if (iv[k].first <= z1) {
          z1 = std::max(z1, iv[k].second);
        } else {
          flush(z0, z1);
          z0 = iv[k].first;
          z1 = iv[k].second;
        }
      }
      flush(z0, z1);
    }
  }
  m2(1, 0) = m2(0, 1);
  m2(2, 0) = m2(0, 2);
  m2(2, 1) = m2(1, 2);
  UnionMassProperties p;
  p.volume = m0;
  p.centroid = m1 / m0;
  const Eigen::Matrix3d second = m2 - m0 * p.centroid * p.centroid.transpose();  // central
  p.inertia = second.trace() * Eigen::Matrix3d::Identity() - second;
  return p;
}

ClumpShape make_clump_shape(std::string name, const std::vector<Eigen::Vector3d>& centres,
                            const std::vector<double>& radii, int columns) {
  const UnionMassProperties mp = union_mass_properties(centres, radii, columns);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(mp.inertia);
  Eigen::Matrix3d axes = es.eigenvectors();
  if (axes.determinant() < 0.0) axes.col(2) = -axes.col(2);
  ClumpShape s;
  s.name = std::move(name);
  s.volume = mp.volume;
  s.principal_inertia = es.eigenvalues();
  s.input_centroid = mp.centroid;
  s.to_input = axes;
  s.radii = radii;
  s.min_radius = *std::min_element(radii.begin(), radii.end());
  for (std::size_t k = 0; k < centres.size(); ++k) {
    s.centres.push_back(axes.transpose() * (centres[k] - mp.centroid));
    s.bounding_radius = std::max(s.bounding_radius, s.centres.back().norm() + radii[k]);
  }
  return s;
}

ClumpShape read_clump_file(const std::string& path, std::string name) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open clump template '" + path + "'");
  std::vector<Eigen::Vector3d> c;
  std::vector<double> r;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    double x, y, z, rad;
    if (!(ls >> x)) continue;
    if (!(ls >> y >> z >> rad) || !(rad > 0.0))
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": expected 'x y z r' with r > 0");
    c.emplace_back(x, y, z);
    r.push_back(rad);
  }
  if (c.empty()) throw std::runtime_error("clump template '" + path + "' has no spheres");
  return make_clump_shape(name.empty() ? path : name, c, r);
}

}  // namespace bedtwin::dem
