#include "analysis/synth.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include "analysis/causes.h"
#include "analysis/signal.h"

namespace bedtwin::analysis {

EffectChoice parse_effect(const std::string& text) {
  EffectChoice e;
  const auto eq = text.find('=');
  e.name = text.substr(0, eq);
  if (e.name != "none" && !find_cause(e.name)) {
    std::string names = "none";
    for (const auto& c : cause_library()) names += ", " + c.name;
    throw std::invalid_argument("unknown effect '" + e.name + "' (one of: " + names + ")");
  }
  if (eq == std::string::npos) return e;
  const Cause* c = find_cause(e.name);
  std::string rest = text.substr(eq + 1);
  std::size_t pos = 0;
  while (pos < rest.size()) {
    const auto comma = rest.find(',', pos);
    const std::string item = rest.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    pos = comma == std::string::npos ? rest.size() : comma + 1;
    const auto colon = item.find(':');
    if (colon == std::string::npos) throw std::invalid_argument("effect parameter '" + item + "' is not key:value");
    const std::string key = item.substr(0, colon), value = item.substr(colon + 1);
    if (!c) throw std::invalid_argument("the effect 'none' takes no parameters");
    if (key == "sleeper" || key == "channel") {
      bool ok = false;
      for (const auto& v : c->variants) ok |= v == value;
      if (!ok) throw std::invalid_argument("effect " + e.name + ": '" + value + "' is not a " + key + " it can act on");
      e.variant = value;
      continue;
    }
    bool known = false;
    for (const auto& p : c->parameters) known |= p.name == key;
    if (!known) throw std::invalid_argument("effect " + e.name + " has no parameter '" + key + "'");
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != value.size() || !std::isfinite(v)) throw std::invalid_argument("effect " + e.name + ": '" + key + "' needs a number, got '" + value + "'");
    e.parameters[key] = v;
  }
  return e;
}

json default_bench_program(double pressure_MPa, double cycles) {
  return {{"type", "bench"},
          {"name", "cyclic loading " + std::to_string(static_cast<int>(pressure_MPa)) + " MPa, 2 Hz"},
          {"loading",
           {{"stages", json::array({{{"type", "cyclic"}, {"name", "cyclic"}, {"oil_pressure_MPa", pressure_MPa},
                                      {"frequency_Hz", 2.0}, {"cycles", cycles}, {"ramp_s", 0.5}}})}}}};
}

namespace {

// The log's readings of one simulated channel: anti-alias filter, sample at the channel's rate,
// add noise, quantise.
std::vector<double> read_sensor(const SimResult& sim, const std::string& ch, double t_prog0, const std::vector<double>& log_time,
                                std::size_t every, double rate, double noise, double step, std::mt19937_64& rng) {
  std::vector<double> x = sim.channels.at(ch);
  antialias(x, 1.0 / sim.dt, rate);
  std::normal_distribution<double> n(0.0, noise);
  std::vector<double> out(log_time.size(), std::nan(""));
  for (std::size_t r = 0; r < log_time.size(); r += every) {
    const double v = sample_uniform(x, sim.time.front(), sim.dt, log_time[r] + t_prog0) + n(rng);
    out[r] = step > 0 ? step * std::round(v / step) : v;
  }
  return out;
}

}  // namespace

SynthResult synthesize(const SynthSpec& spec) {
  std::mt19937_64 rng(spec.seed * 0x9E3779B97F4A7C15ULL + 0x51ED);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const json program = spec.program.is_null() || spec.program.empty() ? default_bench_program() : spec.program;
  if (!program.contains("loading")) throw std::invalid_argument("program: a bench program needs 'loading'");
  const loading::LoadingProgram prog = loading::parse_loading(program["loading"], "program.loading");
  json configuration = spec.configuration.is_object() && !spec.configuration.empty()
                           ? spec.configuration
                           : json{{"usp", true}, {"usp_stiffness_kN_per_mm", 80}, {"usp_thickness_mm", 11}, {"sleeper_spacing_mm", 600}};
  ModelParameters p = spec.model;
  apply_configuration(p, configuration);

  Extensions ext;
  json truth{{"effect", spec.effect.name}, {"seed", spec.seed}};
  if (spec.effect.name != "none") {
    const Cause* c = find_cause(spec.effect.name);
    if (!c) throw std::invalid_argument("unknown effect '" + spec.effect.name + "'");
    if (!c->applicable(p)) throw std::invalid_argument("effect " + c->name + " cannot act in this configuration (no pad fitted)");
    std::vector<double> x;
    json params = json::object();
    for (const auto& cp : c->parameters) {
      double v;
      auto it = spec.effect.parameters.find(cp.name);
      if (it != spec.effect.parameters.end()) {
        v = it->second;
        if (v < cp.lo || v > cp.hi)
          throw std::invalid_argument("effect " + c->name + ": " + cp.name + " = " + json(v).dump() + " " + cp.unit + " is outside [" +
                                      json(cp.lo).dump() + ", " + json(cp.hi).dump() + "]");
      } else {
        const double u = U(rng);
        v = cp.log_scale ? cp.synth_lo * std::pow(cp.synth_hi / cp.synth_lo, u) : cp.synth_lo + u * (cp.synth_hi - cp.synth_lo);
        if (cp.symmetric && U(rng) < 0.5) v = cp.name == "gain" ? 1.0 / v : -v;
      }
      x.push_back(v);
      params[cp.name] = v;
    }
    std::string variant = spec.effect.variant;
    if (variant.empty() && !c->variants.empty())
      variant = c->variants[std::min(c->variants.size() - 1, static_cast<std::size_t>(U(rng) * static_cast<double>(c->variants.size())))];
    c->apply(ext, x, variant);
    truth["parameters"] = params;
    if (!variant.empty()) truth["variant"] = variant;
  }

  // The recording starts an unknown time before the program and ends after it.
  const double pre = 0.3 + 1.2 * U(rng), post = 0.2 + 0.8 * U(rng);
  const double t_prog0 = -pre, t_prog1 = prog.duration() + post;
  ext.drift_t0 = t_prog0;  // the transducers are zeroed when the recording starts
  truth["log_start_program_time_s"] = t_prog0;
  SimOptions so;
  so.t_start = t_prog0 - 0.05;
  so.t_end = t_prog1 + 0.05;
  so.ripple_seed = rng();
  const SimResult sim = simulate(p, ext, prog, so);

  const SensorModel& s = spec.sensors;
  const double row_rate = std::max({s.acc_rate, s.force_rate, s.disp_rate});
  auto every = [&](double r) {
    const double k = row_rate / r;
    if (std::abs(k - std::round(k)) > 1e-9) throw std::invalid_argument("synth: sample rates must divide the fastest one");
    return static_cast<std::size_t>(std::round(k));
  };
  BenchLog log;
  log.name = spec.name.empty() ? "bench run " + std::to_string(spec.seed) : spec.name;
  log.recorded_at = "2026-03-02T10:15:00Z";
  log.time_column = "time_s";
  const auto rows = static_cast<std::size_t>(std::floor((t_prog1 - t_prog0) * row_rate)) + 1;
  for (std::size_t r = 0; r < rows; ++r) log.time.push_back(static_cast<double>(r) / row_rate);
  log.metadata = {{"configuration", configuration}, {"program", program}};
  struct Spec {
    const char* name;
    const char* quantity;
    const char* unit;
    double scale;
    int sleeper;
    double rate, noise, step;
    json extra;
  };
  const std::vector<Spec> specs = {
      {"F3", "force", "kN", 1e3, 3, s.force_rate, s.force_noise, s.force_step, json::object()},
      {"F4", "force", "kN", 1e3, 4, s.force_rate, s.force_noise, s.force_step, json::object()},
      {"F5", "force", "kN", 1e3, 5, s.force_rate, s.force_noise, s.force_step, json::object()},
      {"P4", "oil_pressure", "MPa", 1e6, 4, s.force_rate, s.pressure_noise, s.pressure_step, json::object()},
      {"acc_s4", "acceleration", "m/s^2", 1.0, 4, s.acc_rate, s.acc_noise, s.acc_step, {{"position", "sleeper_top_centre"}}},
      {"set_s3", "settlement", "mm", 1e-3, 3, s.disp_rate, s.disp_noise, s.disp_step, json::object()},
      {"set_s4", "settlement", "mm", 1e-3, 4, s.disp_rate, s.disp_noise, s.disp_step, json::object()},
      {"set_s5", "settlement", "mm", 1e-3, 5, s.disp_rate, s.disp_noise, s.disp_step, json::object()},
      {"disp_b4", "ballast_displacement", "mm", 1e-3, 4, s.disp_rate, s.disp_noise, s.disp_step, {{"depth_below_sleeper_mm", 15}}},
  };
  for (const auto& sp : specs) {
    Channel c;
    c.name = sp.name, c.quantity = sp.quantity, c.unit = sp.unit, c.scale = sp.scale, c.sleeper = sp.sleeper;
    c.extra = sp.extra;
    c.values = read_sensor(sim, sp.name, t_prog0, log.time, every(sp.rate), sp.rate, sp.noise, sp.step, rng);
    log.channels.push_back(std::move(c));
  }
  return {std::move(log), std::move(truth)};
}

}  // namespace bedtwin::analysis
