#include "solver/dem/surface_angle.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace bedtwin::dem {

SurfaceAngle free_surface_angle(const DemSystem& sys, const Vec3& axis) {
  SurfaceAngle out;
  const int n = sys.sphere_count();
  if (n == 0) return out;
  const Vec3 g = sys.settings().gravity;
  if (!(g.norm() > 0)) throw std::invalid_argument("surface angle: the system has no gravity, so no up");
  const Vec3 up = -g.normalized();
  const Vec3 h = axis.cross(up);
  if (!(h.norm() > 1e-9 * axis.norm())) throw std::invalid_argument("surface angle: the axis must not be vertical");
  const Vec3 hu = h.normalized();
  double lo = 1e300, hi = -1e300, dsum = 0;
  for (int s = 0; s < n; ++s) {
    const double x = sys.sphere_position(s).dot(hu);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    dsum += 2 * sys.sphere_radius(s);
  }
  const double w = dsum / n;
  const int nb = std::max(1, static_cast<int>(std::ceil((hi - lo) / w)));
  // Each bin's top and where across the axis the sphere that makes it lies.
  std::vector<double> top(static_cast<std::size_t>(nb), -1e300), at(static_cast<std::size_t>(nb), 0.0);
  for (int s = 0; s < n; ++s) {
    const Vec3& x = sys.sphere_position(s);
    const double across = x.dot(hu), z = x.dot(up) + sys.sphere_radius(s);
    const auto b = static_cast<std::size_t>(std::min(nb - 1, static_cast<int>((across - lo) / w)));
    if (z > top[b]) top[b] = z, at[b] = across;
  }
  const int skip = nb / 5;
  std::vector<double> bs, bz;
  for (int b = skip; b < nb - skip; ++b)
    if (top[static_cast<std::size_t>(b)] > -1e299) {
      bs.push_back(at[static_cast<std::size_t>(b)]);
      bz.push_back(top[static_cast<std::size_t>(b)]);
    }
  out.bins = static_cast<int>(bs.size());
  if (out.bins < 3) return out;
  double ms = 0, mz = 0;
  for (int k = 0; k < out.bins; ++k) ms += bs[k], mz += bz[k];
  ms /= out.bins, mz /= out.bins;
  double sss = 0, ssz = 0;
  for (int k = 0; k < out.bins; ++k) sss += (bs[k] - ms) * (bs[k] - ms), ssz += (bs[k] - ms) * (bz[k] - mz);
  out.slope = ssz / sss;
  double r2 = 0;
  for (int k = 0; k < out.bins; ++k) {
    const double e = bz[k] - (mz + out.slope * (bs[k] - ms));
    r2 += e * e;
  }
  out.rms_m = std::sqrt(r2 / out.bins);
  out.angle_deg = std::atan(std::abs(out.slope)) * 180.0 / M_PI;
  out.ok = true;
  return out;
}

}  // namespace bedtwin::dem
