#pragma once
// Plain DEM scenes from JSON (format: docs/scene-format.md): materials and pairs, sphere and
// clump templates, particles and generators, plane walls, run settings and outputs.
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver/dem/system.h"

namespace bedtwin::dem {

// A scene that cannot be run; the message names the offending key (e.g. "walls[1].normal").
class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SceneRunOptions {
  std::string out_dir;        // overrides output.dir when set
  bool quiet = false;
  int threads = 0;            // 0: the scene's value (default: all cores)
  std::int64_t steps = -1;    // < 0: the scene's value
  std::string restart;        // continue from this checkpoint (same scene)
  std::string checkpoint;     // where checkpoints go (default: OUT/checkpoint.bin)
  std::int64_t checkpoint_every = 0;  // steps between checkpoints (0: only when stopped)
  // Called after every step (the callee rate-limits) and at every output sample.
  std::function<void(std::int64_t step, std::int64_t total, double sim_time)> on_progress;
  std::function<void(const DemSystem&)> on_sample;
};

// Asks a running scene to write a checkpoint and return (safe to call from a signal handler).
void request_stop();
bool stop_requested();
void clear_stop_request();

// Exit status of `bedtwin dem` when a run was stopped after writing its checkpoint.
inline constexpr int kExitCheckpointed = 3;

struct SceneSummary {
  std::string name;
  int bodies = 0, spheres = 0;
  std::int64_t steps = 0;
  double dt = 0.0, rayleigh_dt = 0.0, sim_time = 0.0, wall_s = 0.0;
  EnergyReport energy;
  ContactStats contacts;
  std::string out_dir;
  std::vector<std::string> files;
  // output.surface_angle: the free surface's angle over the samples of the run's second half.
  bool surface_angle = false;  // asked for
  int surface_angle_samples = 0;      // the second half's samples with an angle
  int surface_angle_second_half = 0;  // all of the second half's samples
  double surface_angle_mean_deg = 0.0, surface_angle_sd_deg = 0.0;
  bool checkpointed = false;  // stopped early; `checkpoint` continues it
  std::string checkpoint;
};

// The summary's physical figures as JSON (units in the key names); no wall time, no paths, so
// equal runs give equal JSON.
nlohmann::json summary_figures(const SceneSummary& s);

SceneSummary run_scene_file(const std::string& path, const SceneRunOptions& opts);
// A scene given as JSON; relative file names (meshes, templates) resolve against base_dir.
SceneSummary run_scene(const nlohmann::json& doc, const std::string& base_dir, const SceneRunOptions& opts);
// Validate without running (builds the model and takes one step); throw SceneError naming the key.
struct SceneInfo {
  std::string name;
  std::int64_t steps = 0;
  int bodies = 0, spheres = 0;
  double dt = 0.0, rayleigh_dt = 0.0;
};
SceneInfo validate_scene_file(const std::string& path);
SceneInfo validate_scene(const nlohmann::json& doc, const std::string& base_dir);

// The scene's particles, walls and meshes as a system ready to step: nothing run, nothing
// written (for solvers that drive the DEM themselves, such as the coupled sleeper).
struct BuiltScene {
  std::unique_ptr<DemSystem> system;
  SceneInfo info;
};
BuiltScene build_scene(const nlohmann::json& doc, const std::string& base_dir);

// The time series written at each output sample (energy.csv: name_unit columns), and one row.
struct SeriesColumn {
  std::string name, unit;  // unit "1": dimensionless or a count
};
std::vector<SeriesColumn> sample_columns();
std::vector<double> sample_row(const DemSystem& sys);

}  // namespace bedtwin::dem
