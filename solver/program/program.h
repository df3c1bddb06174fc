#pragma once
// Programs and the worker that runs them (docs/programs.md).
//
// A program is the JSON a client submits: {"type": "dem" | "coupled", "name": ..., "scene":
// {...}} (a DEM scene, docs/scene-format.md, or a coupled scene, docs/coupled-scene.md). The
// worker (`bedtwin run PROGRAM.json --out DIR`) runs one program into one run folder. It is the
// same code whether the server's local executor starts it or a cluster scheduler does:
//   - it resumes by itself from DIR's checkpoint when DIR holds an unfinished run of the same
//     program (a requeued job needs no other flags);
//   - SIGTERM, SIGINT and SIGUSR1 write a checkpoint and exit with kExitCheckpointed;
//   - progress and state go to stdout as JSON lines (one event per line);
//   - DIR/summary.json is written last: its presence means the run is complete.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin::program {

using nlohmann::json;

// Worker exit codes.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;        // the run failed (diagnostic in the error event)
inline constexpr int kExitInvalid = 2;       // the program is invalid or the folder is unusable
inline constexpr int kExitCheckpointed = 3;  // stopped by a signal after writing its checkpoint
inline constexpr int kExitStopped = 4;       // stopped by a signal, no checkpoint: rerun starts over

// A program that cannot run; `field` is the JSON path of the offending key.
class ProgramError : public std::runtime_error {
 public:
  ProgramError(std::string field, const std::string& message)
      : std::runtime_error(message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

struct ProgramInfo {
  std::string type, name;
  std::int64_t total_steps = 0;
  int spheres = 0, bodies = 0;
  double dt = 0.0, rayleigh_dt = 0.0;
  std::vector<std::string> warnings;  // what the check found doubtful but not wrong (it runs)
};

// Checks a program completely (it builds the model and takes its first step) without writing
// anything. Relative file names inside the scene resolve against base_dir.
ProgramInfo validate_program(const json& program, const std::string& base_dir);

// The program's canonical text (sorted keys, no spaces): equal programs have equal text.
std::string canonical_text(const json& program);

struct WorkerOptions {
  std::string out_dir;
  std::string base_dir = ".";
  bool fresh = false;                 // discard an unfinished run in out_dir instead of resuming
  int threads = 0;                    // 0: all cores
  std::int64_t checkpoint_every = -1;  // steps; < 0: a tenth of the run
  double progress_interval_s = 0.25;  // at most this often a progress event
  std::function<void(const json&)> emit;  // event sink (the CLI prints one line per event)
};

// Runs the program into opts.out_dir; returns a worker exit code. Never throws.
int run_worker(const json& program, const WorkerOptions& opts);

}  // namespace bedtwin::program
