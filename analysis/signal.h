#pragma once
// Signal tools for comparing simulated and measured channels: filters, resampling, spectra
// (FFTW), cross-correlation, harmonic and settlement-law fits.
#include <complex>
#include <cstddef>
#include <vector>

namespace bedtwin::analysis {

// Causal Butterworth low-pass (order 2 per section; `order` even), as a DAQ's anti-alias filter.
void butterworth_lowpass(std::vector<double>& x, double fs, double fc, int order = 4);

// Zero-phase Butterworth low-pass at fc (clamped to 0.45·fs): second order run forward and
// backward, fourth-order magnitude, −6 dB at fc.
void zero_phase_lowpass(std::vector<double>& x, double fs, double fc);

// The DAQ's anti-alias filter before sampling at `rate`: a zero-phase (delay-compensated, as
// linear-phase decimation filters are) Butterworth low-pass at 0.4·rate, second order run
// forward and backward (fourth-order magnitude).
void antialias(std::vector<double>& x, double fs, double rate);

// Linear interpolation of a uniformly sampled series (x[k] at t0 + k·dt) at time t (clamped).
double sample_uniform(const std::vector<double>& x, double t0, double dt, double t);

struct Spectrum {
  std::vector<double> f;    // Hz
  std::vector<double> psd;  // one-sided power spectral density, unit²/Hz
};
// Welch estimate: Hann windows of `segment` samples, 50 % overlap, mean removed per segment.
Spectrum welch(const std::vector<double>& x, double fs, std::size_t segment);
// Magnitude-squared coherence of x and y by the same segments.
Spectrum coherence(const std::vector<double>& x, const std::vector<double>& y, double fs, std::size_t segment);

// RMS in fractional-octave bands [f_lo, f_hi] (third-octave: per_octave = 3) from a PSD.
struct Bands {
  std::vector<double> centre, rms;
};
Bands band_rms(const Spectrum& s, double f_lo, double f_hi, int per_octave = 3);

// The lag (in samples, y delayed by lag matches x) that maximises the cross-correlation of the
// zero-mean series, |lag| ≤ max_lag, refined to a fraction of a sample by a parabola.
double xcorr_lag(const std::vector<double>& x, const std::vector<double>& y, std::size_t max_lag);

// Least-squares fit of x(t) ≈ polynomial trend (order `trend`) + Σ_k a_k·cos(2πk f t) + b_k·sin(...)
// k = 1..harmonics; returns amplitude and phase (rad, of sin(2πkft + φ)) per harmonic.
struct Harmonics {
  std::vector<double> amplitude, phase;
};
Harmonics fit_harmonics(const std::vector<double>& t, const std::vector<double>& x, double f, int harmonics, int trend);

// Sato settlement law S(N) = γ(1 − e^(−αN)) + βN fitted by least squares (α by golden section,
// γ and β linear); returns {γ, α, β, rms residual}.
struct SettlementFit {
  double gamma = 0, alpha = 0, beta = 0, rms = 0;
};
SettlementFit fit_sato(const std::vector<double>& N, const std::vector<double>& S);

}  // namespace bedtwin::analysis
