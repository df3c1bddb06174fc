#pragma once
// Resume points of a long computation on a DEM system: `resume.json` (what the computation
// carries besides the DEM state, and the identity of the inputs it belongs to) naming one DEM
// checkpoint, `resume-N.ckpt`. The checkpoint is written first under a new name, then
// resume.json atomically, then the old checkpoint removed: a stop at any moment leaves the
// last complete point. Used by the bed builder and the coupled runs.
//
// A state also records the builds that computed it (`builds`: version, commit, "+dirty" for a
// tree with changes; bedtwin/build_id.h). A stopped run may be resumed by another build: it goes
// on, and builds_of_run() says so, for the run's report to carry.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/dem/system.h"

namespace bedtwin::dem {

class ResumeJournal {
 public:
  // `format` names the kind of state; `identity` the inputs (a saved state of other inputs is
  // refused); `what` says in messages what the inputs are ("options", "scene").
  ResumeJournal(std::string dir, std::string format, nlohmann::json identity, std::string what);
  bool active() const { return !dir_.empty(); }
  std::string file() const;
  // The saved state, or null when there is none; throws naming the file when it is unreadable,
  // of another kind, or of other inputs.
  nlohmann::json load() const;
  // The DEM checkpoint a loaded state names.
  std::string checkpoint(const nlohmann::json& state) const;
  // Saves `state` with the system's checkpoint (no-op when not active).
  void save(nlohmann::json state, const DemSystem& sys);
  // Removes the state and its checkpoints (a finished computation).
  void clear() const;
  // The builds that computed this run so far, oldest first, this one last: one entry unless it
  // was resumed from a state another build saved ("unrecorded" for a state older than the
  // record).
  std::vector<std::string> builds_of_run() const;

 private:
  std::string dir_, format_, what_;
  nlohmann::json identity_;
  mutable int generation_ = 0;
  mutable std::vector<std::string> builds_;  // of the loaded state
};

// This program's build (version, commit, "+dirty").
const char* build_id();

// The phase and detail of a folder's last resume point, for messages; empty `stage` when none.
struct ResumePoint {
  std::string stage, detail;
  double simulated_s = 0;
};
ResumePoint read_resume_point(const std::string& dir);
// Removes a folder's resume.json and every resume-N.ckpt (nothing else).
void clear_resume_points(const std::string& dir);

}  // namespace bedtwin::dem
