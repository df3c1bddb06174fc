// The composed contact kernel of DemSystem, shared by the sphere, plane and mesh contact code.
#pragma once
// Included inside namespace bedtwin::dem. w and wu: the spheres' ω and ω/|ω| (j's unused
// against a wall).

template <bool kSphereSphere>
inline void DemSystem::contact_kernel(const Vec3& n, double overlap, const PairConst& c,
                               double arm_i, double arm_j, const Vec3& vrel, const Vec3& w_i,
                               const Vec3& wu_i, const Vec3& w_j, const Vec3& wu_j,
                               double inertia_i, double inertia_j, const PairLaw& law,
                               PairHistory& h, double& diss, double& model_work, Vec3& f,
                               Vec3& ti, Vec3& tj) const {
  const double dt = settings_.dt;
  const double vn = vrel.dot(n);
  // S_n = 2E*√(R*δ) = kn √δ, its dashpot −2√(5/6)β√(S_n m*) = gn δ^{1/4}; S_t = S_n 4G*/E*
  // and its dashpot follows with √(S_t/S_n). The pair constants are computed at rebuilds.
  const double m_star = c.m_star, r_star = c.r_star;
  const double sqrt_d = std::sqrt(overlap);
  const double sn = c.kn * sqrt_d;
  const double gn = c.gn * std::sqrt(sqrt_d);
  const double fn = 2.0 / 3.0 * sn * overlap - gn * vn;
  diss += gn * vn * vn * dt;
  const double fn_pos = std::max(fn, 0.0);
  const Vec3 vt = vrel - vn * n;
  const double st = sn * law.st_over_sn;
  const double gt = gn * law.sqrt_st_over_sn;
  // A sphere pair's ξ was turned by its caller from the centres' difference (before n existed).
  const TangentialResult tr =
      kSphereSphere ? mindlin_tangential_in_plane(h.xi, vt, dt, st, h.st, gt, law.mu_s * fn_pos)
                    : mindlin_tangential(h.xi, n, vt, dt, st, h.st, gt, law.mu_s * fn_pos);
  h.st = st;
  diss += tr.dissipated;
  model_work += tr.model_work;
  f = fn * n + tr.force;
  const Vec3 nxf = n.cross(tr.force);
  ti = -arm_i * nxf;
  tj = -arm_j * nxf;
  if (law.rolling == RollingModel::kConstantTorque) {
    const Vec3 ri = rolling_cdt(law.mu_r, fn_pos, arm_i, wu_i);
    ti += ri;
    diss -= ri.dot(w_i) * dt;
    if constexpr (kSphereSphere) {
      const Vec3 rj = rolling_cdt(law.mu_r, fn_pos, arm_j, wu_j);
      tj += rj;
      diss -= rj.dot(w_j) * dt;
    }
  } else if (law.rolling == RollingModel::kEpsd) {
    Vec3 wr = kSphereSphere ? Vec3(w_i - w_j) : w_i;
    wr -= wr.dot(n) * n;
    const double kr = 2.25 * sn * law.mu_r * law.mu_r * r_star * r_star;
    double cr = 0.0;
    if (law.rolling_damping_ratio > 0.0) {
      // Equivalent rotational inertia about the contact point (Ai et al. 2011).
      const double ii = inertia_i + m_star * arm_i * arm_i;
      const double ij = kSphereSphere ? inertia_j + m_star * arm_j * arm_j : 0.0;
      const double ir = kSphereSphere ? ii * ij / (ii + ij) : ii;
      cr = 2.0 * law.rolling_damping_ratio * std::sqrt(ir * kr);
    }
    const Vec3 m = rolling_epsd(h.mr, n, wr, dt, kr, h.kr, cr, law.mu_r * r_star * fn_pos, diss,
                                model_work);
    h.kr = kr;
    ti += m;
    tj -= m;
  }
}

