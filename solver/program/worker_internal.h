#pragma once
// Pieces the worker's program kinds share (program.cpp, analysis_jobs.cpp).
#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "bedtwin/version.h"
#include "db/run_file.h"
#include "solver/program/program.h"

namespace bedtwin::program::detail {

// Progress events at most every `interval` seconds (and at the end), with rate and ETA.
class ProgressEvents {
 public:
  ProgressEvents(const WorkerOptions& o) : o_(o), t0_(std::chrono::steady_clock::now()), last_(t0_) {}
  void operator()(std::int64_t step, std::int64_t total, double t, const char* phase = nullptr) {
    const auto now = std::chrono::steady_clock::now();
    if (first_ < 0) first_ = step;
    // The first event only after one interval: the first step includes the setup.
    if (step < total && now - last_ < std::chrono::duration<double>(o_.progress_interval_s)) return;
    last_ = now;
    const double wall = std::chrono::duration<double>(now - t0_).count();
    const double rate = wall > 0 ? static_cast<double>(step - first_ + 1) / wall : 0.0;
    json ev{{"event", "progress"}, {"step", step}, {"total", total}, {"sim_time", t},
            {"percent", total > 0 ? 100.0 * static_cast<double>(step) / static_cast<double>(total) : 100.0},
            {"steps_per_s", rate}};
    if (phase) ev["phase"] = phase;
    ev["eta_s"] = rate > 0 ? json(static_cast<double>(total - step) / rate) : json(nullptr);
    if (o_.emit) o_.emit(ev);
  }

 private:
  const WorkerOptions& o_;
  std::chrono::steady_clock::time_point t0_, last_;
  std::int64_t first_ = -1;
};

inline void emit_started(const WorkerOptions& o, const ProgramInfo& info, bool resumed) {
  if (o.emit)
    o.emit(json{{"event", "started"}, {"name", info.name}, {"type", info.type}, {"total", info.total_steps},
                {"spheres", info.spheres}, {"bodies", info.bodies}, {"dt", info.dt}, {"rayleigh_dt", info.rayleigh_dt},
                {"resumed", resumed}, {"code_version", kVersion}});
}


inline int fail(const WorkerOptions& o, int code, const std::string& msg, const std::string& field = {}) {
  if (o.emit) o.emit(json{{"event", "error"}, {"exit_code", code}, {"message", msg}, {"field", field}});
  return code;
}

// A run stopped by a signal (`why`): checkpointed (exit 3) when `resume_dir` holds a resume
// point, naming it; else stopped (exit 4) and the next run starts over.
int stopped_exit(const WorkerOptions& o, const std::string& why, const std::string& resume_dir);
// Keys of a program outside `keys` are errors naming the key and the accepted ones.
void only(const json& p, const std::set<std::string>& keys);
// The program's "name" (at most 200 characters), or the fallback.
std::string name_of(const json& p, const std::string& fallback);
// The columns of a CSV series file (a header line, then rows of numbers) as run-file series.
std::vector<db::Series> read_series_csv(const std::filesystem::path& file, const std::vector<std::pair<std::string, std::string>>& columns);
// DIR/results.h5 with the program, the code version, the summary and the series.
void write_results(const std::filesystem::path& dir, const std::string& text, const json& summary, std::vector<db::Series> series);
// Bench, comparison and diagnosis programs (docs/programs.md).
bool is_analysis_type(const std::string& type);
ProgramInfo validate_analysis_program(const json& program, const std::string& base_dir);
int run_analysis_program(const json& program, const WorkerOptions& o, const ProgramInfo& info, const std::string& text,
                         const std::filesystem::path& dir);
// Bed programs: building a bed, a loading program on a built bed (bed_jobs.cpp).
bool is_bed_type(const std::string& type);
ProgramInfo validate_bed_program(const json& program, const std::string& base_dir);
int run_bed_program(const json& program, const WorkerOptions& o, const ProgramInfo& info, const std::string& text,
                    const std::filesystem::path& dir);

}  // namespace bedtwin::program::detail
