// Bench, comparison and diagnosis programs: the reduced bench model's prediction of a loading
// program, and the analysis of a stored bench log, as jobs of the worker (docs/programs.md).
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>

#include "analysis/benchlog.h"
#include "analysis/diagnose.h"
#include "analysis/reduce.h"
#include "analysis/report.h"
#include "analysis/signal.h"
#include "analysis/track_model.h"
#include "db/run_file.h"
#include "solver/common/atomic_file.h"
#include "solver/loading/loading.h"
#include "solver/dem/resume_journal.h"
#include "solver/program/worker_internal.h"

namespace bedtwin::program::detail {

namespace fs = std::filesystem;

namespace {

const std::set<std::string> kBenchKeys = {"type", "name", "description", "loading", "configuration", "model", "output_rate_Hz"};
const std::set<std::string> kLogKeys = {"type", "name", "description", "log", "measurement_id", "program", "model"};


analysis::ModelParameters model_of(const json& p) {
  if (!p.contains("model")) return {};
  try {
    return analysis::read_model_file(p["model"]);
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    throw ProgramError(w.substr(0, w.find(':')), w);
  }
}

loading::LoadingProgram loading_of(const json& p, const std::string& path) {
  try {
    return loading::parse_loading(p, path);
  } catch (const loading::LoadingError& e) {
    throw ProgramError(e.field(), e.what());
  }
}

analysis::BenchLog log_of(const json& p, const std::string& base_dir) {
  if (!p.contains("log") || !p["log"].is_string())
    throw ProgramError("log", "'log' must be the folder of a bench log (the server sets it from measurement_id)");
  fs::path dir = p["log"].get<std::string>();
  if (dir.is_relative()) dir = fs::path(base_dir) / dir;
  try {
    return analysis::read_bench_log(dir.string());
  } catch (const analysis::BenchLogError& e) {
    throw ProgramError("log", std::string("log: ") + e.what());
  }
}


double output_rate(const json& p) {
  if (!p.contains("output_rate_Hz")) return 1000.0;
  if (!p["output_rate_Hz"].is_number() || !(p["output_rate_Hz"].get<double>() >= 10.0) || p["output_rate_Hz"].get<double>() > 5000.0)
    throw ProgramError("output_rate_Hz", "'output_rate_Hz' must be a number from 10 to 5000");
  return p["output_rate_Hz"].get<double>();
}


const std::map<std::string, std::string>& si_units() {
  static const std::map<std::string, std::string> u = {{"force", "N"}, {"oil_pressure", "Pa"}, {"acceleration", "m/s^2"},
                                                      {"settlement", "m"}, {"ballast_displacement", "m"}};
  return u;
}

// The bench model's channels at `rate`, anti-alias filtered, as run-file series.
std::vector<db::Series> channel_series(const analysis::SimResult& r, double rate) {
  const auto every = std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(1.0 / (rate * r.dt))));
  std::vector<db::Series> out;
  db::Series t{"time", "s", {}, {}};
  for (std::size_t k = 0; k < r.time.size(); k += every) t.values.push_back(r.time[k]);
  out.push_back(std::move(t));
  for (const auto& [name, values] : r.channels) {
    std::vector<double> x = values;
    if (every > 1) analysis::antialias(x, 1.0 / r.dt, 1.0 / (r.dt * every));
    db::Series s{name, si_units().at(r.quantity.at(name)), {}, {{"quantity", r.quantity.at(name)}}};
    for (std::size_t k = 0; k < x.size(); k += every) s.values.push_back(x[k]);
    out.push_back(std::move(s));
  }
  return out;
}

int run_bench(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  const auto t0 = std::chrono::steady_clock::now();
  const loading::LoadingProgram prog = loading_of(p["loading"], "loading");
  analysis::ModelParameters mp = model_of(p);
  if (p.contains("configuration")) analysis::apply_configuration(mp, p["configuration"]);
  emit_started(o, info, false);
  ProgressEvents progress(o);
  progress(0, info.total_steps, 0.0);
  const analysis::SimResult r = analysis::simulate(mp, {}, prog, {0.0, -1.0, 1});
  progress(info.total_steps, info.total_steps, prog.duration());
  json summary{{"type", info.type}, {"name", info.name}, {"model", "reduced"}, {"code_version", kVersion},
               {"sim_time_s", prog.duration()}, {"steps", info.total_steps}, {"loading", prog.to_json()}};
  for (const char* ch : {"set_s3", "set_s4", "set_s5", "disp_b4"}) summary["final_" + std::string(ch) + "_m"] = r.channels.at(ch).back();
  double peak = 0;
  for (double v : r.channels.at("acc_s4")) peak = std::max(peak, std::abs(v));
  summary["peak_acc_s4_m_s2"] = peak;
  summary["peak_link_force_N"] = r.peak_link_force;
  const auto f = analysis::natural_frequencies(mp, {});
  summary["natural_frequencies_Hz"] = std::vector<double>(f.begin(), f.begin() + std::min<std::size_t>(5, f.size()));
  summary["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  summary["files"] = {{"results", "results.h5"}};
  write_results(dir, text, summary, channel_series(r, output_rate(p)));
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

// Measured, base and extended model of every deterministic channel on a 100 Hz grid of program
// time (the dashboard overlays them); acceleration is compared by its spectrum and left out.
std::vector<db::Series> diagnosis_series(const analysis::BenchLog& log, const json& program, const analysis::DiagnoseOptions& o,
                                         const analysis::Diagnosis& d) {
  const auto [prog, mp] = analysis::setup_for_log(log, program, o.model);
  const analysis::Comparator cmp(log, prog, o.compare);
  const analysis::SimOptions so{cmp.sim_start(), cmp.sim_end(), o.ripple_seed};
  const analysis::SimResult base = analysis::simulate(mp, {}, prog, so);
  const analysis::SimResult ext = analysis::simulate(mp, d.extensions, prog, so);
  const double sb = cmp.refine_shift(base), se = cmp.refine_shift(ext);
  const analysis::Comparator::Window w{cmp.train().t0, cmp.held_out().t1};
  std::vector<db::Series> out;
  db::Series t{"time", "s", {}, {}};
  for (double x = w.t0; x < w.t1; x += 0.01) t.values.push_back(x);
  for (const auto& m : cmp.channels()) {
    if (m.spectral) continue;
    const analysis::Aligned ab = cmp.aligned(base, sb, m.name, w), ae = cmp.aligned(ext, se, m.name, w);
    if (ab.t.size() < 2) continue;
    db::Series sm{m.name + "_measured", m.unit, {}, {{"quantity", m.quantity}}}, sbs{m.name + "_base", m.unit, {}, {{"quantity", m.quantity}}},
        ses{m.name + "_extended", m.unit, {}, {{"quantity", m.quantity}}};
    std::size_t i = 0, j = 0;
    for (double x : t.values) {
      while (i + 1 < ab.t.size() && ab.t[i + 1] <= x) ++i;
      while (j + 1 < ae.t.size() && ae.t[j + 1] <= x) ++j;
      sm.values.push_back(ab.meas[i]);
      sbs.values.push_back(ab.sim[i]);
      ses.values.push_back(ae.t.empty() ? std::nan("") : ae.sim[j]);
    }
    out.push_back(std::move(sm)), out.push_back(std::move(sbs)), out.push_back(std::move(ses));
  }
  out.insert(out.begin(), std::move(t));
  return out;
}

int run_log_analysis(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  const analysis::BenchLog log = log_of(p, o.base_dir);
  const json program = p.contains("program") ? p["program"] : json();
  analysis::DiagnoseOptions d;
  d.model = model_of(p);
  emit_started(o, info, false);
  ProgressEvents progress(o);
  json summary;
  std::vector<db::Series> series;
  if (info.type == "comparison") {
    summary = analysis::compare_log(log, program, d.model);
    const std::string report = analysis::write_comparison_report((dir / "report").string(), log, program, d.model);
    summary["report"] = fs::relative(report, dir).string();
    analysis::Diagnosis none;
    none.verdict = "none";
    series = diagnosis_series(log, program, d, none);
  } else {
    d.on_fit = [&](int done, int total) { progress(done, std::max<std::int64_t>(total, info.total_steps), 0.0); };
    const analysis::Diagnosis r = analysis::diagnose(log, program, d);
    summary = r.to_json();
    const std::string report = analysis::write_diagnosis_report((dir / "report").string(), log, program, d, r);
    summary["report"] = fs::relative(report, dir).string();
    series = diagnosis_series(log, program, d, r);
  }
  progress(info.total_steps, info.total_steps, 0.0);
  summary["type"] = info.type;
  summary["name"] = info.name;
  summary["code_version"] = kVersion;
  summary["steps"] = info.total_steps;
  if (p.contains("measurement_id")) summary["measurement_id"] = p["measurement_id"];
  summary["files"] = {{"results", "results.h5"}, {"report", summary["report"]}};
  write_results(dir, text, summary, std::move(series));
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

}  // namespace

int stopped_exit(const WorkerOptions& o, const std::string& why, const std::string& resume_dir) {
  dem::ResumePoint rp;
  try {
    rp = dem::read_resume_point(resume_dir);
  } catch (const std::exception&) {  // unreadable: as if none (the next run starts over)
    dem::clear_resume_points(resume_dir);
  }
  if (rp.stage.empty()) {
    if (o.emit) o.emit(json{{"event", "stopped"}, {"message", why + "; nothing saved yet, the next run starts over"}});
    return kExitStopped;
  }
  if (o.emit)
    o.emit(json{{"event", "checkpointed"}, {"sim_time", rp.simulated_s}, {"checkpoint", resume_dir + "/resume.json"},
                {"message", why + "; resumes from '" + rp.detail + "'"}});
  return kExitCheckpointed;
}

void only(const json& p, const std::set<std::string>& keys) {
  for (const auto& [k, v] : p.items())
    if (!keys.contains(k)) {
      std::string list;
      for (const auto& a : keys) list += (list.empty() ? "" : ", ") + a;
      throw ProgramError(k, "unknown key '" + k + "' (accepted: " + list + ")");
    }
}

std::string name_of(const json& p, const std::string& fallback) {
  if (!p.contains("name")) return fallback;
  if (!p["name"].is_string() || p["name"].get<std::string>().size() > 200)
    throw ProgramError("name", "'name' must be a string of at most 200 characters");
  return p["name"].get<std::string>();
}

void write_results(const fs::path& dir, const std::string& text, const json& summary, std::vector<db::Series> series) {
  db::RunFileContents rc;
  rc.program_json = text;
  rc.code_version = kVersion;
  rc.summary_json = summary.dump();
  rc.series = std::move(series);
  db::write_run_file((dir / "results.h5").string(), rc);
}

bool is_analysis_type(const std::string& type) { return type == "bench" || type == "comparison" || type == "diagnosis"; }

ProgramInfo validate_analysis_program(const json& p, const std::string& base_dir) {
  const std::string type = p["type"].get<std::string>();
  ProgramInfo info;
  info.type = type;
  if (type == "bench") {
    only(p, kBenchKeys);
    if (!p.contains("loading")) throw ProgramError("loading", "a bench program needs 'loading' (docs/loading.md)");
    const loading::LoadingProgram prog = loading_of(p["loading"], "loading");
    analysis::ModelParameters mp = model_of(p);
    if (p.contains("configuration")) {
      if (!p["configuration"].is_object()) throw ProgramError("configuration", "'configuration' must be an object");
      try {
        analysis::apply_configuration(mp, p["configuration"]);
      } catch (const std::invalid_argument& e) {
        throw ProgramError("configuration", e.what());
      }
    }
    output_rate(p);
    info.name = name_of(p, "bench program");
    info.total_steps = static_cast<std::int64_t>(std::ceil(prog.duration() / mp.dt));
    info.dt = mp.dt;
    return info;
  }
  only(p, kLogKeys);
  if (p.contains("measurement_id") && !p["measurement_id"].is_number_integer())
    throw ProgramError("measurement_id", "'measurement_id' must be an integer");
  const analysis::BenchLog log = log_of(p, base_dir);
  json program;
  try {
    program = analysis::resolve_program(log, p.contains("program") ? p["program"] : json());
  } catch (const std::invalid_argument& e) {
    throw ProgramError("program", e.what());
  }
  loading_of(program["loading"], "program.loading");
  analysis::ModelParameters mp = model_of(p);
  if (log.metadata.contains("configuration")) analysis::apply_configuration(mp, log.metadata["configuration"]);
  info.name = name_of(p, type + " of " + log.name);
  info.total_steps = type == "diagnosis" ? analysis::max_fits(mp, {}) : 1;
  return info;
}

int run_analysis_program(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  if (info.type == "bench") return run_bench(p, o, info, text, dir);
  return run_log_analysis(p, o, info, text, dir);
}

}  // namespace bedtwin::program::detail
