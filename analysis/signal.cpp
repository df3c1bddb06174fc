#include "analysis/signal.h"

#include <fftw3.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <mutex>
#include <numbers>
#include <stdexcept>

namespace bedtwin::analysis {
namespace {

// FFTW's planner is not thread-safe; plans are made under this lock (execution is).
std::mutex& plan_mutex() {
  static std::mutex m;
  return m;
}

// Real-to-complex transform of n samples (FFTW_ESTIMATE: no timing runs, deterministic plans).
std::vector<std::complex<double>> rfft(std::vector<double> in) {
  const int n = static_cast<int>(in.size());
  std::vector<std::complex<double>> out(static_cast<std::size_t>(n / 2 + 1));
  fftw_plan plan;
  {
    std::lock_guard lock(plan_mutex());
    plan = fftw_plan_dft_r2c_1d(n, in.data(), reinterpret_cast<fftw_complex*>(out.data()), FFTW_ESTIMATE);
  }
  fftw_execute(plan);
  {
    std::lock_guard lock(plan_mutex());
    fftw_destroy_plan(plan);
  }
  return out;
}

std::vector<double> irfft(std::vector<std::complex<double>> in, int n) {
  std::vector<double> out(static_cast<std::size_t>(n));
  fftw_plan plan;
  {
    std::lock_guard lock(plan_mutex());
    plan = fftw_plan_dft_c2r_1d(n, reinterpret_cast<fftw_complex*>(in.data()), out.data(), FFTW_ESTIMATE);
  }
  fftw_execute(plan);
  {
    std::lock_guard lock(plan_mutex());
    fftw_destroy_plan(plan);
  }
  for (double& v : out) v /= n;
  return out;
}

template <class F>
void segments(std::size_t n, std::size_t seg, F&& f) {
  if (seg < 8 || n < seg) throw std::invalid_argument("spectrum: the series is shorter than one segment");
  for (std::size_t s = 0; s + seg <= n; s += seg / 2) f(s);
}

std::vector<double> hann(std::size_t n) {
  std::vector<double> w(n);
  for (std::size_t i = 0; i < n; ++i) w[i] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n));
  return w;
}

std::vector<std::complex<double>> windowed(const std::vector<double>& x, std::size_t s, const std::vector<double>& w) {
  const std::size_t n = w.size();
  double mean = 0.0;
  for (std::size_t i = 0; i < n; ++i) mean += x[s + i];
  mean /= static_cast<double>(n);
  std::vector<double> seg(n);
  for (std::size_t i = 0; i < n; ++i) seg[i] = (x[s + i] - mean) * w[i];
  return rfft(std::move(seg));
}

}  // namespace

void butterworth_lowpass(std::vector<double>& x, double fs, double fc, int order) {
  if (order < 2 || order % 2) throw std::invalid_argument("butterworth_lowpass: the order must be even");
  if (!(fc > 0.0 && fc < fs / 2)) throw std::invalid_argument("butterworth_lowpass: the cut-off must lie below Nyquist");
  const double K = std::tan(std::numbers::pi * fc / fs);
  for (int k = 0; k < order / 2; ++k) {
    const double q = 1.0 / (2.0 * std::sin(std::numbers::pi * (2.0 * k + 1.0) / (2.0 * order)));
    const double norm = 1.0 / (1.0 + K / q + K * K);
    const double b0 = K * K * norm, b1 = 2.0 * b0, b2 = b0, a1 = 2.0 * (K * K - 1.0) * norm, a2 = (1.0 - K / q + K * K) * norm;
    double x1 = x.empty() ? 0 : x[0], x2 = x1, y1 = x1, y2 = x1;
    for (double& v : x) {
      const double y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
      x2 = x1, x1 = v, y2 = y1, y1 = y;
      v = y;
    }
  }
}

void antialias(std::vector<double>& x, double fs, double rate) { zero_phase_lowpass(x, fs, 0.4 * rate); }

void zero_phase_lowpass(std::vector<double>& x, double fs, double fc) {
  fc = std::min(fc, 0.45 * fs);
  butterworth_lowpass(x, fs, fc, 2);
  std::reverse(x.begin(), x.end());
  butterworth_lowpass(x, fs, fc, 2);
  std::reverse(x.begin(), x.end());
}

double sample_uniform(const std::vector<double>& x, double t0, double dt, double t) {
  if (x.empty()) return 0.0;
  const double s = (t - t0) / dt;
  if (s <= 0.0) return x.front();
  const auto i = static_cast<std::size_t>(s);
  if (i + 1 >= x.size()) return x.back();
  const double w = s - static_cast<double>(i);
  return x[i] * (1.0 - w) + x[i + 1] * w;
}

Spectrum welch(const std::vector<double>& x, double fs, std::size_t seg) {
  const auto w = hann(seg);
  double wss = 0.0;
  for (double v : w) wss += v * v;
  Spectrum s;
  s.psd.assign(seg / 2 + 1, 0.0);
  int count = 0;
  segments(x.size(), seg, [&](std::size_t start) {
    const auto X = windowed(x, start, w);
    for (std::size_t k = 0; k < X.size(); ++k) s.psd[k] += std::norm(X[k]);
    ++count;
  });
  for (std::size_t k = 0; k < s.psd.size(); ++k) {
    const double one_sided = (k == 0 || k == seg / 2) ? 1.0 : 2.0;
    s.psd[k] *= one_sided / (fs * wss * count);
    s.f.push_back(fs * static_cast<double>(k) / static_cast<double>(seg));
  }
  return s;
}

Spectrum coherence(const std::vector<double>& x, const std::vector<double>& y, double fs, std::size_t seg) {
  if (x.size() != y.size()) throw std::invalid_argument("coherence: the series differ in length");
  const auto w = hann(seg);
  std::vector<double> pxx(seg / 2 + 1, 0.0), pyy(seg / 2 + 1, 0.0);
  std::vector<std::complex<double>> pxy(seg / 2 + 1);
  segments(x.size(), seg, [&](std::size_t start) {
    const auto X = windowed(x, start, w), Y = windowed(y, start, w);
    for (std::size_t k = 0; k < X.size(); ++k) {
      pxx[k] += std::norm(X[k]), pyy[k] += std::norm(Y[k]);
      pxy[k] += X[k] * std::conj(Y[k]);
    }
  });
  Spectrum s;
  for (std::size_t k = 0; k < pxx.size(); ++k) {
    s.f.push_back(fs * static_cast<double>(k) / static_cast<double>(seg));
    const double d = pxx[k] * pyy[k];
    s.psd.push_back(d > 0.0 ? std::norm(pxy[k]) / d : 0.0);
  }
  return s;
}

Bands band_rms(const Spectrum& s, double f_lo, double f_hi, int per_octave) {
  Bands b;
  const double step = std::pow(2.0, 1.0 / per_octave), half = std::pow(2.0, 0.5 / per_octave);
  const double df = s.f.size() > 1 ? s.f[1] - s.f[0] : 1.0;
  for (double fc = f_lo; fc <= f_hi * 1.0001; fc *= step) {
    double p = 0.0;
    for (std::size_t k = 0; k < s.f.size(); ++k)
      if (s.f[k] >= fc / half && s.f[k] < fc * half) p += s.psd[k] * df;
    b.centre.push_back(fc);
    b.rms.push_back(std::sqrt(p));
  }
  return b;
}

double xcorr_lag(const std::vector<double>& x, const std::vector<double>& y, std::size_t max_lag) {
  const std::size_t n = std::max(x.size(), y.size());
  std::size_t m = 1;
  while (m < 2 * n) m <<= 1;
  auto zero_mean = [&](const std::vector<double>& v) {
    double mean = 0.0;
    for (double a : v) mean += a;
    mean /= static_cast<double>(v.size());
    std::vector<double> o(m, 0.0);
    for (std::size_t i = 0; i < v.size(); ++i) o[i] = v[i] - mean;
    return o;
  };
  auto X = rfft(zero_mean(x)), Y = rfft(zero_mean(y));
  for (std::size_t k = 0; k < X.size(); ++k) X[k] = std::conj(X[k]) * Y[k];
  const auto r = irfft(std::move(X), static_cast<int>(m));  // r[l] = Σ x[i]·y[i + l]
  auto at = [&](long l) { return r[static_cast<std::size_t>((l % static_cast<long>(m) + static_cast<long>(m)) % static_cast<long>(m))]; };
  long best = 0;
  const long L = static_cast<long>(max_lag);
  for (long l = -L; l <= L; ++l)
    if (at(l) > at(best)) best = l;
  const double ym = at(best - 1), y0 = at(best), yp = at(best + 1);
  const double den = ym - 2.0 * y0 + yp;
  const double frac = std::abs(den) > 0.0 ? 0.5 * (ym - yp) / den : 0.0;
  return static_cast<double>(best) + std::clamp(frac, -0.5, 0.5);
}

Harmonics fit_harmonics(const std::vector<double>& t, const std::vector<double>& x, double f, int harmonics, int trend) {
  const std::size_t n = t.size();
  const int cols = trend + 1 + 2 * harmonics;
  if (n < static_cast<std::size_t>(2 * cols)) throw std::invalid_argument("fit_harmonics: too few samples");
  const double tm = 0.5 * (t.front() + t.back()), ts = std::max(0.5 * (t.back() - t.front()), 1e-9);
  Eigen::MatrixXd A(static_cast<Eigen::Index>(n), cols);
  Eigen::VectorXd b(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double s = (t[i] - tm) / ts;
    double p = 1.0;
    for (int k = 0; k <= trend; ++k) A(static_cast<Eigen::Index>(i), k) = p, p *= s;
    for (int h = 1; h <= harmonics; ++h) {
      const double w = 2.0 * std::numbers::pi * f * h * t[i];
      A(static_cast<Eigen::Index>(i), trend + 2 * h - 1) = std::sin(w);
      A(static_cast<Eigen::Index>(i), trend + 2 * h) = std::cos(w);
    }
    b[static_cast<Eigen::Index>(i)] = x[i];
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
  Harmonics H;
  for (int h = 1; h <= harmonics; ++h) {
    const double s = c[trend + 2 * h - 1], co = c[trend + 2 * h];  // s·sin + c·cos = A·sin(w + φ)
    H.amplitude.push_back(std::hypot(s, co));
    H.phase.push_back(std::atan2(co, s));
  }
  return H;
}

SettlementFit fit_sato(const std::vector<double>& N, const std::vector<double>& S) {
  if (N.size() < 4 || N.size() != S.size()) throw std::invalid_argument("fit_sato: need at least four points");
  auto solve = [&](double alpha, SettlementFit* out) {
    Eigen::MatrixXd A(static_cast<Eigen::Index>(N.size()), 2);
    Eigen::VectorXd b(static_cast<Eigen::Index>(N.size()));
    for (std::size_t i = 0; i < N.size(); ++i) {
      A(static_cast<Eigen::Index>(i), 0) = 1.0 - std::exp(-alpha * N[i]);
      A(static_cast<Eigen::Index>(i), 1) = N[i];
      b[static_cast<Eigen::Index>(i)] = S[i];
    }
    const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
    const double rms = std::sqrt((A * c - b).squaredNorm() / static_cast<double>(N.size()));
    if (out) *out = {c[0], alpha, c[1], rms};
    return rms;
  };
  // Golden-section search over log α in [1e-3, 10] per cycle.
  double lo = std::log(1e-3), hi = std::log(10.0);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
  double fa = solve(std::exp(a), nullptr), fb = solve(std::exp(b), nullptr);
  for (int it = 0; it < 80; ++it) {
    if (fa < fb) hi = b, b = a, fb = fa, a = hi - g * (hi - lo), fa = solve(std::exp(a), nullptr);
    else lo = a, a = b, fa = fb, b = lo + g * (hi - lo), fb = solve(std::exp(b), nullptr);
  }
  SettlementFit out;
  solve(std::exp(0.5 * (lo + hi)), &out);
  return out;
}

}  // namespace bedtwin::analysis
