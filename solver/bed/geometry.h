#pragma once
// Bed geometry: the track cross-section of the bench [paper], the presets full7 / bench3 /
// slice, and what a preset holds (volumes, stones, spheres, work) before anything is built.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/bed/gradation.h"

namespace bedtwin::bed {

// Transverse section (y across the track, z up from the base boundary, y = 0 on the centreline).
struct CrossSection {
  double depth_below_sleeper = 0.35;  // m [paper]
  double top_width = 3.6;             // m, width of the bed's top ("shoulder width") [paper]
  double side_slope = 1.75;           // horizontal per vertical [paper]
  double shoulder_height = 0.15;      // m, shoulder heaped above the sleeper top [paper]
  double sleeper_length = 2.6;        // m, type III [literature]
  double sleeper_width = 0.30;        // m, bottom width (≈ 0.32 at the rail seat, 0.28 at the centre) [literature]
  double sleeper_height = 0.2075;     // m, mean of 0.230 (rail seat) and 0.185 (centre) [literature]
  double spacing = 0.6;               // m, sleeper spacing [paper]

  double sleeper_bottom() const { return depth_below_sleeper; }
  double sleeper_top() const { return depth_below_sleeper + sleeper_height; }
  double shoulder_top() const { return sleeper_top() + shoulder_height; }
  double base_half_width() const { return 0.5 * top_width + side_slope * shoulder_top(); }
  // Height of the ballast surface at transverse position y: crib ballast to the sleeper top
  // within the sleeper length, the heaped shoulder out to half the top width, then the slope.
  double surface(double y) const;
  // Ballast cross-section area (m²) over |y| ≤ half (sleeper not removed): exact, piecewise.
  double area(double half) const;
  void validate() const;  // throws std::invalid_argument naming the field
};

struct BedPreset {
  std::string name;
  int sleepers = 1;
  double length = 0.6;      // along the track (x), m
  bool periodic = false;    // along the track
  bool half_width = false;  // y ≥ 0 with a symmetry wall at y = 0
  std::string description;
};
// "full7" (the study's seven sleepers, end walls), "bench3" (the middle three, end walls),
// "slice" (one sleeper bay, periodic along the track, half width by symmetry).
BedPreset bed_preset(const std::string& name);
std::vector<std::string> bed_preset_names();

struct BedPlan {
  BedPreset preset;
  double bulk_volume = 0;      // ballast region, sleepers removed (m³)
  double sleeper_volume = 0;   // inside the region (m³)
  double void_ratio = 0.332;   // target after compaction [paper]
  double solid_volume = 0;     // bulk / (1 + void ratio)
  double solid_mass = 0;       // kg
  GradationSample stones;      // drawn for the solid volume
  int spheres_per_stone = 0;
  double spheres = 0;
  double smallest_sphere = 0;  // m (from the smallest stone and the templates' smallest sphere fraction)
  double time_step = 0;        // s, at dt_fraction of its Rayleigh time
  double simulated_time = 0;   // s: deposition + compaction preload + the loading program
  double sphere_steps = 0;     // spheres × steps: the work, comparable with `bedtwin bench dem`
  nlohmann::json to_json() const;
};

struct PlanOptions {
  double void_ratio = 0.332;
  double density = 2650;            // kg/m³
  int spheres_per_stone = 8;            // the bed builder's default (BedBuildOptions)
  double min_sphere_fraction = 0.15;  // smallest sphere / sieve size (the filling's floor), as the builder
  double youngs_modulus = 5e8, poisson_ratio = 0.25, dt_fraction = 0.2;
  double deposition_s = 1.5;        // rain and settle
  double preload_cycles = 50, preload_hz = 2;  // compaction preload [paper]
  double program_s = 5.0;           // 10 cycles at 2 Hz [paper]
  std::uint64_t seed = 1;
};
BedPlan plan_bed(const BedPreset& preset, const CrossSection& xs, const SieveCurve& curve,
                 const std::vector<TemplateSize>& templates, const PlanOptions& o = {});

}  // namespace bedtwin::bed
