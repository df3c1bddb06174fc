#include "analysis/confirm.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "analysis/compare.h"
#include "analysis/diagnose.h"
#include "analysis/synth.h"
#include "solver/bed/geometry.h"
#include "solver/common/atomic_file.h"
#include "solver/coupling/scene.h"
#include "solver/dem/resume_journal.h"
#include "solver/probes/probes.h"

namespace bedtwin::analysis {
namespace fs = std::filesystem;

double ConfirmResult::reduction() const { return J_before > 0 ? 1.0 - std::sqrt(J_after / J_before) : 0.0; }

json ConfirmResult::to_json() const {
  json b = json::object(), a = json::object(), ch = json::object();
  for (const auto& [k, v] : before) b[k] = v;
  for (const auto& [k, v] : after) a[k] = v;
  for (const auto& [k, v] : before) {
    const auto it = after.find(k);
    if (it != after.end()) ch[k] = {{"heldout_nrmse_before", v}, {"heldout_nrmse_after", it->second}, {"reduction", v > 0 ? 1.0 - it->second / v : 0.0}};
  }
  return {{"scene_changes", scene_changes}, {"sensor_effects", sensor_effects}, {"base_run", base_run}, {"extended_run", extended_run},
          {"reran", reran}, {"heldout_nrmse_before", std::sqrt(J_before)}, {"heldout_nrmse_after", std::sqrt(J_after)},
          {"reduction", reduction()}, {"channels", ch}, {"warnings", warnings}};
}

namespace {
// A hanging sleeper in the coupled scene: the gap under the named sleeper (the study's number),
// which must be one of the scene's flexible sleepers on a saved bed with rails (bed.gaps in the
// order of bed.sleepers, docs/coupled-scene.md "A hanging sleeper").
void hang_sleeper(json& s, const Extensions& e, const std::string& scene_dir, json& changes) {
  const auto refuse = [](const std::string& why) {
    throw std::invalid_argument("the coupled scene cannot carry hanging_sleeper (" + why +
                                "): confirm it on the reduced model (bedtwin diagnose) or in the bench scenario");
  };
  if (!s.contains("bed") || !s["bed"].is_object() || !s["bed"].contains("saved") || !s["bed"]["saved"].is_string())
    refuse("its sleeper is placed on a DEM scene's bed, with no rails to hang from: it needs a saved bed and `rails`");
  if (!s.contains("rails")) refuse("the scene has no `rails` to hold the sleeper up");
  json& bed = s["bed"];
  fs::path dir = bed["saved"].get<std::string>();
  if (dir.is_relative() && !scene_dir.empty()) dir = fs::path(scene_dir) / dir;
  std::vector<int> numbers;
  try {
    const json meta = json::parse(read_file((dir / "bed.json").string()));
    numbers = probes::sleeper_numbers(bed::bed_preset(meta.at("options").at("preset").get<std::string>()));
  } catch (const std::exception& err) {
    refuse("its bed.saved '" + dir.string() + "' has no readable bed.json: " + err.what());
  }
  std::vector<int> flexible;  // bed positions, 1-based, in the order of bed.sleepers
  const json one = bed.contains("sleeper") ? bed["sleeper"] : json(static_cast<int>(numbers.size()) / 2 + 1);
  for (const auto& k : bed.contains("sleepers") && bed["sleepers"].is_array() ? bed["sleepers"] : json::array({one})) {
    if (!k.is_number_integer()) refuse("its bed.sleepers is not a list of sleeper numbers");
    flexible.push_back(k.get<int>());
  }
  std::size_t which = flexible.size();
  for (std::size_t k = 0; k < flexible.size(); ++k)
    if (flexible[k] >= 1 && flexible[k] <= static_cast<int>(numbers.size()) && numbers[static_cast<std::size_t>(flexible[k] - 1)] == e.hanging_sleeper)
      which = k;
  if (which == flexible.size())
    refuse("sleeper " + std::to_string(e.hanging_sleeper) + " is not one of its flexible sleepers (bed.sleepers)");
  const json from = bed.contains("gaps") ? bed["gaps"] : json();
  std::vector<double> gaps(flexible.size(), 0.0);
  if (bed.contains("gaps")) {
    if (!bed["gaps"].is_array() || bed["gaps"].size() != flexible.size()) refuse("its bed.gaps does not match bed.sleepers");
    for (std::size_t k = 0; k < gaps.size(); ++k) {
      if (!bed["gaps"][k].is_number()) refuse("its bed.gaps is not a list of numbers");
      gaps[k] = bed["gaps"][k].get<double>();
    }
  }
  gaps[which] = e.hanging_gap;
  bed["gaps"] = gaps;
  changes["bed.gaps"] = {{"from", from}, {"to", gaps}, {"cause", "hanging_sleeper"}, {"sleeper", e.hanging_sleeper}};
}
}  // namespace

json scene_with_extension(const json& scene, const Extensions& e, Extensions& sensors, json& changes, const std::string& scene_dir) {
  auto refuse = [](const std::string& cause, const std::string& why) {
    throw std::invalid_argument("the coupled scene cannot carry " + cause + " yet (" + why +
                                "): confirm it on the reduced model (bedtwin diagnose) or in the bench scenario");
  };
  if (e.breakage) refuse("breakage", "its stones do not break");
  if (e.usp_viscoelastic) refuse("usp_viscoelastic", "its pad is linear elastic");
  json s = scene;
  changes = json::object();
  if (e.hanging) hang_sleeper(s, e, scene_dir, changes);
  if (e.calibration) {
    if (!s.contains("load")) s["load"] = json::object();
    const double g0 = s["load"].value("gain", 1.0);
    s["load"]["gain"] = g0 * e.calibration_gain;
    changes["load.gain"] = {{"from", g0}, {"to", g0 * e.calibration_gain}, {"cause", "load_calibration"}};
  }
  if (e.actuator) {  // the actuator's first-order lag (solver/loading/actuator.h), in place of the scene's
    if (!s.contains("load")) s["load"] = json::object();
    const json from = s["load"].contains("lag") ? s["load"]["lag"] : json(0.0);
    s["load"]["lag"] = e.actuator_tau;
    changes["load.lag"] = {{"from", from}, {"to", e.actuator_tau}, {"cause", "actuator_dynamics"}};
  }
  if (e.subgrade) {  // the bed's base on the fitted subgrade, per sleeper as the reduced model has it
    const json to = {{"stiffness", e.subgrade_k}, {"damping", e.subgrade_c}, {"mass", e.subgrade_mass}};
    changes["subgrade"] = {{"from", s.contains("subgrade") ? s["subgrade"] : json()}, {"to", to}, {"cause", "subgrade"}};
    s["subgrade"] = to;
  }
  sensors = Extensions{};
  sensors.mount = e.mount, sensors.mount_f = e.mount_f, sensors.mount_zeta = e.mount_zeta;
  sensors.drift = e.drift, sensors.drift_channel = e.drift_channel, sensors.drift_rate = e.drift_rate, sensors.drift_t0 = e.drift_t0;
  return s;
}

namespace {

// Whether `dir` keeps `scene` as the scene it ran (its scene.json; unreadable: no).
bool keeps_scene(const fs::path& dir, const json& scene) {
  if (!fs::exists(dir / "scene.json")) return false;
  try {
    return json::parse(read_file((dir / "scene.json").string())) == scene;
  } catch (const std::exception&) {
    return false;
  }
}

// The saved bed a scene names (`bed.saved`, resolved against `scene_dir` as the coupled run
// resolves it): the hash of its bed.json, as the run records it. Empty when the scene names none.
// A bed that cannot be read is refused here, before any run folder is touched.
std::string named_bed_hash(const json& scene, const std::string& scene_dir) {
  if (!scene.is_object() || !scene.contains("bed") || !scene["bed"].is_object() || !scene["bed"].contains("saved") ||
      !scene["bed"]["saved"].is_string())
    return "";
  fs::path dir = scene["bed"]["saved"].get<std::string>();
  if (dir.is_relative() && !scene_dir.empty()) dir = fs::path(scene_dir) / dir;
  try {
    return probes::fnv1a_hex(read_file((dir / "bed.json").string()));
  } catch (const std::exception& e) {
    throw std::invalid_argument("confirm: the scene's bed.saved '" + dir.string() + "' has no readable bed.json (" + e.what() +
                                "): nothing was run or changed");
  }
}

// The bed.json hash a finished run's summary records ("" when it ran on no saved bed).
std::string recorded_bed_hash(const fs::path& dir) {
  try {
    const json sum = json::parse(read_file((dir / "summary.json").string()));
    if (sum.contains("saved_bed") && sum["saved_bed"].is_object()) return sum["saved_bed"].value("bed_json_hash", std::string());
  } catch (const std::exception&) {
  }
  return "";
}

// Whether `dir` holds the inputs of `scene`: the scene it ran and, when the scene names a saved
// bed, that bed as it is now (a bed rebuilt under the same folder is another input). The bed's
// hash is kept beside the scene (saved-bed.hash) from the run's start; a folder from before
// that file is judged by its summary's hash when finished, and else left to the run's resume
// point, whose identity holds the bed's hash too.
bool keeps_inputs(const fs::path& dir, const json& scene, const std::string& bed_hash) {
  if (!keeps_scene(dir, scene)) return false;
  const fs::path kept = dir / "saved-bed.hash";
  if (fs::exists(kept)) {
    try {
      return read_file(kept.string()) == bed_hash;
    } catch (const std::exception&) {
      return false;
    }
  }
  if (fs::exists(dir / "summary.json")) return recorded_bed_hash(dir) == bed_hash;
  return true;
}

// A finished coupled run of `scene` in `dir`: its summary.json is written last, and the inputs it
// ran are kept beside it so a changed scene or bed is never mistaken for it.
bool finished_run_of(const std::string& dir, const json& scene, const std::string& bed_hash) {
  const fs::path d(dir);
  return fs::exists(d / "summary.json") && fs::exists(d / "series.csv") && keeps_inputs(d, scene, bed_hash) &&
         recorded_bed_hash(d) == bed_hash;
}

void run_scene(const std::string& which, const json& scene, const std::string& scene_dir, const std::string& dir, const ConfirmOptions& o) {
  const std::string bed_hash = named_bed_hash(scene, scene_dir);
  if (finished_run_of(dir, scene, bed_hash)) return;
  fs::create_directories(dir);
  // A resume point or a finished run of other inputs would be refused by the run or mistaken
  // for this one; other inputs start over.
  if (!keeps_inputs(dir, scene, bed_hash) || (fs::exists(fs::path(dir) / "summary.json") && recorded_bed_hash(dir) != bed_hash)) {
    dem::clear_resume_points(dir);
    fs::remove(fs::path(dir) / "summary.json");
    fs::remove(fs::path(dir) / "saved-bed.hash");
    write_file_atomic((fs::path(dir) / "scene.json").string(), scene.dump(2) + "\n");
    if (!bed_hash.empty()) write_file_atomic((fs::path(dir) / "saved-bed.hash").string(), bed_hash);
  }
  coupling::CoupledRunOptions co;
  co.out_dir = dir;
  co.threads = o.threads;
  co.resume_dir = dir;
  co.should_stop = o.should_stop;
  if (o.on_progress) co.on_progress = [&](std::int64_t k, std::int64_t n, double t, const char* phase) { o.on_progress(which, k, n, t, phase); };
  coupling::run_coupled_scene(scene, scene_dir, co);
}

// A base run given by the user: finished, and of this scene. A run made by confirm keeps the
// scene it ran (scene.json), which must be this one; a run of `bedtwin couple` is checked by what
// its summary says (the scene's name, its coupling steps and settle steps when the scene gives
// them).
void check_base_run(const std::string& dir, const json& scene, const std::string& scene_dir) {
  const fs::path d(dir);
  if (!fs::exists(d / "summary.json") || !fs::exists(d / "series.csv"))
    throw std::invalid_argument("confirm: '" + dir + "' is not a finished coupled run (no summary.json or series.csv)");
  json sum;
  try {
    sum = json::parse(read_file((d / "summary.json").string()));
  } catch (const json::exception& e) {
    throw std::invalid_argument("confirm: '" + dir + "/summary.json' is not readable: " + e.what());
  }
  const std::string bed_hash = named_bed_hash(scene, scene_dir), ran_on = recorded_bed_hash(d);
  if (ran_on != bed_hash)
    throw std::invalid_argument("confirm: the base run '" + dir + "' ran on " +
                                (ran_on.empty() ? std::string("no saved bed") : "saved bed " + ran_on) + ", the scene's bed.saved is " +
                                (bed_hash.empty() ? std::string("not set") : "now " + bed_hash) +
                                " (bed.json differs: a bed rebuilt in the same folder is another bed)");
  if (fs::exists(d / "scene.json")) {
    if (!keeps_scene(d, scene)) throw std::invalid_argument("confirm: the base run '" + dir + "' ran another scene (its scene.json differs)");
    return;
  }
  const std::string name = scene.value("name", std::string("coupled")), ran = sum.value("name", std::string("coupled"));
  if (ran != name) throw std::invalid_argument("confirm: the base run '" + dir + "' is of scene '" + ran + "', not '" + name + "'");
  if (scene.contains("load") && scene["load"].value("gain", 1.0) != 1.0)
    throw std::invalid_argument("confirm: give the base run as confirm makes it (without --base-run): the scene has a load gain");
  if (scene.contains("coupling") && scene["coupling"].contains("steps") && sum.contains("coupling_steps") &&
      sum["coupling_steps"] != scene["coupling"]["steps"])
    throw std::invalid_argument("confirm: the base run '" + dir + "' made " + sum["coupling_steps"].dump() + " coupling steps, the scene " +
                                scene["coupling"]["steps"].dump());
}

// The base run: the given one, which must be a finished run of the scene, or run in OUT/base.
std::string base_run_of(const json& scene, const std::string& scene_dir, const ConfirmOptions& o) {
  if (!o.base_run.empty()) {
    check_base_run(o.base_run, scene, scene_dir);
    return o.base_run;
  }
  const std::string dir = (fs::path(o.out_dir) / "base").string();
  run_scene("base", scene, scene_dir, dir, o);
  return dir;
}

}  // namespace

ConfirmResult confirm_in_coupled_model(const BenchLog& log, const json& program, const Extensions& e, const json& scene,
                                       const std::string& scene_dir, const ConfirmOptions& o) {
  if (o.out_dir.empty()) throw std::invalid_argument("confirm: an output folder is needed");
  ConfirmResult r;
  fs::create_directories(o.out_dir);
  Extensions sensors;
  const json extended = scene_with_extension(scene, e, sensors, r.scene_changes, scene_dir);
  r.sensor_effects = sensors.to_json();
  if (r.scene_changes.empty() && r.sensor_effects.empty())
    throw std::invalid_argument("confirm: the diagnosis named no cause to confirm (verdict none or unexplained)");
  const LogSetup setup = setup_for_log(log, program, {});
  const Comparator cmp(log, setup.program);

  r.base_run = base_run_of(scene, scene_dir, o);
  if (r.scene_changes.empty()) {
    r.extended_run = r.base_run;
  } else {
    r.extended_run = (fs::path(o.out_dir) / "extended").string();
    r.reran = true;
    run_scene("extended", extended, scene_dir, r.extended_run, o);
  }
  auto warn_of = [&](const char* which, const std::string& dir) {
    try {
      for (const auto& w : coupling::summary_warnings(json::parse(read_file((fs::path(dir) / "summary.json").string()))))
        r.warnings.push_back(std::string(which) + " run: " + w);
    } catch (const json::exception& e) {
      r.warnings.push_back(std::string(which) + " run: its summary.json is not readable (" + e.what() + ")");
    }
  };
  warn_of("base", r.base_run);
  if (r.extended_run != r.base_run) warn_of("extended", r.extended_run);
  const SimResult base = coupled_run_channels((fs::path(r.base_run) / "series.csv").string(), setup.program);
  SimResult ext = coupled_run_channels((fs::path(r.extended_run) / "series.csv").string(), setup.program);
  apply_sensor_effects(ext, sensors);
  const Comparator::Score sb = cmp.score(base), se = cmp.score(ext);
  r.before = sb.held, r.after = se.held;
  r.J_before = sb.J_held, r.J_after = se.J_held;
  write_file_atomic((fs::path(o.out_dir) / "confirm.json").string(), r.to_json().dump(2) + "\n");
  return r;
}

json CandidatesConfirmation::to_json() const {
  json c = json::array();
  int carried = 0;
  for (const auto& k : candidates) {
    json e{{"name", k.name}, {"carried", k.carried}};
    if (!k.carried)
      e["why_not"] = k.why_not;
    else if (!k.error.empty())
      e["error"] = k.error;
    else
      e["confirmation"] = k.result.to_json();
    carried += k.carried ? 1 : 0;
    c.push_back(e);
  }
  return {{"candidates", c}, {"carried", carried}, {"base_run", base_run}, {"supported", supported.empty() ? json() : json(supported)}};
}

CandidatesConfirmation confirm_candidates(const BenchLog& log, const json& program,
                                          const std::vector<std::pair<std::string, Extensions>>& candidates, const json& scene,
                                          const std::string& scene_dir, const ConfirmOptions& o) {
  if (o.out_dir.empty()) throw std::invalid_argument("confirm: an output folder is needed");
  if (candidates.empty()) throw std::invalid_argument("confirm: no candidate causes to confirm");
  for (std::size_t i = 0; i < candidates.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (candidates[i].first == candidates[j].first)
        throw std::invalid_argument("confirm: the candidate '" + candidates[i].first + "' is given twice (each runs in OUT/NAME)");
  CandidatesConfirmation r;
  // Which candidates the scene carries is known before anything runs.
  for (const auto& [name, e] : candidates) {
    CandidateConfirmation k;
    k.name = name;
    try {
      Extensions sensors;
      json changes;
      scene_with_extension(scene, e, sensors, changes, scene_dir);
      k.carried = true;
    } catch (const std::invalid_argument& err) {
      k.why_not = err.what();
    }
    r.candidates.push_back(std::move(k));
  }
  fs::create_directories(o.out_dir);
  const bool any = std::any_of(r.candidates.begin(), r.candidates.end(), [](const CandidateConfirmation& k) { return k.carried; });
  ConfirmOptions oc = o;
  if (any) {
    // What all candidates share is checked once, outside their own errors: the log and its
    // program, and the base run (run here, in OUT/base as a single cause's confirmation has it,
    // or the given one, which must be a finished run of the scene). A failure here is the
    // confirmation's, not a candidate's.
    const LogSetup setup = setup_for_log(log, program, {});
    const Comparator cmp(log, setup.program);
    oc.base_run = base_run_of(scene, scene_dir, o);
    cmp.score(coupled_run_channels((fs::path(oc.base_run) / "series.csv").string(), setup.program));
    r.base_run = oc.base_run;
  }
  double best = 0.0;
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    CandidateConfirmation& k = r.candidates[i];
    if (!k.carried) continue;
    oc.out_dir = (fs::path(o.out_dir) / k.name).string();
    try {
      k.result = confirm_in_coupled_model(log, program, candidates[i].second, scene, scene_dir, oc);
    } catch (const coupling::CoupledRunStopped&) {
      throw;  // a stop: the same call continues, finished candidates are not run again
    } catch (const std::exception& err) {
      // A run that fails (a stone overlap past the scene's limit, a scene the cause makes
      // invalid) is that candidate's result; the others are still tried.
      k.error = err.what();
      continue;
    }
    if (k.result.reduction() > best) best = k.result.reduction(), r.supported = k.name;
  }
  write_file_atomic((fs::path(o.out_dir) / "confirm.json").string(), r.to_json().dump(2) + "\n");
  return r;
}

}  // namespace bedtwin::analysis
