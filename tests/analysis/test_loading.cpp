// Bench loading programs: Eq. 11 forces, Eq. 12 frequency, the pressure calibration, validation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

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
