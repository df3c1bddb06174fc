#include "analysis/synth.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "analysis/causes.h"
#include "analysis/signal.h"
#include "solver/common/atomic_file.h"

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

  SynthResult out;
  out.log = read_through_sensors(sim, spec.sensors, t_prog0, t_prog1, spec.name.empty() ? "bench run " + std::to_string(spec.seed) : spec.name,
                                 configuration, program, rng);
  out.truth = std::move(truth);
  return out;
}

BenchLog read_through_sensors(const SimResult& sim, const SensorModel& s, double t_prog0, double t_prog1, const std::string& name,
                              const json& configuration, const json& program, std::mt19937_64& rng) {
  const double row_rate = std::max({s.acc_rate, s.force_rate, s.disp_rate});
  auto every = [&](double r) {
    const double k = row_rate / r;
    if (std::abs(k - std::round(k)) > 1e-9) throw std::invalid_argument("synth: sample rates must divide the fastest one");
    return static_cast<std::size_t>(std::round(k));
  };
  BenchLog log;
  log.name = name;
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
    if (!sim.channels.count(sp.name)) continue;  // a model without this sensor
    Channel c;
    c.name = sp.name, c.quantity = sp.quantity, c.unit = sp.unit, c.scale = sp.scale, c.sleeper = sp.sleeper;
    c.extra = sp.extra;
    c.values = read_sensor(sim, sp.name, t_prog0, log.time, every(sp.rate), sp.rate, sp.noise, sp.step, rng);
    log.channels.push_back(std::move(c));
  }
  return log;
}

}  // namespace bedtwin::analysis

namespace bedtwin::analysis {

SimResult coupled_run_channels(const std::string& series_csv, const loading::LoadingProgram& prog) {
  std::ifstream in(series_csv);
  if (!in) throw std::invalid_argument("cannot read the coupled run's series '" + series_csv + "'");
  std::string header;
  std::getline(in, header);
  std::vector<std::string> cols;
  {
    std::stringstream hs(header);
    std::string c;
    while (std::getline(hs, c, ',')) cols.push_back(c);
  }
  auto col = [&](const std::string& name) {
    for (std::size_t i = 0; i < cols.size(); ++i)
      if (cols[i] == name) return i;
    throw std::invalid_argument(series_csv + ": no column '" + name + "' (a coupled run's series.csv is expected)");
  };
  const std::size_t ct = col("time_s"), cs = col("sleeper_settlement_m"), ca = col("sleeper_acceleration_m/s^2"), cf = col("actuator_load_N");
  SimResult r;
  r.quantity = {{"F4", "force"}, {"P4", "oil_pressure"}, {"acc_s4", "acceleration"}, {"set_s4", "settlement"}};
  // The ballast displacement transducer under the sleeper: the scene's monitoring point "b4".
  std::size_t cb = cols.size();
  for (std::size_t i = 0; i < cols.size(); ++i)
    if (cols[i] == "pointb4_displacement_m") cb = i;
  if (cb < cols.size()) r.quantity["disp_b4"] = "ballast_displacement";
  // The neighbours, where the run made sleepers 3 and 5 flexible too (bed.sleepers): their
  // actuators' forces and their settlement transducers.
  struct Neighbour {
    std::size_t settle, load;
    double s0;
    const char* force;
    const char* set;
  };
  std::vector<Neighbour> neighbours;
  for (const auto& [tag, force, set] : {std::tuple{"sleeper3", "F3", "set_s3"}, std::tuple{"sleeper5", "F5", "set_s5"}}) {
    std::size_t ns = cols.size(), nl = cols.size();
    for (std::size_t i = 0; i < cols.size(); ++i) {
      if (cols[i] == std::string(tag) + "_settlement_m") ns = i;
      if (cols[i] == std::string(tag) + "_load_N") nl = i;
    }
    if (ns < cols.size() && nl < cols.size()) {
      neighbours.push_back({ns, nl, std::nan(""), force, set});
      r.quantity[force] = "force";
      r.quantity[set] = "settlement";
    }
  }
  // The oil pressure follows the hydraulics: the command, or where the scene's actuator lags, the
  // lagged command the run writes as its own column (the calibration gain is not in it).
  std::size_t ch = cols.size();
  for (std::size_t i = 0; i < cols.size(); ++i)
    if (cols[i] == "actuator_hydraulic_N") ch = i;
  // The force of the whole actuator: a half-width bed's run carries half of it (its summary's
  // load_share; a run without a summary yet is taken as a whole sleeper's).
  double load_share = 1.0;
  const std::filesystem::path summary = std::filesystem::path(series_csv).parent_path() / "summary.json";
  if (std::filesystem::exists(summary)) {
    try {
      const json sj = json::parse(read_file(summary.string()));
      if (sj.contains("load_share") && sj["load_share"].is_number() && sj["load_share"].get<double>() > 0) load_share = sj["load_share"];
    } catch (const std::exception& e) {
      throw std::invalid_argument(summary.string() + ": not a readable coupled run summary (" + e.what() + ")");
    }
  }
  double b0 = std::nan("");
  std::string line;
  double s0 = std::nan("");
  const auto* main = prog.main_stage();
  const double pa_per_N = main ? prog.pressure_for_force(main->amplitude_N) * 1e6 / main->amplitude_N : 0.0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> v;
    std::stringstream ls(line);
    std::string c;
    while (std::getline(ls, c, ',')) v.push_back(std::stod(c));
    if (v.size() != cols.size()) throw std::invalid_argument(series_csv + ": a row with " + std::to_string(v.size()) + " cells");
    if (std::isnan(s0)) s0 = v[cs];
    r.time.push_back(v[ct]);
    r.channels["F4"].push_back(v[cf] / load_share);
    r.channels["P4"].push_back(pa_per_N * (ch < cols.size() ? v[ch] : prog.force(v[ct])[1]));
    r.channels["acc_s4"].push_back(v[ca]);
    r.channels["set_s4"].push_back(v[cs] - s0);  // the transducer is zeroed at the start
    if (cb < cols.size()) {
      if (std::isnan(b0)) b0 = v[cb];
      r.channels["disp_b4"].push_back(v[cb] - b0);
    }
    for (auto& nb : neighbours) {
      if (std::isnan(nb.s0)) nb.s0 = v[nb.settle];
      r.channels[nb.force].push_back(v[nb.load] / load_share);
      r.channels[nb.set].push_back(v[nb.settle] - nb.s0);
    }
  }
  if (r.time.size() < 16) throw std::invalid_argument(series_csv + ": fewer than 16 rows");
  r.dt = (r.time.back() - r.time.front()) / static_cast<double>(r.time.size() - 1);
  for (std::size_t k = 1; k < r.time.size(); ++k)
    if (std::abs(r.time[k] - r.time[k - 1] - r.dt) > 1e-3 * r.dt)
      throw std::invalid_argument(series_csv + ": rows are not evenly spaced in time");
  return r;
}

SynthResult synthesize_from_coupled(const std::string& run_dir, const json& program, const json& configuration,
                                    const EffectChoice& effect, std::uint64_t seed, const SensorModel& sensors,
                                    const std::string& name) {
  const loading::LoadingProgram prog = loading::parse_loading(program.at("loading"), "program.loading");
  SimResult sim = coupled_run_channels((std::filesystem::path(run_dir) / "series.csv").string(), prog);
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + 0xC0DE);
  json truth{{"effect", effect.name}, {"seed", seed}, {"source", "coupled DEM-MFBD run " + run_dir}};
  if (effect.name != "none") {
    const Cause* c = find_cause(effect.name);
    if (!c || !c->sensor_only)
      throw std::invalid_argument("a coupled run takes sensor-side effects here (accelerometer_mount, transducer_drift); put '" +
                                  effect.name + "' into the coupled scene itself");
    std::vector<double> x;
    for (const auto& cp : c->parameters) {
      const auto it = effect.parameters.find(cp.name);
      if (it == effect.parameters.end()) throw std::invalid_argument("effect " + c->name + ": give " + cp.name + " for a coupled run");
      x.push_back(it->second);
      truth["parameters"][cp.name] = it->second;
    }
    std::string variant = effect.variant.empty() && !c->variants.empty() ? "set_s4" : effect.variant;
    Extensions e;
    c->apply(e, x, variant);
    e.drift_t0 = sim.time.front();
    apply_sensor_effects(sim, e);
    if (!variant.empty()) truth["variant"] = variant;
  }
  SynthResult out;
  out.log = read_through_sensors(sim, sensors, sim.time.front(), sim.time.back() - 2 * sim.dt, name, configuration, program, rng);
  // The transducer's depth as the coupled run placed it (its summary's point "b4").
  const auto summary_path = std::filesystem::path(run_dir) / "summary.json";
  if (sim.channels.count("disp_b4") && std::filesystem::exists(summary_path)) {
    std::ifstream sf(summary_path);
    const json summary = json::parse(sf, nullptr, false);
    if (summary.is_object() && summary.contains("points") && summary["points"].is_array())
      for (const auto& p : summary["points"])
        if (p.value("point", std::string()) == "b4") {
          // Where its stones are (their mean depth when the run began), else where it was put.
          const char* key = p.contains("stones_depth_m") ? "stones_depth_m" : "depth_m";
          if (p.contains(key) && p[key].is_number())
            for (auto& c : out.log.channels)
              if (c.name == "disp_b4") c.extra["depth_below_sleeper_mm"] = 1e3 * p[key].get<double>();
        }
  }
  out.truth = std::move(truth);
  return out;
}

}  // namespace bedtwin::analysis
