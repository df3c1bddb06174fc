// Bench loading programs: Eq. 11 forces, Eq. 12 frequency, the pressure calibration, validation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "solver/loading/actuator.h"
#include "solver/loading/loading.h"

using bedtwin::loading::LoadingError;
using bedtwin::loading::parse_loading;
using nlohmann::json;

namespace {

std::string field_of(const json& j) {
  try {
    parse_loading(j);
  } catch (const LoadingError& e) {
    return e.field();
  }
  return "";
}

}  // namespace

TEST(Loading, Equation11PhasesAndSum) {
  const auto p = parse_loading(json::parse(R"({"stages":[{"type":"cyclic","amplitude_kN":200,"frequency_Hz":2,"cycles":10}]})"));
  ASSERT_NEAR(p.duration(), 5.0, 1e-12);
  for (double t : {0.01, 0.125, 0.3, 1.37, 4.9}) {
    const auto f = p.force(t);
    const double w = 2 * std::numbers::pi * 2.0 * t;
    EXPECT_NEAR(f[0], 100e3 * (std::sin(w) + 1), 1e-6);
    EXPECT_NEAR(f[1], 100e3 * (std::sin(w - std::numbers::pi / 2) + 1), 1e-6);
    EXPECT_NEAR(f[2], 100e3 * (std::sin(w - std::numbers::pi) + 1), 1e-6);
    EXPECT_NEAR(f[0] + f[2], 200e3, 1e-6);  // [paper] F3 + F5 = A0 at all times
  }
  // When F4 peaks (= A0) the neighbours carry a quarter each.
  const auto peak = p.force(0.25);
  EXPECT_NEAR(peak[1], 200e3, 1e-6);
  EXPECT_NEAR(peak[0], 100e3, 1e-6);
  EXPECT_NEAR(p.cycles_at(2.5), 5.0, 1e-12);
}

TEST(Loading, PressureCalibrationAndTrainSpeed) {
  // [paper] 20 MPa → 25 t; as the axle weight: 25 000 kg · 9.80665 m/s².
  const auto p = parse_loading(json::parse(
      R"({"stages":[{"type":"cyclic","oil_pressure_MPa":20,"train_speed_kmh":126,"bogie_distance_m":17.5,"cycles":4}]})"));
  EXPECT_NEAR(p.stages[0].amplitude_N, 25000 * 9.80665, 1e-6);
  EXPECT_NEAR(p.stages[0].frequency_Hz, 1000.0 * 126 / (3600 * 17.5), 1e-12);  // Eq. 12: 2.0 Hz
  // Interpolation between 20 and 25 MPa, and the wheel-load reading.
  const auto q = parse_loading(json::parse(
      R"({"calibration":{"force":"wheel_load"},"stages":[{"type":"cyclic","oil_pressure_MPa":22.5,"frequency_Hz":2,"cycles":4}]})"));
  EXPECT_NEAR(q.stages[0].amplitude_N, 0.5 * 28.0 * 1000 * 9.80665, 1e-6);
  EXPECT_NEAR(q.pressure_for_force(q.stages[0].amplitude_N), 22.5, 1e-9);
}

TEST(Loading, PreloadRampAndRest) {
  const auto p = parse_loading(json::parse(R"({"stages":[
    {"type":"preload","amplitude_kN":10,"frequency_Hz":2,"cycles":50},
    {"type":"rest","duration_s":1},
    {"type":"cyclic","amplitude_kN":100,"frequency_Hz":2,"cycles":4,"ramp_s":0.5}]})"));
  EXPECT_NEAR(p.duration(), 25.0 + 1.0 + 2.0, 1e-12);
  EXPECT_NEAR(p.force(0.25)[0], 10e3, 1e-9);  // the cosine preload peaks at half a cycle
  EXPECT_NEAR(p.force(0.25)[2], p.force(0.25)[0], 1e-12);
  EXPECT_EQ(p.force(25.5)[1], 0.0);
  EXPECT_NEAR(p.force(26.0)[0], 0.0, 1e-9);                                  // the ramp starts at zero
  EXPECT_NEAR(p.force(26.25)[0], 0.5 * 50e3 * (std::sin(std::numbers::pi) + 1), 1e-6);  // half way up
  EXPECT_NEAR(p.cycles_at(27.0), 52.0, 1e-9);
}

TEST(Loading, ErrorsNameTheField) {
  EXPECT_EQ(field_of(json::parse(R"({"stages":[]})")), "loading.stages");
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"cyclic","oil_pressure_MPa":30,"frequency_Hz":2,"cycles":4}]})")),
            "loading.stages[0].oil_pressure_MPa");  // outside the calibration table
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"cyclic","amplitude_kN":-1,"frequency_Hz":2,"cycles":4}]})")),
            "loading.stages[0].amplitude_kN");
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"cyclic","amplitude_kN":100,"frequency_Hz":80,"cycles":4}]})")),
            "loading.stages[0].frequency_Hz");
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"cyclic","amplitude_kN":100,"frequency_Hz":2,"cycles":4,"speed":3}]})")),
            "loading.stages[0].speed");
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"cyclic","amplitude_kN":900,"frequency_Hz":2,"cycles":4}]})")),
            "loading.stages[0]");  // beyond the actuator
  EXPECT_EQ(field_of(json::parse(R"({"stages":[{"type":"spin","duration_s":1}]})")), "loading.stages[0].type");
  EXPECT_EQ(field_of(json::parse(R"({"calibration":{"pressure_MPa":[15,10],"axle_load_t":[1,2]},"stages":[{"type":"rest","duration_s":1}]})")),
            "loading.calibration.pressure_MPa[1]");
  // Extrapolation on request.
  EXPECT_NO_THROW(parse_loading(json::parse(
      R"({"calibration":{"extrapolate":true},"stages":[{"type":"cyclic","oil_pressure_MPa":30,"frequency_Hz":2,"cycles":4}]})")));
}

namespace {

// τ·y' + y = ½A[sin(ωt + φ) + 1], y(0) = ½A[sin φ + 1]: the closed form.
double lagged_eq11(double t, double A, double w, double phase, double tau) {
  const double wt = w * tau, d = 1.0 + wt * wt;
  const double steady0 = (std::sin(phase) - wt * std::cos(phase)) / d;
  const double steady = (std::sin(w * t + phase) - wt * std::cos(w * t + phase)) / d;
  return 0.5 * A * (1.0 + steady + (std::sin(phase) - steady0) * std::exp(-t / tau));
}

}  // namespace

// The lagged Eq. 11 load against its closed form, on the grid and between its points, and the
// steady cycle's attenuation 1/√(1 + (ωτ)²) and delay atan(ωτ)/ω read off the computed force.
// Tolerance 1e-7 of the amplitude: the grid's linear command has an error (ωh)²/8 ≈ 2e-7 of the
// cyclic part at h = 0.1 ms, f = 2 Hz, and the lag smooths it further.
TEST(ActuatorLag, Equation11LoadMatchesTheClosedForm) {
  const double A = 40e3, f = 2.0, w = 2 * std::numbers::pi * f, phase = -std::numbers::pi / 2, tau = 0.03, h = 1e-4;
  bedtwin::loading::FirstOrderLag lag([&](double t) { return 0.5 * A * (std::sin(w * t + phase) + 1.0); }, tau, h);
  double worst = 0, peak = -1e300, t_peak = 0;
  for (int k = 0; k <= 20000; ++k) {  // 2 s; between the grid points every seventh step
    const double t = k * h + (k % 7 == 3 ? 0.37 * h : 0.0);
    const double y = lag(t);
    worst = std::max(worst, std::abs(y - lagged_eq11(t, A, w, phase, tau)));
    if (t > 1.5 && y > peak) peak = y, t_peak = t;  // the last cycle, the transient gone (e^{−50})
  }
  EXPECT_LT(worst, 1e-7 * A);
  const double wt = w * tau;
  EXPECT_NEAR(peak - 0.5 * A, 0.5 * A / std::sqrt(1 + wt * wt), 1e-4 * A);  // attenuated cyclic part
  // The command peaks at ωt + φ = π/2 + 2π·3 in the last cycle; the force a delay later.
  const double t_command_peak = (std::numbers::pi / 2 - phase + 6 * std::numbers::pi) / w;
  EXPECT_NEAR(t_peak - t_command_peak, std::atan(wt) / w, 1.5 * h);
  // Without a lag: the command itself.
  bedtwin::loading::FirstOrderLag none([&](double t) { return 3.0 * t; }, 0.0, h);
  EXPECT_EQ(none(0.123), 3.0 * 0.123);
}

// The force at t depends on t alone: asked in order, out of order, after a jump or again after a
// later time, every value is the same to the bit (what a resumed run relies on).
TEST(ActuatorLag, TheForceDependsOnTheTimeAlone) {
  const double h = 2.5e-4;
  auto command = [](double t) { return t < 0.05 ? 1e4 * t : 500.0 + 300.0 * std::sin(40.0 * t); };  // a ramp, then a sine
  bedtwin::loading::FirstOrderLag in_order(command, 0.02, h);
  std::vector<double> times, forces;
  for (int k = 0; k <= 2000; ++k) {
    times.push_back(k * h + (k % 5 == 0 ? 0.5 * h : 0.0));
    forces.push_back(in_order(times.back()));
  }
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::size_t> pick(0, times.size() - 1);
  bedtwin::loading::FirstOrderLag shuffled(command, 0.02, h);
  for (int n = 0; n < 300; ++n) {
    const std::size_t i = pick(rng);
    ASSERT_EQ(shuffled(times[i]), forces[i]) << "t = " << times[i];
  }
  // A step time accumulated by an integrator lands within rounding of k·h: the same force.
  double t = 0;
  for (int k = 0; k < 1001; ++k) t += h;
  EXPECT_NE(t, 1001 * h);
  EXPECT_EQ(shuffled(t), forces[1001]);
  EXPECT_EQ(shuffled(1001 * h * (1 - 1e-13)), forces[1001]);  // just below the grid point
  EXPECT_EQ(shuffled(1001 * h * (1 + 1e-13)), forces[1001]);  // just above
}

// A step command: y = 1 − e^{−t/τ} exactly (the step is on the grid: the command jumps between
// t = 0 and the first grid point, so the check starts at the first).
TEST(ActuatorLag, StepResponseAndBadArguments) {
  const double tau = 0.01, h = 1e-3;
  bedtwin::loading::FirstOrderLag lag([](double t) { return t > 0 ? 1.0 : 0.0; }, tau, h);
  for (int k = 1; k <= 100; ++k) {
    const double t = k * h;
    // Between 0 and h the command rises linearly to 1: y(h) = 1 − (τ/h)(1 − e^{−h/τ}); after it the free decay.
    const double yh = 1.0 - tau / h * -std::expm1(-h / tau);
    EXPECT_NEAR(lag(t), 1.0 - (1.0 - yh) * std::exp(-(t - h) / tau), 1e-14) << "t = " << t;
  }
  EXPECT_THROW(bedtwin::loading::FirstOrderLag([](double) { return 0.0; }, -0.01, h), std::invalid_argument);
  EXPECT_THROW(bedtwin::loading::FirstOrderLag([](double) { return 0.0; }, 0.01, 0.0), std::invalid_argument);
  EXPECT_THROW(lag(-1.0), std::invalid_argument);
}
