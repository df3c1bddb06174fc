#pragma once
// A coupled scene (docs/coupled-scene.md): a DEM bed (a plain scene, settled first), one
// flexible type III sleeper (optionally with its under-sleeper pad) placed on it, an actuator
// load on the rail seats, and the coupled run. `bedtwin couple SCENE.json --out DIR`.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin {
namespace dem {
class DemSystem;
}

namespace coupling {

class CoupledSceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CoupledRunOptions {
  std::string out_dir;
  int threads = 0;
  bool dry_run = false;  // check the scene and build the bed, then return (nothing written)
  std::function<void(std::int64_t step, std::int64_t total, double t, const char* phase)> on_progress;
  std::function<void(const dem::DemSystem&)> on_sample;  // at every output sample
  std::function<bool()> should_stop;                     // polled every step; true stops the run
  // Each of the set-up's warnings as it is found, before the run (they are also in the summary).
  std::function<void(const std::string&)> on_warning;
  // Resume points: with a folder, a stopped run writes its state there (the DEM checkpoint and
  // resume.json: the coupled body's state, the sampling so far) before it stops, and every
  // `checkpoint_every` coupling steps (0: only when stopped); a run of the same scene started
  // with a saved state continues from it, bit for bit as if it had not stopped (series.csv is
  // cut back to the rows of the saved state and continued). Cleared when the run ends.
  std::string resume_dir;
  std::int64_t checkpoint_every = 0;
};

// The run was stopped through should_stop (its state saved when a resume folder was given).
class CoupledRunStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CoupledSummary {
  std::string name;
  int spheres = 0, bodies = 0, fe_nodes = 0, fe_elements = 0;
  std::int64_t settle_steps = 0, coupling_steps = 0;
  int substeps = 0;
  double dem_dt = 0, fe_dt = 0, sim_time = 0, sleeper_mass = 0;
  double final_settlement = 0, peak_acceleration = 0, mean_reaction = 0, mean_load = 0;
  double work_dem = 0, work_fe = 0;
  double wall_settle = 0, wall_dem = 0, wall_fe = 0, wall_transfer = 0;
  double bed_fastest_speed = 0, placed_at = 0, critical_fe_dt = 0;
  int max_stable_substeps = 0;
  // What the stability estimate took as the explicit oscillator: "surface node" (the explicit
  // interface, or the bonded hex8 pad) or "stone" (the implicit interface otherwise).
  std::string stability_limited_by;
  int stones_set_aside = 0;  // saved bed: stones the new sleeper (with a pad) overlapped, taken out
  // The builds that computed the run, oldest first (more than one when it was resumed from a
  // state another build saved: a warning then says so).
  std::vector<std::string> builds;
  // A saved bed: its folder and bed.json's hash; the share of the actuator load the model
  // carries (0.5 on a half-width bed, whose loads and reactions are all halves).
  std::string saved_bed, saved_bed_hash;
  double load_share = 1.0;
  // The sleeper's contact count over the samples; its peak acceleration from `peaks_after` s on
  // (0.5 s [paper], or the whole of a shorter run); a loading program, resolved; the monitoring
  // points of a saved bed (peak acceleration, displacement).
  double contacts_max = 0, contacts_mean = 0, peaks_after = 0, peak_acceleration_after = 0;
  nlohmann::json program, points;
  // A saved bed: the stone–stone contact forces under the sleeper by depth (probes::
  // forces_by_depth, 7 layers down to the base) at the sample of the largest load.
  nlohmann::json forces_at_peak;
  // Every flexible sleeper, the main one first (several on a saved bed, `bed.sleepers`): its
  // number, settlement, peaks, reaction, load, contacts and interface works.
  nlohmann::json sleepers;
  // The subgrade under the base, when the scene has one: its values per sleeper and on the base,
  // the base's largest downward and its final displacement (null without one).
  nlohmann::json subgrade;
  // The rails, when the scene has them: their section, pads, length and elements, which bed
  // sleepers carry them, the deflection at every seat at the end (null without rails).
  nlohmann::json rails;
  std::vector<std::pair<std::string, std::string>> columns;  // of series.csv (name, unit)
  std::vector<std::string> files;
  // The work exchanged at the interface both ways over the run (the larger side's total variation
  // of its cumulative work over the samples): loading and unloading cancel in the net works.
  double work_exchanged = 0;
  int refactorisations = 0;  // of the MFBD matrix with the interface stiffness (implicit interface)
  double solver_iterations = 0;  // conjugate-gradient iterations per MFBD step (implicit interface)
  std::string interface_solver;  // "direct" or "iterative" (coupling.interface_solver)
  // The MFBD body: its modes (0: the full body; coupling.modes) and the highest kept mode's frequency.
  int mfbd_modes = 0;
  double mfbd_highest_mode_hz = 0;
  int mfbd_columns = 0, mfbd_spread_shapes = 0;  // the static correction's columns kept and spread shapes met
  std::int64_t direct_steps = 0;  // MFBD steps solved directly with the interface tangent
  double direct_dofs_mean = 0;    // DOFs the tangent touched in those steps
  int direct_dofs_max = 0;
  std::int64_t direct_fallbacks = 0;  // direct steps solved on a factorisation of their own
  // |W_dem − W_fe| over the larger of the two net interface works (0 when no work was exchanged).
  double interface_mismatch() const;
  // |W_dem − W_fe| over the largest of the net works and the work exchanged.
  double interface_exchange_error() const;
  // What the scene's set-up found doubtful before the run (a sprung pad meshed finer than half
  // the bed's median stone); part of warnings().
  std::vector<std::string> setup_warnings;
  // Empty when the exchange error is within kChatterExchangeError and the set-up found nothing;
  // else what it means and what to change. Also in to_json() as "warnings".
  std::vector<std::string> warnings() const;
  nlohmann::json to_json() const;
};

// A sprung pad whose base elements are smaller than this share of the bed's median stone size
// (the geometric mean of an element's length and width) chattered on the mini bed: 0.52 × 0.50
// of a d50 ran sound, 0.42 × 0.50 and 0.28 × 0.34 did not (docs/paper.md "The pad's mesh").
inline constexpr double kSprungPadLeastElementD50 = 0.5;

// The net interface works of a sound staggered exchange agree to a few per cent (docs/mfbd.md).
inline constexpr double kSoundInterfaceMismatch = 0.05;
// Above this exchange error the exchange chatters and the run's channels are not the model's
// (measured, docs/mfbd.md: chattering runs 55–73 %, sound ones 0.4–5.5 %).
inline constexpr double kChatterExchangeError = 0.10;

// The warnings of a run's summary.json (its "warnings", or made from its interface works when an
// older summary lacks them).
std::vector<std::string> summary_warnings(const nlohmann::json& summary);

CoupledSummary run_coupled_scene(const nlohmann::json& doc, const std::string& base_dir, const CoupledRunOptions& o);

// The columns of series.csv (name, unit) every run has; a saved bed's monitoring points follow.
std::vector<std::pair<std::string, std::string>> coupled_series_columns();

}  // namespace coupling
}  // namespace bedtwin
