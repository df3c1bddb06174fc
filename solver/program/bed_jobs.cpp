// Bed programs: building a ballast bed, and running a loading program on a built bed, as jobs
// of the worker (docs/programs.md). The server names a bed by the job that built it
// ("bed_job"); the worker reads the folder ("bed_dir") the server fills in.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>

#include "db/run_file.h"
#include "solver/bed/builder.h"
#include "solver/bed/deposit.h"
#include "solver/coupling/scene.h"
#include "solver/dem/scene.h"
#include "solver/paper/paper.h"
#include "solver/common/atomic_file.h"
#include "solver/probes/probes.h"
#include "solver/program/bed_figures.h"
#include "solver/program/worker_internal.h"

namespace bedtwin::program::detail {

namespace fs = std::filesystem;

namespace {

const std::set<std::string> kBedKeys = {"type", "name", "description", "bed"};
const std::set<std::string> kBedRunKeys = {"type", "name", "description", "bed_job", "bed_dir", "loading", "sample_hz"};
const std::set<std::string> kPaperKeys = {"type",     "name",         "description", "bed_job",   "bed_dir",  "pressures_MPa",
                                          "cycles",   "frequency_Hz", "pad_model",   "substeps",  "sample_hz", "accel_lowpass_Hz",
                                          "element_d50", "replica_bed_jobs", "replica_dirs"};



bed::BedBuildOptions bed_options(const json& p) {
  if (!p.contains("bed") || !p["bed"].is_object()) throw ProgramError("bed", "a bed program needs 'bed': the bed's options (docs/bed.md)");
  try {
    return bed::bed_build_options_from_json(p["bed"], "bed");
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    throw ProgramError(w.substr(0, w.find(':')), w);
  }
}

fs::path bed_dir_of(const json& p, const std::string& base_dir) {
  if (!p.contains("bed_dir") || !p["bed_dir"].is_string())
    throw ProgramError("bed_job", "'bed_job' must name the job that built the bed (the server sets bed_dir from it)");
  fs::path dir = p["bed_dir"].get<std::string>();
  if (dir.is_relative()) dir = fs::path(base_dir) / dir;
  if (!fs::exists(dir / "bed.json")) throw ProgramError("bed_job", "no built bed in '" + dir.string() + "' (bed.json missing)");
  return dir;
}

// The other packings of a paper program's bed (`replica_dirs`, which the server sets from
// `replica_bed_jobs`), each checked to be another packing of the bed in `bed`.
std::vector<std::string> replica_dirs_of(const json& p, const std::string& base_dir, const fs::path& bed) {
  std::vector<std::string> out;
  if (p.contains("replica_bed_jobs") && !p.contains("replica_dirs"))
    throw ProgramError("replica_bed_jobs", "'replica_bed_jobs' needs the server, which sets replica_dirs from it; a local run names the folders in "
                                           "replica_dirs");
  if (!p.contains("replica_dirs")) return out;
  const json& r = p["replica_dirs"];
  if (!r.is_array() || r.size() > 5) throw ProgramError("replica_bed_jobs", "'replica_bed_jobs' must list at most five bed jobs");
  for (std::size_t i = 0; i < r.size(); ++i) {
    const std::string field = "replica_bed_jobs[" + std::to_string(i) + "]";
    if (!r[i].is_string()) throw ProgramError(field, "expected the folder the server gives for a bed job");
    fs::path d = r[i].get<std::string>();
    if (d.is_relative()) d = fs::path(base_dir) / d;
    if (!fs::exists(d / "bed.json")) throw ProgramError(field, "no built bed in '" + d.string() + "' (bed.json missing)");
    out.push_back(d.string());
    // Each against the bed and the ones before it, so that the refusal names its place.
    try {
      paper::check_replicas(bed.string(), out);
    } catch (const std::exception& e) {
      throw ProgramError(field, e.what());
    }
  }
  return out;
}

loading::LoadingProgram loading_program(const json& p) {
  if (!p.contains("loading")) throw ProgramError("loading", "a bed_run program needs 'loading' (docs/loading.md)");
  try {
    return loading::parse_loading(p["loading"], "loading");
  } catch (const loading::LoadingError& e) {
    throw ProgramError(e.field(), e.what());
  }
}

double sample_rate(const json& p) {
  if (!p.contains("sample_hz")) return 1000.0;
  if (!p["sample_hz"].is_number() || !(p["sample_hz"].get<double>() >= 10.0) || p["sample_hz"].get<double>() > 20000.0)
    throw ProgramError("sample_hz", "'sample_hz' must be a number from 10 to 20000");
  return p["sample_hz"].get<double>();
}


// The paper program's options (docs/programs.md "The study's cases"); each error names its field.
paper::PaperOptions paper_options(const json& p) {
  paper::PaperOptions po;
  auto number = [&](const char* key, double& v, double lo, double hi, const char* what) {
    if (!p.contains(key)) return;
    if (!p[key].is_number() || !(p[key].get<double>() >= lo && p[key].get<double>() <= hi))
      throw ProgramError(key, std::string("'") + key + "' must be " + what);
    v = p[key].get<double>();
  };
  if (p.contains("pressures_MPa")) {
    const json& pr = p["pressures_MPa"];
    if (!pr.is_array() || pr.empty() || pr.size() > 6) throw ProgramError("pressures_MPa", "'pressures_MPa' must be a list of 1 to 6 oil pressures");
    po.pressures_MPa.clear();
    for (std::size_t i = 0; i < pr.size(); ++i) {
      if (!pr[i].is_number() || !(pr[i].get<double>() > 0 && pr[i].get<double>() <= 100))
        throw ProgramError("pressures_MPa[" + std::to_string(i) + "]", "an oil pressure must be a number in (0, 100] MPa");
      for (double q : po.pressures_MPa)
        if (q == pr[i].get<double>()) throw ProgramError("pressures_MPa[" + std::to_string(i) + "]", "the pressure " + pr[i].dump() + " MPa is listed twice");
      po.pressures_MPa.push_back(pr[i].get<double>());
    }
    // Pressures outside the calibration table are refused here, not after hours of runs.
    const loading::Calibration cal;
    for (std::size_t i = 0; i < po.pressures_MPa.size(); ++i) {
      try {
        cal.force_for_pressure(po.pressures_MPa[i], "pressures_MPa[" + std::to_string(i) + "]");
      } catch (const std::exception& e) {
        throw ProgramError("pressures_MPa[" + std::to_string(i) + "]", e.what());
      }
    }
  }
  number("cycles", po.cycles, 0.01, 1000, "a number of load cycles in [0.01, 1000]");
  number("frequency_Hz", po.frequency_Hz, 0.01, 30, "a frequency in [0.01, 30] Hz");
  number("sample_hz", po.sample_hz, 10, 20000, "a number from 10 to 20000");
  number("accel_lowpass_Hz", po.accel_lowpass_Hz, 0, 1e4, "a frequency in [0, 10000] Hz (0: unfiltered)");
  number("element_d50", po.element_d50, 0, 10, "a fraction of the bed's median stone size in [0, 10] (0: the sleeper's own mesh rule)");
  if (p.contains("substeps")) {
    if (!p["substeps"].is_number_integer() || p["substeps"].get<int>() < 1 || p["substeps"].get<int>() > 100)
      throw ProgramError("substeps", "'substeps' must be an integer from 1 to 100");
    po.substeps = p["substeps"].get<int>();
  }
  if (p.contains("pad_model")) {
    if (!p["pad_model"].is_string() || (p["pad_model"] != "springs" && p["pad_model"] != "hex8"))
      throw ProgramError("pad_model", "'pad_model' must be \"springs\" (the study's joint) or \"hex8\" (bonded)");
    po.pad_model = p["pad_model"].get<std::string>();
  }
  return po;
}

// The study's cases on a built bed (solver/paper): each case a coupled run in DIR/report/cases/,
// the report in DIR/report/ (served by the server's report route). A stopped job continues its
// stopped case and keeps the finished ones (DIR/report is outside output/, which a fresh start
// clears).
int run_paper_job(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  paper::PaperOptions po = paper_options(p);
  po.bed_dir = bed_dir_of(p, o.base_dir).string();
  po.replicas = replica_dirs_of(p, o.base_dir, po.bed_dir);
  po.out_dir = (dir / "report").string();
  po.threads = o.threads;
  po.fresh = o.fresh;
  po.should_stop = [] { return dem::stop_requested(); };
  ProgressEvents progress(o);
  po.on_progress = [&](const std::string& name, int k, int n, double t, double d) {
    const double done = (static_cast<double>(k - 1) + std::min(1.0, t / d)) / n;
    progress(static_cast<std::int64_t>(std::llround(done * static_cast<double>(info.total_steps))), info.total_steps, t, name.c_str());
  };
  emit_started(o, info, fs::exists(dir / "report" / "cases"));
  json r;
  try {
    r = paper::run_paper(po);
  } catch (const coupling::CoupledRunStopped& e) {
    if (o.emit)
      o.emit(json{{"event", "checkpointed"}, {"checkpoint", po.out_dir}, {"message", std::string(e.what()) + "; the job continues that case"}});
    return kExitCheckpointed;
  }
  json summary = r;
  summary["type"] = info.type;
  summary["name"] = info.name;
  summary["code_version"] = kVersion;
  if (p.contains("bed_job")) summary["bed"]["job"] = p["bed_job"];
  if (p.contains("replica_bed_jobs")) summary["replica_bed_jobs"] = p["replica_bed_jobs"];
  summary["files"] = {{"results", "results.h5"}, {"report", "report/report.md"}, {"paper", "report/paper.json"},
                      {"settlement_plot", "report/plots/settlement.png"}, {"acceleration_plot", "report/plots/acceleration-depth.png"}};
  // The cases' curves side by side on the first finished case's sample times (the cases share
  // their program and sampling; a failed case's columns are NaN): settlement, contacts, load. With
  // several packings the curves are the first bed's (its own error decides), the table's means.
  const auto cols = coupling::coupled_series_columns();
  std::vector<std::vector<db::Series>> per_case;  // each case's columns (none for a failed case)
  std::vector<db::Series> series;
  for (const auto& c : r["cases"]) {
    const fs::path csv = fs::path(po.out_dir) / "cases" / c["name"].get<std::string>() / "output" / "series.csv";
    const bool failed = c.contains("per_bed") ? !c["per_bed"][0]["error"].is_null() : !c["error"].is_null();
    per_case.push_back(!failed && fs::exists(csv) ? read_series_csv(csv, cols) : std::vector<db::Series>{});
    if (series.empty() && !per_case.back().empty()) series.push_back({"time", "s", per_case.back()[0].values, {}});
  }
  if (series.empty()) series.push_back({"time", "s", {}, {}});
  const std::size_t rows = series[0].values.size();
  for (std::size_t n = 0; n < per_case.size(); ++n) {
    const std::string name = r["cases"][n]["name"];
    const auto& s = per_case[n];
    for (const char* col : {"sleeper_settlement", "sleeper_contacts", "actuator_load"}) {
      db::Series out{name + "_" + col, "", std::vector<double>(rows, NAN), {{"case", name}}};
      for (std::size_t k = 0; k < cols.size(); ++k)
        if (cols[k].first == col) {
          out.unit = cols[k].second;
          for (std::size_t i = 0; k < s.size() && i < rows && i < s[k].values.size(); ++i) out.values[i] = s[k].values[i];
        }
      series.push_back(std::move(out));
    }
  }
  write_results(dir, text, summary, std::move(series));
  progress(info.total_steps, info.total_steps, 0.0, "done");
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

// Building: progress by phase (the work of a phase is not known before it ends): raining
// 0–40 %, cribs 40–70 %, settling 70–75 %, compaction 75–100 % by cycles.
int run_bed_build(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  bed::BedBuildOptions bo = bed_options(p);
  bo.threads = o.threads;
  emit_started(o, info, fs::exists(dir / "output" / "resume.json"));
  ProgressEvents progress(o);
  int layers = 0;
  const double cycles = std::max(1.0, bo.compaction.cycles);
  bo.on_progress = [&](const std::string& phase, double t, const std::string& detail) {
    double pct = 0;
    if (phase == "under-sleeper layer") pct = std::min(40.0, 4.0 * ++layers);
    else if (phase == "cribs and shoulders") pct = std::min(70.0, 40.0 + 2.0 * ++layers);
    else if (phase == "levelled") pct = 40, layers = 0;
    else if (phase == "trimmed" || phase == "settled") pct = phase == "settled" ? 75 : 70;
    else if (phase == "compaction") pct = 75.0 + 25.0 * std::min(1.0, std::stod(detail.substr(6)) / cycles);
    progress(static_cast<std::int64_t>(10 * pct), info.total_steps, t, phase.c_str());
  };
  bo.should_stop = [] { return dem::stop_requested(); };
  // Resume points in output/ (the worker keeps the folder when it finds resume.json there).
  bo.resume_dir = (dir / "output").string();
  bed::Bed bed;
  try {
    bed = bed::build_bed(bo);
  } catch (const bed::BuildStopped& e) {
    return stopped_exit(o, e.what(), bo.resume_dir);
  }
  bed::save_bed(bed, dir.string());
  write_section_png(bed, (dir / "section.png").string());
  json summary = bed.report.to_json();
  summary["type"] = info.type;
  summary["name"] = info.name;
  summary["code_version"] = kVersion;
  summary["files"] = {{"bed", "bed.json"}, {"checkpoint", "bed.ckpt"}, {"particles", "bed.vtu"}, {"section", "section.png"}, {"results", "results.h5"}};
  std::vector<db::Series> series;
  // Per preload cycle: its end in preload time (after the 0.1 s ramp), its number, the settlement.
  db::Series t{"time", "s", {}, {}}, cyc{"cycle", "1", {}, {}}, set{"sleeper_settlement", "m", {}, {{"quantity", "settlement"}}};
  for (std::size_t k = 0; k < bed.report.cycle_settlement.size(); ++k) {
    t.values.push_back(0.1 + static_cast<double>(k + 1) / bo.compaction.frequency);
    cyc.values.push_back(static_cast<double>(k + 1));
    set.values.push_back(bed.report.cycle_settlement[k]);
  }
  series.push_back(std::move(t));
  series.push_back(std::move(cyc));
  series.push_back(std::move(set));
  write_results(dir, text, summary, std::move(series));
  progress(info.total_steps, info.total_steps, bed.report.simulated_s, "done");
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  dem::clear_resume_points(bo.resume_dir);  // only now: a kill before the summary resumes
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

int run_on_bed(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  const fs::path bdir = bed_dir_of(p, o.base_dir);
  const loading::LoadingProgram prog = loading_program(p);
  bed::Bed bed = bed::load_bed(bdir.string(), o.threads);
  ProgressEvents progress(o);
  probes::BedRunOptions ro;
  ro.sample_hz = sample_rate(p);
  ro.should_stop = [] { return dem::stop_requested(); };
  // Resume points in output/ (resume.json): every tenth of the program and when stopped; the
  // identity is the program's text and the bed's (a rebuilt bed in the same folder is another).
  ro.resume_dir = (dir / "output").string();
  ro.identity = {{"program", text}, {"bed", probes::fnv1a_hex(read_file((bdir / "bed.json").string()))}};
  ro.checkpoint_every = std::max<std::int64_t>(1, static_cast<std::int64_t>(prog.duration() * ro.sample_hz / 10));
  emit_started(o, info, fs::exists(dir / "output" / "resume.json"));
  const double dt = bed.sys->settings().dt;
  ro.on_progress = [&](double t, double) { progress(static_cast<std::int64_t>(std::llround(t / dt)), info.total_steps, t); };
  probes::BedRun run;
  try {
    run = probes::run_program_on_bed(bed, prog, bdir.string(), ro);
  } catch (const loading::LoadingError& e) {
    throw ProgramError(e.field(), e.what());
  }
  if (run.summary.value("stopped", false)) {
    const double t = run.summary["simulated_s"].get<double>();
    if (o.emit)
      o.emit(json{{"event", "checkpointed"}, {"sim_time", t}, {"checkpoint", ro.resume_dir + "/resume.json"},
                  {"message", "stopped at " + std::to_string(t) + " s of the program; resumes from there"}});
    return kExitCheckpointed;
  }
  probes::write_bed_run(run, (dir / "output").string());
  write_run_png(run, (dir / "output" / "series.png").string());
  json summary = run.summary;
  summary["type"] = info.type;
  summary["name"] = info.name;
  summary["code_version"] = kVersion;
  if (p.contains("bed_job")) summary["bed"]["job"] = p["bed_job"];
  summary["files"] = {{"results", "results.h5"}, {"series", "output/series.csv"}, {"plot", "output/series.png"}};
  std::vector<db::Series> series;
  for (std::size_t c = 0; c < run.columns.size(); ++c) {
    db::Series s{run.columns[c].first, run.columns[c].second, {}, {}};
    for (const auto& r : run.rows) s.values.push_back(r[c]);
    series.push_back(std::move(s));
  }
  write_results(dir, text, summary, std::move(series));
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

}  // namespace

bool is_bed_type(const std::string& type) { return type == "bed" || type == "bed_run" || type == "paper"; }

ProgramInfo validate_bed_program(const json& p, const std::string& base_dir) {
  ProgramInfo info;
  info.type = p["type"].get<std::string>();
  if (info.type == "bed") {
    only(p, kBedKeys);
    const auto o = bed_options(p);
    bed::bed_preset(o.preset);
    info.name = name_of(p, "bed " + o.preset);
    info.total_steps = 1000;  // per mille of the build (phases, docs/programs.md)
    return info;
  }
  only(p, info.type == "paper" ? kPaperKeys : kBedRunKeys);
  const fs::path bdir = bed_dir_of(p, base_dir);
  // The bed's preset and step from its file (the checkpoint is read when the run starts).
  json doc;
  try {
    doc = json::parse(read_file((bdir / "bed.json").string()));
  } catch (const std::exception& e) {
    throw ProgramError("bed_job", std::string("the bed's bed.json is unreadable: ") + e.what());
  }
  if (info.type == "paper") {
    const paper::PaperOptions po = paper_options(p);
    std::string why;
    try {
      why = paper::element_d50_refusal(po, doc.at("options"));
    } catch (const std::exception& e) {
      throw ProgramError("bed_job", std::string("the bed's bed.json has no usable options: ") + e.what());
    }
    if (!why.empty()) throw ProgramError("element_d50", why);
    if (doc.at("preset").at("name") != "slice" && doc.at("preset").at("name") != "bench3" && doc.at("preset").at("name") != "full7")
      throw ProgramError("bed_job", "the bed has no preset the study's cases know");
    info.name = name_of(p, "the study's cases on bed " + doc.at("preset").at("name").get<std::string>());
    info.dt = doc.at("time_step_s").get<double>() * po.substeps;
    const double per_case = std::ceil(po.cycles / po.frequency_Hz / info.dt);
    const std::size_t beds = 1 + replica_dirs_of(p, base_dir, bdir).size();
    info.total_steps = static_cast<std::int64_t>(2 * po.pressures_MPa.size() * beds * per_case);
    info.spheres = doc.at("report").at("spheres").get<int>();
    info.bodies = doc.at("report").at("stones").get<int>();
    return info;
  }
  const loading::LoadingProgram prog = loading_program(p);
  sample_rate(p);
  const bed::BedPreset preset = bed::bed_preset(doc.at("preset").at("name").get<std::string>());
  const auto numbers = probes::sleeper_numbers(preset);
  for (std::size_t i = 0; i < prog.stages.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (prog.stages[i].type != "rest" && prog.stages[i].active[a] && std::find(numbers.begin(), numbers.end(), 3 + a) == numbers.end())
        throw ProgramError("loading.stages[" + std::to_string(i) + "].actuators",
                           "actuator F" + std::to_string(3 + a) + " acts on sleeper " + std::to_string(3 + a) + ", which the " + preset.name +
                               " bed does not have; name the actuators the bed can carry");
  info.name = name_of(p, "loading program on bed " + preset.name);
  info.dt = doc.at("time_step_s").get<double>();
  info.total_steps = static_cast<std::int64_t>(std::ceil(prog.duration() / info.dt));
  info.spheres = doc.at("report").at("spheres").get<int>();
  info.bodies = doc.at("report").at("stones").get<int>();
  return info;
}

int run_bed_program(const json& p, const WorkerOptions& o, const ProgramInfo& info, const std::string& text, const fs::path& dir) {
  if (info.type == "paper") return run_paper_job(p, o, info, text, dir);
  return info.type == "bed" ? run_bed_build(p, o, info, text, dir) : run_on_bed(p, o, info, text, dir);
}

}  // namespace bedtwin::program::detail
