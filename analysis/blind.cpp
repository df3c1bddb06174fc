#include "analysis/blind.h"

#include <cmath>
#include <filesystem>
#include <map>

#include "analysis/causes.h"
#include "analysis/synth.h"

namespace bedtwin::analysis {

const BlindTolerance* blind_tolerance(const std::string& cause) {
  static const std::map<std::string, BlindTolerance> t = {
      {"subgrade", {"stiffness", 0.25}},         {"breakage", {"rate", 0.20}},
      {"usp_viscoelastic", {"dynamic_ratio", 0.10}}, {"actuator_dynamics", {"lag", 0.15}},
      {"accelerometer_mount", {"frequency", 0.05}},  {"transducer_drift", {"rate", 0.15}},
      {"hanging_sleeper", {"gap", 0.20}},        {"load_calibration", {"gain", 0.03}},
  };
  const auto it = t.find(cause);
  return it == t.end() ? nullptr : &it->second;
}

bool BlindCase::pass() const {
  if (effect == "none") return name_ok;
  return name_ok && variant_ok && parameter_ok && reduction >= 0.30;
}

json BlindCase::to_json() const {
  return {{"effect", effect},       {"seed", seed},
          {"truth", truth},         {"verdict", diagnosis.verdict},
          {"named", named},         {"name_ok", name_ok},
          {"variant_ok", variant_ok}, {"parameter_error", parameter_error},
          {"parameter_ok", parameter_ok}, {"reduction", reduction},
          {"pass", pass()},         {"wall_s", diagnosis.wall_s}};
}

BlindCase run_blind_case(const std::string& effect, std::uint64_t seed, const std::string& work_dir, const DiagnoseOptions& o) {
  SynthSpec spec;
  spec.effect.name = effect;
  spec.seed = seed;
  spec.model = o.model;
  const SynthResult s = synthesize(spec);
  const std::string dir = (std::filesystem::path(work_dir) / (effect + "-" + std::to_string(seed))).string();
  write_bench_log(dir, s.log, 9);
  const BenchLog log = read_bench_log(dir);  // blind: the log as written, nothing else

  BlindCase c;
  c.effect = effect, c.seed = seed, c.truth = s.truth;
  c.diagnosis = diagnose(log, json(), o);
  const Diagnosis& d = c.diagnosis;
  c.named = d.chosen.empty() ? d.verdict : d.chosen.front().name;
  const double before = std::sqrt(d.base_J_held), after = std::sqrt(d.final_J_held);
  c.reduction = before > 0 ? 1.0 - after / before : 0.0;
  if (effect == "none") {
    c.name_ok = d.verdict == "none";
    return c;
  }
  c.name_ok = d.verdict == "cause" && c.named == effect;
  if (!c.name_ok || d.chosen.empty()) {
    c.parameter_ok = c.variant_ok = false;
    return c;
  }
  const CauseFit& f = d.chosen.front();
  if (s.truth.contains("variant")) c.variant_ok = f.variant == s.truth["variant"].get<std::string>();
  const BlindTolerance* tol = blind_tolerance(effect);
  for (std::size_t k = 0; k < f.parameter_names.size(); ++k)
    if (tol && f.parameter_names[k] == tol->parameter) {
      const double truth = s.truth["parameters"][tol->parameter].get<double>();
      c.parameter_error = std::abs(f.values[k] - truth) / std::abs(truth);
      c.parameter_ok = c.parameter_error <= tol->relative;
    }
  return c;
}

json blind_benchmark(int cases, std::uint64_t seed0, const std::string& work_dir,
                     const std::function<void(const BlindCase&, int)>& on_case) {
  std::vector<std::string> classes{"none"};
  for (const auto& c : cause_library()) classes.push_back(c.name);
  std::map<std::string, std::map<std::string, int>> confusion;
  std::map<std::string, std::vector<double>> errors, gains;
  json all = json::array();
  int passed = 0;
  double wall = 0;
  for (int i = 0; i < cases; ++i) {
    const std::string effect = classes[static_cast<std::size_t>(i) % classes.size()];
    const BlindCase c = run_blind_case(effect, seed0 + static_cast<std::uint64_t>(i), work_dir);
    confusion[effect][c.named]++;
    if (c.name_ok && effect != "none") errors[effect].push_back(c.parameter_error);
    if (effect != "none") gains[effect].push_back(c.reduction);
    passed += c.pass() ? 1 : 0;
    wall += c.diagnosis.wall_s;
    all.push_back(c.to_json());
    if (on_case) on_case(c, i);
  }
  json per = json::object();
  for (const auto& cls : classes) {
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? std::nan("") : s / static_cast<double>(v.size());
    };
    auto mx = [](const std::vector<double>& v) {
      double m = 0;
      for (double x : v) m = std::max(m, x);
      return v.empty() ? std::nan("") : m;
    };
    per[cls] = {{"confusion", confusion[cls]}, {"mean_parameter_error", mean(errors[cls])}, {"max_parameter_error", mx(errors[cls])},
                {"mean_reduction", mean(gains[cls])}};
  }
  return {{"cases", cases}, {"passed", passed}, {"classes", classes}, {"per_class", per}, {"mean_wall_s", cases ? wall / cases : 0.0},
          {"results", all}};
}

}  // namespace bedtwin::analysis
