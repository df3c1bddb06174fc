// The reduced bench model against closed forms: static compliance of a decoupled sleeper, the
// Zener pad's complex stiffness, the actuator's first-order lag, the mounting resonance, and the
// signal tools (harmonic fit, spectra, alignment).
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "analysis/signal.h"
#include "analysis/track_model.h"
#include "solver/loading/actuator.h"
#include "solver/loading/loading.h"

using namespace bedtwin::analysis;
using bedtwin::loading::parse_loading;
using nlohmann::json;

namespace {

// A model where each sleeper stands alone: no rail bending, no ballast shear, no ripple, no
// settlement — closed forms apply.
ModelParameters decoupled() {
  ModelParameters p;
  p.rail_EI = 0, p.ballast_shear_k = 0, p.ballast_shear_c = 0, p.ripple_fraction = 0;
  p.settle_s1 = 0, p.settle_s2 = 0;
  return p;
}

bedtwin::loading::LoadingProgram slow_program(double f, double cycles) {
  return parse_loading(json{{"stages", {{{"type", "cyclic"}, {"amplitude_kN", 100}, {"frequency_Hz", f}, {"cycles", cycles}}}}});
}

// Harmonic amplitude and phase of a channel over its last `cycles` cycles.
Harmonics last_cycles(const SimResult& r, const std::string& ch, double f, double cycles) {
  std::vector<double> t, x;
  const double t1 = r.time.back(), t0 = t1 - cycles / f;
  for (std::size_t i = 0; i < r.time.size(); ++i)
    if (r.time[i] >= t0) t.push_back(r.time[i]), x.push_back(r.channels.at(ch)[i]);
  return fit_harmonics(t, x, f, 1, 0);
}

}  // namespace

TEST(TrackModel, QuasiStaticCompliance) {
  // Sleeper 4 under F4 = ½A0(sin + 1) at 0.5 Hz, far below the ≈ 50–100 Hz resonances: its
  // displacement amplitude is ½A0 · (1/k_pad + 1/k_ballast); the rail pad carries nothing.
  ModelParameters p = decoupled();
  const auto prog = slow_program(0.5, 4);
  const SimResult r = simulate(p, {}, prog, {0.0, -1, 1});
  const Harmonics h = last_cycles(r, "set_s4", 0.5, 2);
  const double expect = 50e3 * (1 / p.usp_k + 1 / p.ballast_k);
  EXPECT_NEAR(h.amplitude[0], expect, 0.005 * expect);
  // Without the pad the contact stiffness stands in series with the ballast.
  p.usp = false;
  const Harmonics h2 = last_cycles(simulate(p, {}, prog, {0.0, -1, 1}), "set_s4", 0.5, 2);
  const double expect2 = 50e3 * (1 / p.contact_k + 1 / p.ballast_k);
  EXPECT_NEAR(h2.amplitude[0], expect2, 0.005 * expect2);
}

TEST(TrackModel, ViscoelasticPadMatchesItsComplexStiffness) {
  // A Zener pad set to dynamic/static ratio R and loss factor η at 2 Hz: sleeper displacement
  // amplitude ½A0·|1/K* + 1/k_b| and the phase lag arg of it (pad and ballast dampers removed).
  ModelParameters p = decoupled();
  p.usp_c = 0, p.ballast_c = 0, p.rail_pad_c = 0;
  Extensions e;
  e.usp_viscoelastic = true, e.usp_dynamic_ratio = 1.6, e.usp_loss_factor = 0.2;
  const auto prog = slow_program(2.0, 12);
  const SimResult r = simulate(p, e, prog, {0.0, -1, 1});
  const Harmonics h = last_cycles(r, "set_s4", 2.0, 4);
  const std::complex<double> K(p.usp_k * 1.6, p.usp_k * 1.6 * 0.2);
  const std::complex<double> compliance = 1.0 / K + 1.0 / p.ballast_k;
  const double expect = 50e3 * std::abs(compliance);
  EXPECT_NEAR(h.amplitude[0], expect, 0.01 * expect);
  // Force phase: sin(ωt) (F4's −π/2 offset is common to both); displacement lags by arg(compliance⁻¹).
  const Harmonics hf = last_cycles(r, "F4", 2.0, 4);
  const double lag = hf.phase[0] - h.phase[0];
  EXPECT_NEAR(lag, -std::arg(compliance), 0.02);
}

TEST(TrackModel, ActuatorLagIsFirstOrder) {
  ModelParameters p = decoupled();
  Extensions e;
  e.actuator = true, e.actuator_tau = 0.03;
  const double f = 2.0, w = 2 * std::numbers::pi * f;
  const SimResult r = simulate(p, e, slow_program(f, 10), {0.0, -1, 1});
  const Harmonics h = last_cycles(r, "F4", f, 4);
  EXPECT_NEAR(h.amplitude[0], 50e3 / std::sqrt(1 + w * w * 0.03 * 0.03), 0.002 * 50e3);
  // Phase relative to the command sin(ωt − π/2): −atan(ωτ).
  EXPECT_NEAR(h.phase[0] - (-std::numbers::pi / 2), -std::atan(w * 0.03), 0.01);
}

// The hydraulics lag as the coupled scene's load.lag does: the force equals the exact solution
// for the command taken linear over each step (solver/loading/actuator.h) on the model's own
// grid, to rounding (the lag applied at the end of each step, as before, was half a step behind
// it and fails this).
TEST(TrackModel, ActuatorLagIsTheCoupledScenesLag) {
  ModelParameters p = decoupled();
  Extensions e;
  e.actuator = true, e.actuator_tau = 0.03;
  const auto prog = slow_program(2.0, 3);
  const SimResult r = simulate(p, e, prog, {0.0, -1, 1});
  bedtwin::loading::FirstOrderLag lag([&](double t) { return prog.force(t)[1]; }, 0.03, r.dt);
  const std::vector<double>& F4 = r.channels.at("F4");
  double worst = 0, amplitude = 0;
  for (std::size_t k = 0; k < r.time.size(); ++k) {
    worst = std::max(worst, std::abs(F4[k] - lag(static_cast<double>(k) * r.dt)));
    amplitude = std::max(amplitude, std::abs(F4[k]));
  }
  EXPECT_LT(worst, 1e-9 * amplitude);
}

TEST(TrackModel, MountResonanceTransmissibility) {
  // |H| of a base-excited SDOF at resonance: √(1 + 4ζ²)/(2ζ); far below: 1.
  const double fs = 5000, f0 = 300, zeta = 0.05;
  for (double f : {30.0, 300.0}) {
    SimResult r;
    r.dt = 1 / fs;
    for (int i = 0; i < 20000; ++i) {
      r.time.push_back(i / fs);
      r.channels["acc_s4"].push_back(std::sin(2 * std::numbers::pi * f * i / fs));
    }
    Extensions e;
    e.mount = true, e.mount_f = f0, e.mount_zeta = zeta;
    apply_sensor_effects(r, e);
    const Harmonics h = last_cycles(r, "acc_s4", f, 20);
    const double expect = f == f0 ? std::sqrt(1 + 4 * zeta * zeta) / (2 * zeta) : 1.0;
    EXPECT_NEAR(h.amplitude[0], expect, 0.01 * expect) << f;
  }
}

TEST(TrackModel, HangingSleeperShedsItsLoadToItsNeighbours) {
  // A gap wider than any deflection: sleeper 4 hangs from the rail and its link carries exactly
  // nothing; its share goes through the rail to sleepers 3 and 5. A narrow gap closes under load.
  ModelParameters p;
  p.ripple_fraction = 0;
  const auto prog = slow_program(2.0, 4);
  const SimResult base = simulate(p, {}, prog, {0.0, -1, 1});
  Extensions wide;
  wide.hanging = true, wide.hanging_sleeper = 4, wide.hanging_gap = 5e-3;
  const SimResult hung = simulate(p, wide, prog, {0.0, -1, 1});
  EXPECT_EQ(hung.peak_link_force[3], 0.0);
  EXPECT_GT(hung.peak_link_force[2], 1.2 * base.peak_link_force[2]);
  EXPECT_GT(hung.peak_link_force[4], 1.2 * base.peak_link_force[4]);
  Extensions narrow = wide;
  narrow.hanging_gap = 0.1e-3;
  const SimResult closes = simulate(p, narrow, prog, {0.0, -1, 1});
  EXPECT_GT(closes.peak_link_force[3], 0.3 * base.peak_link_force[3]);
  EXPECT_LT(closes.peak_link_force[3], base.peak_link_force[3]);
}

TEST(Signal, WelchRecoversWhiteNoiseDensityAndToneBand) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const double fs = 1000;
  std::vector<double> x(200000);
  for (auto& v : x) v = n(rng);
  const Spectrum s = welch(x, fs, 1000);
  double mean = 0;
  for (std::size_t k = 10; k < 490; ++k) mean += s.psd[k];
  mean /= 480;
  EXPECT_NEAR(mean, 2.0 / fs, 0.03 * 2.0 / fs);  // one-sided density of unit-variance white noise
  // A tone of amplitude A: RMS A/√2 in its third-octave band.
  std::vector<double> tone(100000);
  for (std::size_t i = 0; i < tone.size(); ++i) tone[i] = 3.0 * std::sin(2 * std::numbers::pi * 100.0 * i / fs);
  const Bands b = band_rms(welch(tone, fs, 1000), 100.0, 100.0);
  EXPECT_NEAR(b.rms[0], 3.0 / std::sqrt(2.0), 0.02 * 3.0 / std::sqrt(2.0));
}

TEST(Signal, CrossCorrelationFindsTheDelay) {
  std::vector<double> x(5000), y(5000);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> src(6000);
  for (auto& v : src) v = n(rng);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = src[i + 200], y[i] = src[i + 200 - 37];  // y is x delayed by 37
  EXPECT_NEAR(xcorr_lag(x, y, 100), 37.0, 0.5);
}

TEST(Signal, SatoLawFit) {
  std::vector<double> N, S;
  for (int k = 1; k <= 60; ++k) N.push_back(k), S.push_back(3e-3 * (1 - std::exp(-0.3 * k)) + 2e-5 * k);
  const SettlementFit f = fit_sato(N, S);
  EXPECT_NEAR(f.gamma, 3e-3, 1e-5);
  EXPECT_NEAR(f.alpha, 0.3, 1e-3);
  EXPECT_NEAR(f.beta, 2e-5, 1e-7);
}
