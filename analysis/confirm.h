#pragma once
// The confirming re-run (docs/diagnosis.md, "Confirming in the coupled model"): the cause the
// diagnosis named on the reduced model is put into the coupled DEM–MFBD scene, the scene is run
// again, and the held-out NRMSE of the coupled model against the log is measured before (the
// scene as it is) and after (the scene with the fitted extension).
//
// What the coupled scene can carry today: load_calibration (the actuator delivers gain × the
// commanded force, scene `load.gain`), actuator_dynamics (its first-order lag, `load.lag`),
// subgrade (the bed's base on a mass, spring and dashpot, `subgrade`) and the sensor-side causes
// (accelerometer_mount, transducer_drift: applied to the coupled run's readings, no new run).
// Any other cause is refused, naming it and what the scene lacks for it.
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "analysis/benchlog.h"
#include "analysis/track_model.h"

namespace bedtwin::analysis {

struct ConfirmOptions {
  std::string out_dir;   // OUT/base (when no base run is given) and OUT/extended
  std::string base_run;  // a finished run of the scene as it is (its folder); empty: run it in OUT/base
  int threads = 0;       // DEM threads (0: the scene's)
  // Progress of a coupled run: which one ("base" or "extended"), then the coupled run's own.
  std::function<void(const std::string& run, std::int64_t step, std::int64_t total, double t, const char* phase)> on_progress;
  std::function<bool()> should_stop;  // a stopped run keeps its resume point: the same call continues it
};

struct ConfirmResult {
  json scene_changes = json::object();   // what the extension changed in the scene
  json sensor_effects = json::object();  // applied to the readings
  std::string base_run, extended_run;    // run folders (extended == base: sensor-side causes only)
  bool reran = false;                    // a new coupled run was made
  std::map<std::string, double> before, after;  // held-out NRMSE per channel
  double J_before = 0, J_after = 0;             // mean of NRMSE² over channels
  // What the runs' summaries warn of (a chattering exchange: its channels are not the model's),
  // each prefixed by the run ("base run: ", "extended run: ").
  std::vector<std::string> warnings;
  double reduction() const;                     // 1 − √J_after/√J_before
  json to_json() const;
};

// The coupled scene with the physical part of `e`; its sensor-side part goes to `sensors`.
// Throws std::invalid_argument naming a cause the coupled scene cannot express. `scene_dir`: where
// a relative bed.saved is read from (a hanging sleeper needs the bed's numbering of its sleepers).
json scene_with_extension(const json& scene, const Extensions& e, Extensions& sensors, json& changes,
                          const std::string& scene_dir = "");

// `program`: the bench program the log was recorded with (missing: the log's own). `scene_dir`:
// the folder relative paths in the scene are read from.
ConfirmResult confirm_in_coupled_model(const BenchLog& log, const json& program, const Extensions& e, const json& scene,
                                       const std::string& scene_dir, const ConfirmOptions& o);

// An ambiguous diagnosis names two causes the log cannot tell apart on the reduced model. The
// coupled model can: each candidate it carries is run in it (OUT/NAME, sharing one base run in
// OUT/base), and the one that brings the coupled model nearest the log is the one the coupled
// model supports. A candidate the scene cannot carry is listed with why, one whose run fails
// with its error. Names must differ (each is a folder).
struct CandidateConfirmation {
  std::string name;
  bool carried = false;
  std::string why_not;  // not carried: what the coupled scene lacks
  std::string error;    // carried, but its run failed (the message); the other candidates are still tried
  ConfirmResult result;
};
struct CandidatesConfirmation {
  std::vector<CandidateConfirmation> candidates;
  std::string base_run;   // the one base run (OUT/base, or the given one); empty when no candidate is carried
  std::string supported;  // the carried candidate with the largest reduction, if it lowers the NRMSE; else empty
  json to_json() const;
};
CandidatesConfirmation confirm_candidates(const BenchLog& log, const json& program,
                                          const std::vector<std::pair<std::string, Extensions>>& candidates, const json& scene,
                                          const std::string& scene_dir, const ConfirmOptions& o);

}  // namespace bedtwin::analysis
