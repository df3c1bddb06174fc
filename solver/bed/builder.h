#pragma once
// The bed builder: a preset's ballast bed deposited, levelled under the sleepers, the cribs and
// shoulders filled, trimmed to the profile, compacted by the preload on the sleepers, its void
// ratio measured in a stated control volume, and saved for the runs that use it (docs/bed.md).
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/bed/calibrate.h"
#include "solver/bed/geometry.h"
#include "solver/bed/gradation.h"
#include "solver/dem/resume_journal.h"
#include "solver/dem/system.h"

namespace bedtwin::bed {

struct AxisBox {
  dem::Vec3 lo = dem::Vec3::Zero(), hi = dem::Vec3::Zero();
  double volume() const { return (hi - lo).prod(); }
};

// The compaction preload [paper]: the sleeper loaded by a cosine between min and max force
// (per sleeper, full width), `cycles` cycles at `frequency`.
struct CompactionOptions {
  double cycles = 50;
  double frequency = 2.0;    // Hz
  double min_force = 5e3;    // N
  double max_force = 10e3;   // N
};

struct BedBuildOptions {
  std::string preset = "slice";
  CrossSection section;
  SieveCurve curve = tbt2140_special();
  CalibrationParams ballast;        // stones' elastic constants and the ballast–ballast pair
  int spheres_per_stone = 8;
  double min_sphere_fraction = 0.15;  // smallest sphere / the stone's sieve size
  // Ballast against the concrete sleeper and the base [our choice; the study found its values
  // by trial and error]: μ_s 0.6, e 0.5, the ballast's μ_r.
  double sleeper_friction = 0.6, sleeper_restitution = 0.5;
  double base_friction = 0.6, base_restitution = 0.5;
  double sleeper_mass = 353.0;      // kg, full type III sleeper (the mesher's mass)
  double layer_height = 0.12;       // m per rained layer
  double layer_settle_s = 0.08;     // s after each layer
  // While raining, stones buried this deep under the heap's surface and at rest are frozen
  // (not integrated, their mutual contacts held) and thawed when the rain ends; 0: never.
  double freeze_depth = 0.1;        // m
  double settle_s = 0.25;           // s after levelling, trimming and compaction
  // Rain, levelling, cribs and settling with stones of this Young's modulus (Pa; 0: the stones'
  // own), then a ramp to the stones' modulus before the void ratio and the preload: the step of
  // the deposition grows by √(E/E_deposit). Gravity packing is insensitive to the modulus while
  // the overlaps stay small (Lommen et al. 2014, Particuology 12:107); the ramp is recorded in
  // the report's `stiffening`.
  double deposit_modulus = 0;
  CompactionOptions compaction;
  std::uint64_t seed = 1;
  int threads = 0;                  // 0: all cores; the bed does not depend on it
  std::function<void(const std::string& phase, double simulated_s, const std::string& detail)> on_progress;
  std::function<bool()> should_stop;  // polled every 200 steps: true stops the build (BuildStopped)
  // Not part of the bed's options: load the last resume point of `resume_dir` and return the
  // bed as it stood there, without running (a look at a build in progress).
  bool inspect_only = false;
  // Resume points (not part of the bed's options): when set, the build saves its state here
  // after every settled layer, phase and preload cycle (resume.json and one DEM checkpoint), and
  // a build started with the same options and a saved state continues from it, bit for bit as
  // if it had not stopped. Other options there are an error. The points stay when the build
  // returns: the caller removes the folder once the bed is saved (a kill in between resumes).
  std::string resume_dir;
};

// The bed's sleepers as rigid boxes that move vertically (mass and load per sleeper).
struct SleeperBox {
  int mesh = -1;
  double x_centre = 0;
  double mass = 0;     // kg (half for a half-width preset)
  double z0 = 0;       // bottom height when placed
  double velocity = 0;  // m/s, vertical
};

struct VoidRatio {
  AxisBox box;
  double cell = 0;              // sampling grid spacing, m
  double solid_spheres = 0;     // volume of the sphere model inside the box, m³
  double solid_stones = 0;      // the same scaled to the stones' own volume (each clump's
                                // spheres stand for a stone that is larger than their union)
  double void_ratio_spheres = 0, void_ratio_stones = 0;
  // Whether the stones' estimate says anything: with few spheres a stone the scaled-up volume
  // can reach the whole box (it is capped there, and its void ratio is then 0 by construction).
  bool stones_resolved() const { return solid_stones < box.volume(); }
  nlohmann::json to_json() const;
};

// Void ratio in a box by sampling a regular grid of points (spacing `cell`): a point is solid
// when inside any sphere; `stone_factor[body]` (stone volume / union volume of its spheres,
// ≥ 1) scales each body's share to the stone it stands for (empty: 1). Periodic axes of the
// system are honoured.
VoidRatio void_ratio_in_box(const dem::DemSystem& sys, const AxisBox& box, double cell,
                            const std::vector<double>& stone_factor = {});

struct BedReport {
  std::string preset;
  int stones = 0, spheres = 0;
  double rained_stones = 0, levelled_out = 0, trimmed_out = 0;
  std::vector<double> achieved_passing;  // sieve analysis of the stones in the bed
  double max_gradation_deviation = 0;    // fraction
  double time_step = 0;
  double simulated_s = 0, wall_s = 0;
  double sphere_steps = 0;
  VoidRatio before_compaction, after_compaction;
  std::vector<double> cycle_settlement;  // sleeper settlement at the end of each preload cycle, m
  double preload_cycles = 0;             // run so far (a saved bed can be compacted further)
  double preload_start_bottom = 0;       // middle sleeper's bottom when the preload began, m
  double sleeper_settlement = 0;         // during the preload, m
  double sleeper_contacts = 0;           // ballast contacts on the middle sleeper at the end
  nlohmann::json stiffening = nlohmann::json::array();  // stiffness changes of the saved bed (stiffen_bed)
  // The build's phases in order, each {"phase", "wall_s", "simulated_s", "build"} (wall time
  // summed over the sessions a resumed build ran in; "build": the program build that finished
  // the phase, dem::build_id(); a later `bed compact` or `bed stiffen` adds its own).
  nlohmann::json phases = nlohmann::json::array();
  // Appends a phase: its wall time is the report's wall_s less the phases already listed, its
  // simulated time `simulated_total` less theirs; `build` empty: this program's.
  void mark_phase(const std::string& name, double simulated_total, const std::string& build = "");
  // The program builds that computed the bed, oldest first (a build, compaction or stiffening
  // adds its own, and a resumed one those of its resume points; more than one: a mixed bed).
  nlohmann::json builds = nlohmann::json::array();
  void note_builds(const std::vector<std::string>& run);
  // A bed saved before phases were listed: its history so far as one phase (before adding one).
  void itemise_earlier();
  nlohmann::json to_json() const;
};

// A built bed: the DEM system (planes, sleeper meshes, stones) and what describes it.
struct Bed {
  BedBuildOptions options;
  BedPreset preset;
  std::unique_ptr<dem::DemSystem> sys;
  std::vector<SleeperBox> sleepers;
  std::vector<int> stone_template;   // per body (creation order): template index
  std::vector<double> stone_scale;   // per body: scale of the template
  std::vector<double> stone_factor;  // per body slot order at build: stone / union volume
  AxisBox control_volume;
  BedReport report;
};

// The stated control volume: under the sleeper(s) (the middle one for several), the sleeper's
// width along the track, out to 0.3 m short of the sleeper end across it, from one largest
// stone above the base to one below the sleeper bottom.
AxisBox control_volume(const BedPreset& preset, const CrossSection& xs, double largest_stone);

Bed build_bed(const BedBuildOptions& o);

// What a build's resume folder holds (dem::read_resume_point): stage "0" raining under the
// sleepers, "1" the cribs, "2" trimmed, "3" settled with the sleepers held, "4" settled and
// measured or in the preload, "5" (deposited soft) ramped to the stones' modulus or in the
// preload after it; its detail says more.
using dem::ResumePoint;
using dem::read_resume_point;

// The compaction preload on a built (or loaded) bed: `c.cycles` more cycles with the sleepers
// free, then unloaded rest; the report's settlement per cycle, void ratio after compaction,
// contacts and cost are updated (cycles add up across calls).
// With `resume_dir`, a resume point after the ramp and every cycle (the DEM state, the sleepers,
// the report so far), and a call with a saved state of the same `identity` on the bed loaded
// afresh continues from it bit for bit; stopped through bed.options.should_stop (BuildStopped).
// The points stay when it returns: the caller removes them once the bed is saved.
void compact_bed(Bed& bed, const CompactionOptions& c,
                 const std::function<void(const std::string& phase, double simulated_s, const std::string& detail)>& on_progress = {},
                 const std::string& resume_dir = {}, const nlohmann::json& identity = {});
// A saved bed's stones made stiffer (or softer) in place: a bed packed with soft stones (cheap
// time steps) carries a study-scale load with stones nearer granite's modulus.
struct StiffenOptions {
  double youngs_modulus = 5e9;  // Pa, the stones' new modulus (the profile walls' too)
  double ramp_s = 0.05;         // geometric ramp from the old modulus, in `stages` steps
  int stages = 20;
  double settle_s = 0.1;        // then at rest under the sleepers' weight at the new modulus
};
// The modulus goes from the bed's to `s.youngs_modulus` in equal ratios over the ramp with the
// sleepers free under their weight; the time step is scaled by √(E_old/E_new) (the Rayleigh step
// at the same fraction) from the ramp's start when stiffening and after it when softening. The
// contact history stays. Updates the options, the time step and the report (void ratio after
// compaction, contacts, cost, and a `stiffening` record with the sleeper's rise and the kinetic
// energy left). Stopped through bed.options.should_stop (BuildStopped) with the bed unchanged
// on disk (the caller saves only on return).
void stiffen_bed(Bed& bed, const StiffenOptions& s,
                 const std::function<void(const std::string& phase, double simulated_s, const std::string& detail)>& on_progress = {});
// The load on sleeper k of the model at time t (N, downward; a half-width model carries half).
using SleeperLoad = std::function<double(double t, int sleeper)>;
// Runs the bed `steps` steps with its sleepers free: each moves vertically under its weight,
// the ballast's force on its mesh and `load`, integrated at the DEM step (semi-implicit Euler).
void run_bed(Bed& bed, std::int64_t steps, const SleeperLoad& load = {});
// Ballast contacts on the middle sleeper now.
double sleeper_contacts(const Bed& bed);

// The bed folder: bed.json (preset, options, report, templates, bodies), bed.ckpt (the DEM
// state with contact history), bed.vtu (spheres for ParaView).
void save_bed(const Bed& bed, const std::string& dir);
// Rebuilds the system as it was saved (same walls, sleeper meshes, materials, settings) and
// continues from the checkpoint. Throws naming the file when it is missing or does not match.
Bed load_bed(const std::string& dir, int threads = 0);

// Options from JSON ("preset", "spheres_per_stone", "seed", "compaction": {...}, "ballast":
// calibration params, "section": {...}, "curve": {...}); unknown keys are errors naming them.
BedBuildOptions bed_build_options_from_json(const nlohmann::json& j, const std::string& where);
// The DEM materials of a bed built with these options (ballast, base, sleeper, smooth).
dem::MaterialTable bed_materials(const BedBuildOptions& o);
nlohmann::json to_json(const BedBuildOptions& o);

}  // namespace bedtwin::bed
