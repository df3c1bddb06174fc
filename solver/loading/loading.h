#pragma once
// Bench loading programs (docs/loading.md): the three phased actuators F3–F5 on sleepers 3–5.
//
// A loading program is a list of stages run one after the other:
//   - "cyclic": the study's Eq. 11, F_i(t) = ½·A0·[sin(2πft + φ_i) + 1] with φ = 0, −π/2, −π for
//     F3, F4, F5 by default; t is the time since the stage began; optionally faded in over
//     ramp_s seconds (a real bench does not jump to ½·A0).
//   - "preload": the compaction preload, all three actuators in phase, F = ½·A·[1 − cos(2πft)]
//     (a cosine load that starts from zero), 5–10 kN at 2 Hz for 50 cycles in the study.
//   - "rest": no actuator force for a duration.
// The amplitude A0 is given directly (amplitude_kN), as oil pressure (oil_pressure_MPa) or as an
// axle load (axle_load_t); pressure → axle load goes through an explicit calibration table with
// linear interpolation (default: the study's 15/20/25 MPa → 18.8/25/31 t) and axle load → force
// through a stated interpretation (the actuator force is the axle weight, or the wheel load).
// The frequency is given directly (frequency_Hz) or from a train speed and bogie distance
// (Eq. 12: f = 1000·v / (3600·l), v in km/h, l in m). Length by cycles or duration_s.
#include <array>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin::loading {

using nlohmann::json;

inline constexpr double kStandardGravity = 9.80665;  // m/s², axle load (t) → weight (N)

// A loading program that cannot run; `field` is the JSON path of the offending key.
class LoadingError : public std::runtime_error {
 public:
  LoadingError(std::string field, const std::string& message)
      : std::runtime_error(message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

struct Calibration {
  // [paper] oil pressure → axle load of the bench: 15 → 18.8 t, 20 → 25 t, 25 → 31 t.
  std::vector<double> pressure_MPa{15.0, 20.0, 25.0};
  std::vector<double> axle_load_t{18.8, 25.0, 31.0};
  // How the actuator amplitude A0 relates to the axle load: "axle_weight" (A0 = m·g, the reading
  // under which all three table rows fit one piston area ≈ 0.0122 m²) or "wheel_load" (m·g/2).
  std::string force = "axle_weight";
  bool extrapolate = false;  // outside the table: error unless asked for

  double axle_load_for_pressure(double p_MPa, const std::string& field) const;
  double pressure_for_axle_load(double t, const std::string& field) const;
  double force_for_axle_load(double t) const;  // N
  double axle_load_for_force(double f_N) const;
  double force_for_pressure(double p_MPa, const std::string& field) const { return force_for_axle_load(axle_load_for_pressure(p_MPa, field)); }
  double pressure_for_force(double f_N, const std::string& field) const { return pressure_for_axle_load(axle_load_for_force(f_N), field); }
  json to_json() const;
};

struct Stage {
  std::string type;          // cyclic | preload | rest
  std::string name;
  double amplitude_N = 0.0;  // A0
  double frequency_Hz = 0.0;
  double duration_s = 0.0;
  double start_s = 0.0;      // program time at which the stage begins
  std::array<double, 3> phase_rad{0.0, -1.5707963267948966, -3.141592653589793};
  std::array<bool, 3> active{true, true, true};
  double ramp_s = 0.0;  // cyclic: force scaled by ½(1 − cos(πτ/ramp_s)) over the first ramp_s (0: Eq. 11 from the first instant)
  double cycles() const { return frequency_Hz * duration_s; }
};

struct ActuatorLimits {
  double max_force_kN = 500.0;      // per actuator
  double max_frequency_Hz = 30.0;
  double max_duration_s = 86400.0;  // one day of loading at most in one program
};

struct LoadingProgram {
  std::vector<Stage> stages;
  Calibration calibration;
  ActuatorLimits limits;

  double duration() const;
  // The commanded force of actuators F3, F4, F5 (N, pressing down) at program time t.
  std::array<double, 3> force(double t) const;
  // The stage running at time t (the last one after the end), and its index.
  const Stage& stage_at(double t, std::size_t* index = nullptr) const;
  // Load cycles completed by time t over all cyclic and preload stages.
  double cycles_at(double t) const;
  // The oil pressure that commands force f through the calibration (MPa), extrapolating.
  double pressure_for_force(double f_N) const;
  // The cyclic stage with the largest amplitude (the main loading), or nullptr.
  const Stage* main_stage() const;
  json to_json() const;  // resolved: every stage with amplitude_kN, frequency_Hz, duration_s
};

// Parses and validates `j` (the "loading" object of a bench program); `path` prefixes fields in
// errors. Unknown keys are errors naming them.
LoadingProgram parse_loading(const json& j, const std::string& path = "loading");

}  // namespace bedtwin::loading
