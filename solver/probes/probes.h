#pragma once
// A loading program run on a built bed, with the study's probes (docs/bed.md "Runs on a bed"):
// per sleeper the contact count with the ballast (Table 3), the settlement (Table 4), the
// acceleration and the ballast's reaction; at the monitoring points 1–5 the ballast's vertical
// displacement and acceleration. The sleepers are the bed's rigid boxes moving vertically (the
// flexible sleepers of the coupled model replace them in `bedtwin couple`).
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/bed/builder.h"
#include "solver/loading/loading.h"

namespace bedtwin::probes {

// The study's sleeper numbers of a preset's sleepers, in the bed's order: full7 → 1–7,
// bench3 → 3–5, slice → 4. Actuators F3, F4, F5 act on sleepers 3, 4, 5.
std::vector<int> sleeper_numbers(const bed::BedPreset& preset);

struct MonitoringPoint {
  std::string name;   // "1" … "5"
  int sleeper = 0;    // study number of the sleeper above it
  double depth = 0;   // below the sleeper bottom, m
  dem::Vec3 position = dem::Vec3::Zero();
  double radius = 0;  // m: its stones lie this close (0: the tracker's radius)
};
// The study's points [paper]: 1 = 200 mm below sleeper 3; 2, 3, 4 = 50, 200, 350 mm below
// sleeper 4; 5 = 200 mm below sleeper 5; under the rail seat (0.75 m from the track centre
// [our choice: the paper does not say where across the sleeper]) at the sleeper's centre along
// the track. Only the points under sleepers the preset has.
std::vector<MonitoringPoint> study_points(const bed::Bed& bed);

// The stones that stand for the monitoring points, chosen once: those whose centroid lies within
// `radius` of a point, or the point's own radius (at least the three nearest). state() gives each point's mass-weighted
// mean vertical position (unwrapped) and velocity of its stones, found by their ids (a spatial
// sort may move them between slots).
class PointTracker {
 public:
  PointTracker(const dem::DemSystem& sys, std::vector<MonitoringPoint> points, double radius);
  void state(const dem::DemSystem& sys, std::vector<double>& z, std::vector<double>& vz);
  const std::vector<MonitoringPoint>& points() const { return points_; }
  std::size_t stones(std::size_t p) const { return members_[p].size(); }
  // Of them, those within the radius (the rest are the nearest, taken to make three).
  std::size_t within_radius(std::size_t p) const { return within_.at(p); }
  // The stones' ids per point, as chosen (a resumed run takes them back: its bed has moved).
  const std::vector<std::vector<int>>& members() const { return members_; }
  void set_members(std::vector<std::vector<int>> members, std::vector<std::size_t> within);
  const std::vector<std::size_t>& within_radius() const { return within_; }

 private:
  std::vector<MonitoringPoint> points_;
  std::vector<std::vector<int>> members_;  // body ids per point
  std::vector<std::size_t> within_;
  std::vector<int> slot_of_;
};

// The averaging radius of the monitoring points on a section: 60 mm under a 350 mm layer (1.5
// mean stones of the TB/T 2140 grade), in proportion on others.
double point_radius(const bed::CrossSection& section);

// The contact forces under a sleeper by depth [the study: they fan out from under the sleeper
// and decay with depth]: the stone–stone contacts whose contact point lies in the box
// x ∈ [x_lo, x_hi], y ∈ [y_lo, y_hi], in `bins` equal layers from z_top down to z_top − depth;
// per layer its depth range below z_top, the contacts and the mean and largest force magnitude.
struct ForceLayer {
  double depth_lo = 0, depth_hi = 0;  // m below z_top
  int contacts = 0;
  double mean_N = 0, max_N = 0;
};
std::vector<ForceLayer> forces_by_depth(const dem::DemSystem& sys, double x_lo, double x_hi, double y_lo, double y_hi, double z_top,
                                        double depth, int bins);
nlohmann::json to_json(const std::vector<ForceLayer>& layers);

struct BedRunOptions {
  double sample_hz = 1000;          // series sampling
  // m: stones whose centroid lies this close to a point stand for it (at least the 3 nearest);
  // 0: 60 mm under a 350 mm layer, in proportion on other sections.
  double averaging_radius = 0;
  double report_after_s = 0.5;      // peaks from here on [paper: accelerations from 0.5 s]; all of a shorter run
  std::function<void(double t, double duration)> on_progress;
  std::function<bool()> should_stop;  // polled every sample
  // Resume points: with a folder, a stopped run saves its state there (resume.json: the samples
  // and peaks so far; one DEM checkpoint) and stops (summary "stopped", "saved"), and every
  // `checkpoint_every` samples (0: only when stopped). A run of the same `identity` (the
  // program and the bed) on the same bed, loaded afresh, continues from the saved state bit for
  // bit. Cleared when the run ends.
  std::string resume_dir;
  nlohmann::json identity;
  std::int64_t checkpoint_every = 0;
};

struct BedRun {
  std::vector<std::pair<std::string, std::string>> columns;  // name, unit
  std::vector<std::vector<double>> rows;
  nlohmann::json summary;
};

// Runs `program` on `bed` (which keeps running: the bed's state after the program is the
// run's end state). Throws LoadingError when the program drives an actuator whose sleeper the
// preset does not have.
BedRun run_program_on_bed(bed::Bed& bed, const loading::LoadingProgram& program, const std::string& bed_dir,
                          const BedRunOptions& o = {});

// series.csv (a header of name [unit]), summary.json.
void write_bed_run(const BedRun& run, const std::string& dir);

// FNV-1a of a text, 16 hex digits (names a bed by its bed.json).
std::string fnv1a_hex(const std::string& data);

}  // namespace bedtwin::probes
