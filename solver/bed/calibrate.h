#pragma once
// Calibration virtual tests on the template stones, as the study calibrated its ballast
// (paper §2: tilting plate, drop test, incline rolling test, angle of repose), and a search
// that adjusts μ_s, e and μ_r until the tests meet their targets.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "solver/dem/clump.h"
#include "solver/dem/material.h"

namespace bedtwin::bed {

// The stone–plate contact of these tests is stone on stone: the plate is a granite slab with
// the ballast's elastic constants and the ballast–ballast pair properties, so the tests
// calibrate the ballast–ballast pair.
struct CalibrationParams {
  double restitution = 0.6;         // e [paper]
  double sliding_friction = 0.861;  // μ_s [paper]
  double rolling_friction = 0.03;   // μ_r [paper]
  dem::RollingModel rolling = dem::RollingModel::kConstantTorque;
  // Reduced modulus [our choice]: single-stone tests hardly depend on stiffness (the
  // `stiffness_check` of the drop test measures it), and it allows a ~10⁻⁵ s step.
  double youngs_modulus = 5e8;      // Pa
  double poisson_ratio = 0.25;
  double density = 2650;            // kg/m³ [literature, granite]
  double dt_fraction = 0.2;         // of the Rayleigh time step of the smallest sphere
  int threads = 0;                  // trials run in parallel (0: all cores); results do not depend on it
};

// The ballast–ballast contact of these parameters.
dem::PairProperties ballast_pair(const CalibrationParams& p);

// The parameters as JSON (restitution, sliding_friction, rolling_friction, rolling_model,
// youngs_modulus_Pa, poisson_ratio, density_kg_per_m3, dt_fraction), and back; the reader also
// takes a file written by `bedtwin calibrate search --out` (its "params"). Errors name the key.
nlohmann::json to_json(const CalibrationParams& p);
CalibrationParams calibration_params_from_json(const nlohmann::json& j, const std::string& where);

struct CalibrationResult {
  std::string test;
  std::string quantity;
  double value = 0;
  std::string unit;
  double target = 0;
  double tolerance = 0;  // absolute, in `unit`
  bool pass = false;
  std::vector<double> trials;
  double std_error = 0;  // of the mean over the trials (scatter of irregular stones)
  nlohmann::json detail;  // per-trial and setup details
  double wall_s = 0;
  nlohmann::json to_json() const;
};

// The clump's most stable resting face, as a person lays a stone on a plate: the facet of the
// convex hull of its spheres with the largest tipping angle atan(margin / height) (margin: from
// the centroid's foot to the nearest facet edge). Returns the rotation that turns that facet's
// outward normal to −z; the angle itself through `tip_angle` (rad).
Eigen::Quaterniond most_stable_rest(const dem::ClumpShape& c, double* tip_angle = nullptr);

// The four default templates filled with `spheres` spheres at `sieve_size` (m).
std::vector<dem::ClumpShape> calibration_stones(int spheres = 30, double sieve_size = 0.040);

// Tilting plate: each stone rests flat, gravity turns slowly (1°/s past 20°); μ = tan θ at first
// slip (0.2 mm along the slope). The mean over the stones; target 0.861.
CalibrationResult tilt_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones);
// Drop test: `drops` drops from 0.2 m (lowest point), random orientation; e = √(h/H) of the
// centroid's first rebound. Mean; target 0.6.
CalibrationResult drop_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones, int drops = 40);
// Incline rolling: a 60° plate meeting a horizontal one; each stone released at rest with its
// lowest point 30 mm above the horizontal plate, in `per_stone` orientations about the plate
// normal; the horizontal distance from the foot of the incline to the centroid at rest. Mean;
// target 34.532 mm.
CalibrationResult roll_test(const CalibrationParams& p, const std::vector<dem::ClumpShape>& stones, int per_stone = 6);

struct ReposeOptions {
  int stones = 400;           // stones in the cylinder
  int spheres = 12;           // spheres per stone
  double cylinder_radius = 0.15;  // m
  double lift_speed = 0.1;    // m/s
  std::uint64_t seed = 1;
  int heaps = 1;              // heaps of seeds seed, seed + 1, …: the result is their mean
};
// Angle of repose by cylinder lift: stones (the gradation below 40 mm) rained into a cylinder on
// a plate, the cylinder lifted, the heap let come to rest; α = arctan(h1/r) with h1 the heap
// height and r the base radius of the cone fitted to the heap's outer profile. Target 37.5°.
// One heap of 400 stones scatters by about 11° between seeds (docs/bed.md), so a decision to a
// few degrees takes the mean of many: `heaps` of them, each with its own seed; `trials` holds
// their angles, `std_error` the standard error of the mean, `detail.heaps` each heap's detail.
CalibrationResult repose_test(const CalibrationParams& p, const ReposeOptions& o = {});

struct CalibrationTargets {
  double tilt_mu = 0.861, drop_e = 0.6, roll_mm = 34.532, repose_deg = 37.5;  // [paper]
};
struct CalibrationFit {
  CalibrationParams params;
  std::vector<CalibrationResult> results;  // the tests at the fitted parameters
  nlohmann::json iterations = nlohmann::json::array();
  bool converged = false;
  nlohmann::json to_json() const;
};
// Sequential one-parameter solves (secant, bracketed): μ_s from the tilt test, e from the drop
// test, μ_r from the rolling test, repeated until none moves; the repose test checks the result.
CalibrationFit calibrate(const CalibrationParams& start, const CalibrationTargets& t,
                         const std::vector<dem::ClumpShape>& stones, bool with_repose = true);

}  // namespace bedtwin::bed
