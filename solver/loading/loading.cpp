#include "solver/loading/loading.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

namespace bedtwin::loading {
namespace {

[[noreturn]] void fail(const std::string& field, const std::string& msg) { throw LoadingError(field, field + ": " + msg); }

double number(const json& o, const std::string& key, const std::string& path) {
  const auto& v = o.at(key);
  if (!v.is_number()) fail(path + "." + key, "must be a number, got " + std::string(v.type_name()));
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(path + "." + key, "must be finite");
  return x;
}

double positive(const json& o, const std::string& key, const std::string& path) {
  const double x = number(o, key, path);
  if (!(x > 0.0)) fail(path + "." + key, "must be positive, got " + json(x).dump());
  return x;
}

void only_keys(const json& o, const std::set<std::string>& allowed, const std::string& path) {
  if (!o.is_object()) fail(path, "must be an object");
  for (const auto& [k, v] : o.items())
    if (!allowed.contains(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(path + "." + k, "unknown key (expected one of: " + list + ")");
    }
}

// Linear interpolation in a strictly increasing table; outside it an error unless `extrapolate`.
double interpolate(const std::vector<double>& x, const std::vector<double>& y, double v, bool extrapolate,
                   const std::string& field, const char* what) {
  if (!extrapolate && (v < x.front() - 1e-12 || v > x.back() + 1e-12))
    fail(field, json(v).dump() + " " + what + " is outside the calibration table [" + json(x.front()).dump() + ", " +
                    json(x.back()).dump() + "] (set calibration.extrapolate to true to extrapolate)");
  std::size_t i = 1;
  while (i + 1 < x.size() && v > x[i]) ++i;
  const double s = (v - x[i - 1]) / (x[i] - x[i - 1]);
  return y[i - 1] + s * (y[i] - y[i - 1]);
}

Calibration parse_calibration(const json& j, const std::string& path) {
  only_keys(j, {"pressure_MPa", "axle_load_t", "force", "extrapolate"}, path);
  Calibration c;
  if (j.contains("pressure_MPa") != j.contains("axle_load_t"))
    fail(path, "pressure_MPa and axle_load_t come together (one table)");
  if (j.contains("pressure_MPa")) {
    for (const char* key : {"pressure_MPa", "axle_load_t"}) {
      const auto& a = j.at(key);
      if (!a.is_array() || a.size() < 2) fail(path + "." + key, "must be an array of at least two numbers");
      std::vector<double> v;
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (!a[i].is_number() || !std::isfinite(a[i].get<double>()) || !(a[i].get<double>() > 0.0))
          fail(path + "." + key + "[" + std::to_string(i) + "]", "must be a positive number");
        v.push_back(a[i].get<double>());
        if (i > 0 && !(v[i] > v[i - 1])) fail(path + "." + key + "[" + std::to_string(i) + "]", "the table must increase strictly");
      }
      (std::string(key) == "pressure_MPa" ? c.pressure_MPa : c.axle_load_t) = v;
    }
    if (c.pressure_MPa.size() != c.axle_load_t.size()) fail(path + ".axle_load_t", "must have as many rows as pressure_MPa");
  }
  if (j.contains("force")) {
    if (!j["force"].is_string()) fail(path + ".force", "must be \"axle_weight\" or \"wheel_load\"");
    c.force = j["force"].get<std::string>();
    if (c.force != "axle_weight" && c.force != "wheel_load") fail(path + ".force", "must be \"axle_weight\" or \"wheel_load\", got \"" + c.force + "\"");
  }
  if (j.contains("extrapolate")) {
    if (!j["extrapolate"].is_boolean()) fail(path + ".extrapolate", "must be true or false");
    c.extrapolate = j["extrapolate"].get<bool>();
  }
  return c;
}

}  // namespace

double Calibration::axle_load_for_pressure(double p, const std::string& field) const {
  return interpolate(pressure_MPa, axle_load_t, p, extrapolate, field, "MPa");
}
double Calibration::pressure_for_axle_load(double t, const std::string& field) const {
  return interpolate(axle_load_t, pressure_MPa, t, extrapolate, field, "t");
}
double Calibration::force_for_axle_load(double t) const {
  return t * 1000.0 * kStandardGravity * (force == "wheel_load" ? 0.5 : 1.0);
}
double Calibration::axle_load_for_force(double f) const {
  return f / (1000.0 * kStandardGravity * (force == "wheel_load" ? 0.5 : 1.0));
}
json Calibration::to_json() const {
  return {{"pressure_MPa", pressure_MPa}, {"axle_load_t", axle_load_t}, {"force", force}, {"extrapolate", extrapolate}};
}

double LoadingProgram::duration() const { return stages.empty() ? 0.0 : stages.back().start_s + stages.back().duration_s; }

const Stage& LoadingProgram::stage_at(double t, std::size_t* index) const {
  std::size_t i = 0;
  while (i + 1 < stages.size() && t >= stages[i + 1].start_s) ++i;
  if (index) *index = i;
  return stages[i];
}

std::array<double, 3> LoadingProgram::force(double t) const {
  std::array<double, 3> f{0.0, 0.0, 0.0};
  if (stages.empty() || t < 0.0 || t >= duration()) return f;
  const Stage& s = stage_at(t);
  const double tau = t - s.start_s;
  const double w = 2.0 * std::numbers::pi * s.frequency_Hz;
  for (int a = 0; a < 3; ++a) {
    if (!s.active[a]) continue;
    if (s.type == "cyclic") {
      const double ramp = tau < s.ramp_s ? 0.5 * (1.0 - std::cos(std::numbers::pi * tau / s.ramp_s)) : 1.0;
      f[a] = ramp * 0.5 * s.amplitude_N * (std::sin(w * tau + s.phase_rad[a]) + 1.0);
    }
    else if (s.type == "preload") f[a] = 0.5 * s.amplitude_N * (1.0 - std::cos(w * tau));
  }
  return f;
}

double LoadingProgram::cycles_at(double t) const {
  double n = 0.0;
  for (const auto& s : stages) {
    if (s.type == "rest" || t <= s.start_s) continue;
    n += s.frequency_Hz * std::min(t - s.start_s, s.duration_s);
  }
  return n;
}

double LoadingProgram::pressure_for_force(double f_N) const {
  Calibration c = calibration;
  c.extrapolate = true;
  return c.pressure_for_force(f_N, "calibration");
}

const Stage* LoadingProgram::main_stage() const {
  const Stage* best = nullptr;
  for (const auto& s : stages)
    if (s.type == "cyclic" && (!best || s.amplitude_N > best->amplitude_N)) best = &s;
  return best;
}

json LoadingProgram::to_json() const {
  json st = json::array();
  for (const auto& s : stages) {
    json j{{"type", s.type}, {"duration_s", s.duration_s}, {"start_s", s.start_s}};
    if (!s.name.empty()) j["name"] = s.name;
    if (s.type != "rest") {
      j["amplitude_kN"] = s.amplitude_N / 1000.0;
      j["frequency_Hz"] = s.frequency_Hz;
      j["cycles"] = s.cycles();
      j["oil_pressure_MPa"] = pressure_for_force(s.amplitude_N);
    }
    if (s.type == "cyclic") {
      std::vector<double> deg;
      for (double p : s.phase_rad) deg.push_back(p * 180.0 / std::numbers::pi);
      j["phases_deg"] = deg;
      if (s.ramp_s > 0.0) j["ramp_s"] = s.ramp_s;
    }
    st.push_back(j);
  }
  return {{"stages", st}, {"calibration", calibration.to_json()}, {"duration_s", duration()}};
}

LoadingProgram parse_loading(const json& j, const std::string& path) {
  only_keys(j, {"stages", "calibration", "actuator_max_kN", "max_frequency_Hz"}, path);
  LoadingProgram p;
  if (j.contains("calibration")) p.calibration = parse_calibration(j["calibration"], path + ".calibration");
  if (j.contains("actuator_max_kN")) p.limits.max_force_kN = positive(j, "actuator_max_kN", path);
  if (j.contains("max_frequency_Hz")) p.limits.max_frequency_Hz = positive(j, "max_frequency_Hz", path);
  if (!j.contains("stages") || !j["stages"].is_array() || j["stages"].empty())
    fail(path + ".stages", "must be a non-empty array of stages");
  if (j["stages"].size() > 1000) fail(path + ".stages", "at most 1000 stages");
  double t = 0.0;
  for (std::size_t i = 0; i < j["stages"].size(); ++i) {
    const std::string sp = path + ".stages[" + std::to_string(i) + "]";
    const json& sj = j["stages"][i];
    if (!sj.is_object()) fail(sp, "must be an object");
    Stage s;
    if (!sj.contains("type") || !sj["type"].is_string()) fail(sp + ".type", "must be \"cyclic\", \"preload\" or \"rest\"");
    s.type = sj["type"].get<std::string>();
    if (s.type != "cyclic" && s.type != "preload" && s.type != "rest")
      fail(sp + ".type", "must be \"cyclic\", \"preload\" or \"rest\", got \"" + s.type + "\"");
    if (s.type == "rest") only_keys(sj, {"type", "name", "duration_s"}, sp);
    else
      only_keys(sj, {"type", "name", "amplitude_kN", "oil_pressure_MPa", "axle_load_t", "frequency_Hz", "train_speed_kmh",
                     "bogie_distance_m", "cycles", "duration_s", "phases_deg", "actuators", "ramp_s"},
                sp);
    if (sj.contains("name")) {
      if (!sj["name"].is_string()) fail(sp + ".name", "must be a string");
      s.name = sj["name"].get<std::string>();
    }
    if (s.type != "rest") {
      const int given = int(sj.contains("amplitude_kN")) + int(sj.contains("oil_pressure_MPa")) + int(sj.contains("axle_load_t"));
      if (given != 1) fail(sp, "give the amplitude exactly once: amplitude_kN, oil_pressure_MPa or axle_load_t");
      if (sj.contains("amplitude_kN")) s.amplitude_N = 1000.0 * positive(sj, "amplitude_kN", sp);
      else if (sj.contains("oil_pressure_MPa"))
        s.amplitude_N = p.calibration.force_for_pressure(positive(sj, "oil_pressure_MPa", sp), sp + ".oil_pressure_MPa");
      else s.amplitude_N = p.calibration.force_for_axle_load(positive(sj, "axle_load_t", sp));
      if (s.amplitude_N > 1000.0 * p.limits.max_force_kN)
        fail(sp, "amplitude " + json(s.amplitude_N / 1000.0).dump() + " kN exceeds the actuator limit of " +
                     json(p.limits.max_force_kN).dump() + " kN");
      const bool direct = sj.contains("frequency_Hz");
      const bool speed = sj.contains("train_speed_kmh") || sj.contains("bogie_distance_m");
      if (direct == speed) fail(sp, "give frequency_Hz, or train_speed_kmh with bogie_distance_m (Eq. 12), not both");
      if (direct) s.frequency_Hz = positive(sj, "frequency_Hz", sp);
      else {
        if (!sj.contains("train_speed_kmh") || !sj.contains("bogie_distance_m"))
          fail(sp, "train_speed_kmh and bogie_distance_m come together");
        s.frequency_Hz = 1000.0 * positive(sj, "train_speed_kmh", sp) / (3600.0 * positive(sj, "bogie_distance_m", sp));
      }
      if (s.frequency_Hz > p.limits.max_frequency_Hz)
        fail(sp + (direct ? ".frequency_Hz" : ".train_speed_kmh"),
             "frequency " + json(s.frequency_Hz).dump() + " Hz exceeds the actuator limit of " + json(p.limits.max_frequency_Hz).dump() + " Hz");
      if (sj.contains("cycles") == sj.contains("duration_s")) fail(sp, "give the length once: cycles or duration_s");
      s.duration_s = sj.contains("cycles") ? positive(sj, "cycles", sp) / s.frequency_Hz : positive(sj, "duration_s", sp);
      if (sj.contains("phases_deg")) {
        if (s.type != "cyclic") fail(sp + ".phases_deg", "only cyclic stages have phases (a preload is in phase)");
        const auto& a = sj["phases_deg"];
        if (!a.is_array() || a.size() != 3) fail(sp + ".phases_deg", "must be three numbers (F3, F4, F5)");
        for (int k = 0; k < 3; ++k) {
          if (!a[k].is_number() || !std::isfinite(a[k].get<double>())) fail(sp + ".phases_deg[" + std::to_string(k) + "]", "must be a finite number");
          s.phase_rad[k] = a[k].get<double>() * std::numbers::pi / 180.0;
        }
      }
      if (sj.contains("ramp_s")) {
        if (s.type != "cyclic") fail(sp + ".ramp_s", "only cyclic stages ramp in");
        s.ramp_s = positive(sj, "ramp_s", sp);
        if (s.ramp_s > s.duration_s) fail(sp + ".ramp_s", "the ramp is longer than the stage");
      }
      if (sj.contains("actuators")) {
        const auto& a = sj["actuators"];
        if (!a.is_array() || a.empty()) fail(sp + ".actuators", "must be a non-empty array of names from F3, F4, F5");
        s.active = {false, false, false};
        for (std::size_t k = 0; k < a.size(); ++k) {
          const std::string n = a[k].is_string() ? a[k].get<std::string>() : "";
          if (n != "F3" && n != "F4" && n != "F5") fail(sp + ".actuators[" + std::to_string(k) + "]", "must be \"F3\", \"F4\" or \"F5\"");
          s.active[n[1] - '3'] = true;
        }
      }
    } else {
      if (!sj.contains("duration_s")) fail(sp + ".duration_s", "a rest stage needs duration_s");
      s.duration_s = positive(sj, "duration_s", sp);
    }
    s.start_s = t;
    t += s.duration_s;
    if (t > p.limits.max_duration_s)
      fail(sp, "the program would last " + json(t).dump() + " s, more than the limit of " + json(p.limits.max_duration_s).dump() + " s");
    p.stages.push_back(s);
  }
  return p;
}

}  // namespace bedtwin::loading
