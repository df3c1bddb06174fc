#include "solver/program/program.h"


#include <chrono>
#include <filesystem>
#include <optional>
#include <fstream>
#include <sstream>

#include "bedtwin/version.h"
#include "db/run_file.h"
#include "solver/common/atomic_file.h"
#include "solver/common/folder_lock.h"
#include "solver/coupling/scene.h"
#include "solver/dem/scene.h"
#include "solver/program/worker_internal.h"

namespace bedtwin::program {

namespace fs = std::filesystem;

namespace {

constexpr const char* kProgramKeys[] = {"type", "name", "description", "scene"};

// "walls[0].normal: expected ..." -> field "scene.walls[0].normal".
ProgramError from_scene_error(const std::string& what) {
  const auto colon = what.find(": ");
  std::string field = "scene";
  if (colon != std::string::npos && what.find(' ') >= colon) field += "." + what.substr(0, colon);
  return ProgramError(field, "scene." + what);
}

}  // namespace

std::string canonical_text(const json& program) { return program.dump(-1, ' ', false, json::error_handler_t::replace); }

ProgramInfo validate_program(const json& p, const std::string& base_dir) {
  if (!p.is_object()) throw ProgramError("", "a program must be a JSON object");
  if (p.contains("type") && p["type"].is_string() && detail::is_analysis_type(p["type"].get<std::string>()))
    return detail::validate_analysis_program(p, base_dir);
  if (p.contains("type") && p["type"].is_string() && detail::is_bed_type(p["type"].get<std::string>()))
    return detail::validate_bed_program(p, base_dir);
  for (const auto& [k, v] : p.items()) {
    bool known = false;
    for (const char* a : kProgramKeys) known = known || k == a;
    if (!known)
      throw ProgramError(k, "unknown key '" + k + "' (accepted: type, name, description, scene)");
  }
  if (!p.contains("type") || !p["type"].is_string()) throw ProgramError("type", "'type' must be a string (\"dem\")");
  const std::string type = p["type"].get<std::string>();
  if (type != "dem" && type != "coupled")
    throw ProgramError("type", "unknown program type '" + type + "' (accepted: dem, coupled, bench, comparison, diagnosis, bed, bed_run, paper)");
  if (p.contains("name") && (!p["name"].is_string() || p["name"].get<std::string>().size() > 200))
    throw ProgramError("name", "'name' must be a string of at most 200 characters");
  if (p.contains("description") && !p["description"].is_string())
    throw ProgramError("description", "'description' must be a string");
  if (!p.contains("scene") || !p["scene"].is_object())
    throw ProgramError("scene", "'scene' must be an object (docs/scene-format.md)");
  // Scene errors name their key; they become errors of the program's `scene.<key>`.
  auto checked = [](auto&& f) {
    try {
      return f();
    } catch (const coupling::CoupledSceneError& e) {
      throw from_scene_error(e.what());
    } catch (const dem::SceneError& e) {
      throw from_scene_error(e.what());
    } catch (const std::invalid_argument& e) {
      throw ProgramError("scene", std::string("scene: ") + e.what());
    }
  };
  dem::SceneInfo si;
  std::vector<std::string> warnings;
  if (type == "coupled") {
    coupling::CoupledRunOptions o;
    o.dry_run = true;
    const coupling::CoupledSummary cs = checked([&] { return coupling::run_coupled_scene(p["scene"], base_dir, o); });
    si = {cs.name, cs.settle_steps + cs.coupling_steps, cs.bodies, cs.spheres, 0.0, 0.0};
    warnings = cs.setup_warnings;
  } else {
    si = checked([&] { return dem::validate_scene(p["scene"], base_dir); });
  }
  ProgramInfo info;
  info.type = type;
  info.name = p.contains("name") ? p["name"].get<std::string>() : si.name;
  info.total_steps = si.steps;
  info.spheres = si.spheres;
  info.bodies = si.bodies;
  info.dt = si.dt;
  info.rayleigh_dt = si.rayleigh_dt;
  info.warnings = std::move(warnings);
  return info;
}

namespace detail {

std::vector<db::Series> read_series_csv(const std::filesystem::path& file, const std::vector<std::pair<std::string, std::string>>& columns) {
  std::vector<db::Series> series;
  for (const auto& [name, unit] : columns) series.push_back({name, unit, {}, {}});
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot read '" + file.string() + "'");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::istringstream is(line);
    std::string cell;
    std::size_t k = 0;
    while (std::getline(is, cell, ',') && k < series.size()) series[k++].values.push_back(std::stod(cell));
    if (k != series.size()) throw std::runtime_error("short row in '" + file.string() + "'");
  }
  return series;
}

}  // namespace detail

namespace {

using detail::emit_started;
using detail::fail;
using detail::ProgressEvents;

// Reads a CSV of time series written by the solvers (header, then numbers) into run-file series.
db::Snapshot snapshot_of(const dem::DemSystem& sys) {
  db::Snapshot snap;
  const auto n = static_cast<std::size_t>(sys.sphere_count());
  snap.time = sys.time();
  snap.positions.resize(3 * n);
  snap.velocities.resize(3 * n);
  snap.radius.resize(n);
  snap.body.resize(n);
  for (std::size_t s = 0; s < n; ++s) {
    const int i = static_cast<int>(s);
    for (int a = 0; a < 3; ++a) {
      snap.positions[3 * s + a] = sys.sphere_position(i)[a];
      snap.velocities[3 * s + a] = sys.sphere_velocity(i)[a];
    }
    snap.radius[s] = sys.sphere_radius(i);
    snap.body[s] = sys.sphere_body(i);
  }
  return snap;
}

// A coupled program: the coupled scene into DIR/output, then the run file and summary. Its
// resume points live in DIR/output (resume.json): every tenth of the coupled steps and when
// stopped; a rerun continues from the last one (the folder is kept when one is there).
int run_coupled(const json& program, const WorkerOptions& o, const ProgramInfo& info, const std::string& text,
                const fs::path& dir, bool resume) {
  const fs::path output = dir / "output";
  if (!resume) {
    fs::remove(dir / "summary.json");
    fs::remove(dir / "results.h5");
    fs::remove_all(output);
    write_file_atomic((dir / "program.json").string(), text);
  }
  coupling::CoupledRunOptions co;
  co.out_dir = output.string();
  co.threads = o.threads;
  co.resume_dir = output.string();
  db::Snapshot snap;
  co.on_sample = [&](const dem::DemSystem& sys) { snap = snapshot_of(sys); };
  co.should_stop = [] { return dem::stop_requested(); };
  ProgressEvents progress(o);
  co.on_progress = [&](std::int64_t k, std::int64_t total, double t, const char* phase) {
    // One count over both phases: settling first, then the coupled steps.
    const std::int64_t step = std::string(phase) == "coupled" ? info.total_steps - total + k : k;
    progress(step, info.total_steps, t, phase);
  };
  {
    const json scene = program["scene"];
    const std::int64_t coupled_steps = scene.contains("coupling") && scene["coupling"].contains("steps") && scene["coupling"]["steps"].is_number()
                                           ? scene["coupling"]["steps"].get<std::int64_t>()
                                           : info.total_steps;
    co.checkpoint_every = o.checkpoint_every >= 0 ? o.checkpoint_every : std::max<std::int64_t>(1, coupled_steps / 10);
  }
  emit_started(o, info, resume);
  coupling::CoupledSummary cs;
  try {
    cs = coupling::run_coupled_scene(program["scene"], o.base_dir, co);
  } catch (const coupling::CoupledRunStopped& e) {
    return detail::stopped_exit(o, e.what(), co.resume_dir);
  }
  json summary = cs.to_json();
  summary["type"] = info.type;
  summary["name"] = info.name;
  summary["steps"] = info.total_steps;
  summary["sim_time_s"] = cs.sim_time;
  summary["code_version"] = kVersion;
  summary["resumed"] = resume;
  db::RunFileContents rc;
  rc.program_json = text;
  rc.code_version = kVersion;
  rc.summary_json = summary.dump();
  rc.series = detail::read_series_csv(output / "series.csv", cs.columns);
  rc.snapshot = std::move(snap);
  const fs::path h5 = dir / "results.h5";
  db::write_run_file(h5.string(), rc);
  db::write_xdmf_sidecar(h5.string(), (dir / "results.xmf").string(), rc.snapshot.radius.size());
  summary["files"] = {{"results", "results.h5"}, {"xdmf", "results.xmf"}, {"particles", "output/particles.pvd"},
                      {"sleeper", "output/sleeper.pvd"}, {"series", "output/series.csv"}};
  // The other flexible sleepers' collections (bed.sleepers), by their study numbers.
  for (const auto& sl : cs.sleepers.is_array() ? cs.sleepers : json::array())
    if (!sl.value("main", true)) {
      const std::string tag = "sleeper" + std::to_string(sl.value("sleeper", 0));
      if (fs::exists(output / (tag + ".pvd"))) summary["files"][tag] = "output/" + tag + ".pvd";
    }
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
  return kExitOk;
}

}  // namespace

int run_worker(const json& program, const WorkerOptions& o) {
  const fs::path dir = o.out_dir;
  try {
    const ProgramInfo info = validate_program(program, o.base_dir);
    fs::create_directories(dir);
    // Two workers never write one run; a worker of a killed server may still be writing its
    // checkpoint, so wait for it a while.
    std::optional<FolderLock> lock;
    try {
      lock.emplace(dir.string(), std::chrono::seconds(60));
    } catch (const std::runtime_error& e) {
      throw ProgramError("", e.what());
    }
    const std::string text = canonical_text(program);
    const fs::path program_file = dir / "program.json";
    const fs::path output = dir / "output";
    const fs::path ckpt = output / "checkpoint.bin";
    const fs::path summary_file = dir / "summary.json";
    bool resume = false;
    if (fs::exists(program_file)) {
      if (read_file(program_file.string()) != text)
        return fail(o, kExitInvalid, "'" + dir.string() + "' holds a run of another program; use another --out");
      if (!o.fresh && fs::exists(summary_file)) {
        if (o.emit) o.emit(json{{"event", "done"}, {"summary", json::parse(read_file(summary_file.string()))}, {"already_complete", true}});
        return kExitOk;
      }
      resume = !o.fresh && (fs::exists(ckpt) || fs::exists(output / "resume.json"));  // a DEM run's or a bed build's
    }
    if (!resume) {
      fs::remove(summary_file);
      fs::remove(dir / "results.h5");
      fs::remove_all(output);
      write_file_atomic(program_file.string(), text);
    }

    if (info.type == "coupled") return run_coupled(program, o, info, text, dir, resume);
    if (detail::is_analysis_type(info.type)) return detail::run_analysis_program(program, o, info, text, dir);
    if (detail::is_bed_type(info.type)) return detail::run_bed_program(program, o, info, text, dir);
    dem::SceneRunOptions so;
    so.out_dir = output.string();
    so.quiet = true;
    so.threads = o.threads;
    so.checkpoint = ckpt.string();
    so.checkpoint_every = o.checkpoint_every >= 0 ? o.checkpoint_every : std::max<std::int64_t>(1, info.total_steps / 10);
    if (resume) so.restart = ckpt.string();
    json scene = program["scene"];
    if (!scene.contains("output")) scene["output"] = json::object();
    scene["output"]["energy"] = true;  // the run file's series come from it

    db::Snapshot snap;
    so.on_sample = [&snap](const dem::DemSystem& sys) { snap = snapshot_of(sys); };
    ProgressEvents progress(o);
    so.on_progress = [&](std::int64_t step, std::int64_t total, double t) { progress(step, total, t); };
    emit_started(o, info, resume);
    const dem::SceneSummary s = dem::run_scene(scene, o.base_dir, so);
    if (s.checkpointed) {
      if (o.emit) o.emit(json{{"event", "checkpointed"}, {"step", s.steps}, {"sim_time", s.sim_time}, {"checkpoint", s.checkpoint}});
      return kExitCheckpointed;
    }
    json summary = dem::summary_figures(s);
    summary["name"] = info.name;
    summary["type"] = info.type;
    summary["resumed"] = resume;
    summary["code_version"] = kVersion;
    db::RunFileContents rc;
    rc.program_json = text;
    rc.code_version = kVersion;
    rc.summary_json = summary.dump();
    std::vector<std::pair<std::string, std::string>> columns;
    for (const dem::SeriesColumn& c : dem::sample_columns()) columns.emplace_back(c.name, c.unit);
    rc.series = detail::read_series_csv(output / "energy.csv", columns);
    rc.snapshot = std::move(snap);
    const fs::path h5 = dir / "results.h5";
    db::write_run_file(h5.string(), rc);
    db::write_xdmf_sidecar(h5.string(), (dir / "results.xmf").string(), rc.snapshot.radius.size());
    summary["files"] = {{"results", "results.h5"}, {"xdmf", "results.xmf"}, {"particles", "output/particles.pvd"},
                        {"contacts", "output/contacts.pvd"}, {"energy", "output/energy.csv"}};
    if (s.surface_angle) summary["files"]["surface_angle"] = "output/surface_angle.csv";
    write_file_atomic(summary_file.string(), summary.dump(2) + "\n");
    if (o.emit) o.emit(json{{"event", "done"}, {"summary", summary}});
    return kExitOk;
  } catch (const ProgramError& e) {
    return fail(o, kExitInvalid, e.what(), e.field());
  } catch (const std::exception& e) {
    return fail(o, kExitFailed, e.what());
  }
}

}  // namespace bedtwin::program
