#include "solver/mfbd/beam_theory.h"

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <stdexcept>

namespace bedtwin::mfbd {

double cowper_rectangle(double nu) { return 10 * (1 + nu) / (12 + 11 * nu); }

namespace {

// The 4×4 free–free boundary matrix of the Timoshenko beam at ω (rad/s).
double timoshenko_det(const BeamSection& s, double L, double w) {
  const double EI = s.E * s.inertia, kGA = s.shear_coefficient * s.G * s.area, rA = s.density * s.area,
               rI = s.density * s.inertia;
  const double a = EI * kGA, b = w * w * (EI * rA + rI * kGA), c = rA * w * w * (rI * w * w - kGA);
  const double disc = std::sqrt(b * b - 4 * a * c);
  const double s1 = (-b + disc) / (2 * a), s2 = (-b - disc) / (2 * a);  // s1 > 0 > s2 below cut-off
  if (!(s1 > 0 && s2 < 0)) throw std::domain_error("frequency above the Timoshenko cut-off");
  const double al = std::sqrt(s1), be = std::sqrt(-s2), q = rA * w * w / kGA;
  const double pa = (al * al + q) / al, pb = (q - be * be) / be;
  // Columns: cosh αx, sinh αx, cos βx, sin βx. Rows: ψ'(0), w'(0) − ψ(0), ψ'(L), w'(L) − ψ(L).
  auto rows = [&](double x, Eigen::Matrix4d& m, int r0) {
    const double ch = std::cosh(al * x), sh = std::sinh(al * x), co = std::cos(be * x), si = std::sin(be * x);
    m.row(r0) << (al * al + q) * ch, (al * al + q) * sh, (q - be * be) * co, (q - be * be) * si;
    m.row(r0 + 1) << al * sh - pa * sh, al * ch - pa * ch, -be * si - pb * si, be * co + pb * co;
  };
  Eigen::Matrix4d m;
  rows(0.0, m, 0);
  rows(L, m, 2);
  for (int k = 0; k < 4; ++k) m.col(k) /= m.col(k).cwiseAbs().maxCoeff() + 1e-300;
  return m.determinant();
}

}  // namespace

std::vector<double> euler_bernoulli_free_free_hz(const BeamSection& s, double L, int count) {
  std::vector<double> out;
  for (int n = 1; n <= count; ++n) {
    // Roots of cos βL cosh βL = 1, by Newton from (n + ½)π.
    double x = (n + 0.5) * M_PI;
    for (int it = 0; it < 50; ++it) {
      const double f = std::cos(x) * std::cosh(x) - 1, d = -std::sin(x) * std::cosh(x) + std::cos(x) * std::sinh(x);
      x -= f / d;
    }
    out.push_back(x * x / (L * L) * std::sqrt(s.E * s.inertia / (s.density * s.area)) / (2 * M_PI));
  }
  return out;
}

std::vector<double> timoshenko_free_free_hz(const BeamSection& s, double L, int count) {
  const auto eb = euler_bernoulli_free_free_hz(s, L, count + 1);
  std::vector<double> out;
  double w = 0.3 * 2 * M_PI * eb[0];
  const double dw = 2 * M_PI * eb[0] * 1e-3;
  double f0 = timoshenko_det(s, L, w);
  while (static_cast<int>(out.size()) < count && w < 2 * M_PI * eb[count] * 1.5) {
    const double w1 = w + dw, f1 = timoshenko_det(s, L, w1);
    if ((f0 < 0) != (f1 < 0)) {
      double lo = w, hi = w1, flo = f0;
      for (int it = 0; it < 80; ++it) {
        const double mid = 0.5 * (lo + hi), fm = timoshenko_det(s, L, mid);
        if ((fm < 0) == (flo < 0)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      out.push_back(0.5 * (lo + hi) / (2 * M_PI));
    }
    w = w1;
    f0 = f1;
  }
  if (static_cast<int>(out.size()) < count) throw std::runtime_error("Timoshenko roots not found");
  return out;
}

namespace {
// Basis k of one segment: Re/Im of e^{z x}, z = λ(±1 + i); the n-th derivative at x.
double basis(int k, int n, double lambda, double x) {
  const std::complex<double> z = lambda * std::complex<double>(k < 2 ? 1.0 : -1.0, 1.0);
  const std::complex<double> v = std::pow(z, n) * std::exp(z * x);
  return k % 2 == 0 ? v.real() : v.imag();
}
}  // namespace

WinklerBeam::WinklerBeam(double EI, double k, double L, std::vector<double> xs, std::vector<double> P)
    : EI_(EI), k_(k), L_(L), lambda_(std::pow(k / (4 * EI), 0.25)) {
  if (xs.size() != P.size()) throw std::invalid_argument("one load per position");
  cuts_.push_back(0.0);
  for (double x : xs) {
    if (!(x > cuts_.back() && x < L)) throw std::invalid_argument("loads must be inside the beam, ascending");
    cuts_.push_back(x);
  }
  cuts_.push_back(L);
  const int segs = static_cast<int>(cuts_.size()) - 1, n = 4 * segs;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  int r = 0;
  // Local coordinate per segment (x − start) keeps the exponentials small.
  auto put = [&](int row, int seg, int deriv, double x, double sign) {
    for (int k = 0; k < 4; ++k) A(row, 4 * seg + k) += sign * basis(k, deriv, lambda_, x - cuts_[seg]);
  };
  for (int d : {2, 3}) put(r++, 0, d, 0.0, 1.0);                 // M = V = 0 at x = 0
  for (int d : {2, 3}) put(r++, segs - 1, d, L, 1.0);            // and at x = L
  for (int j = 0; j + 1 < segs; ++j) {
    const double x = cuts_[j + 1];
    for (int d = 0; d < 3; ++d) {  // w, w', w'' continuous
      put(r, j + 1, d, x, 1.0);
      put(r, j, d, x, -1.0);
      ++r;
    }
    put(r, j + 1, 3, x, 1.0);  // shear jump: EI (w'''(x+) − w'''(x−)) = P (w and P positive down)
    put(r, j, 3, x, -1.0);
    rhs(r++) = P[j] / EI;
  }
  const Eigen::VectorXd c = A.fullPivLu().solve(rhs);
  coef_.assign(c.data(), c.data() + n);
}

double WinklerBeam::deflection(double x) const {
  int seg = 0;
  while (seg + 2 < static_cast<int>(cuts_.size()) && x > cuts_[seg + 1]) ++seg;
  double w = 0;
  for (int k = 0; k < 4; ++k) w += coef_[4 * seg + k] * basis(k, 0, lambda_, x - cuts_[seg]);
  return w;
}

}  // namespace bedtwin::mfbd
