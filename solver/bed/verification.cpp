#include "solver/bed/verification.h"

#include "solver/bed/calibrate.h"
#include "solver/bed/gradation.h"
#include "solver/bed/sphere_fill.h"

namespace bedtwin::bed {

namespace {

const std::vector<dem::ClumpShape>& stones() {
  static const auto s = calibration_stones(30);
  return s;
}

std::vector<verify::Result> tilt_coulomb() {
  CalibrationParams p;
  const auto r = tilt_test(p, stones());
  return {verify::relative("bed/calibration/tilt_coulomb", "Coulomb: a sliding stone moves at tan θ = μ_s (0.861)",
                           p.sliding_friction, r.value, 0.015)};
}

std::vector<verify::Result> drop_sphere() {
  CalibrationParams p;
  p.dt_fraction = 0.05;
  const auto ball = dem::make_clump_shape("ball", {Eigen::Vector3d::Zero()}, {0.02});
  const auto r = drop_test(p, {ball}, 1);
  return {verify::relative("bed/calibration/drop_sphere", "contact restitution e = 0.6 of a sphere on the plate (EDEM damping)",
                           p.restitution, r.value, 0.02)};
}

std::vector<verify::Result> search() {
  // The study's calibration targets [paper], met by adjusting μ_s, e, μ_r from its own values.
  const auto fit = calibrate(CalibrationParams{}, CalibrationTargets{}, stones(), false);
  std::vector<verify::Result> out;
  for (const auto& r : fit.results)
    out.push_back(verify::absolute("bed/calibration/search/" + r.test, "study target (" + r.quantity + ")", r.target, r.value,
                                   r.tolerance, r.unit));
  return out;
}

std::vector<verify::Result> gradation() {
  std::vector<TemplateSize> t;
  for (const auto& p : default_stone_params()) {
    const auto m = synthetic_stone(p);
    t.push_back({mesh_mass_properties(m).volume, measure_stone(m).sieve_size});
  }
  dem::Rng rng(11);
  const auto curve = tbt2140_special();
  const auto s = sample_gradation(curve, t, 0.3, rng);
  std::vector<verify::Result> out;
  for (std::size_t k = 1; k + 1 < curve.sizes.size(); ++k)
    out.push_back(verify::absolute("bed/gradation/passing_" + std::to_string(static_cast<int>(curve.sizes[k] * 1e3 + 0.5)) + "mm",
                                   "TB/T 2140-2008 special grade, band midpoint", 100 * curve.passing[k], 100 * s.achieved[k], 2.0, "%"));
  return out;
}

}  // namespace

std::vector<verify::Case> verification_cases() {
  return {{"bed/gradation", gradation},
          {"bed/calibration/tilt_coulomb", tilt_coulomb},
          {"bed/calibration/drop_sphere", drop_sphere},
          {"bed/calibration/search", search}};
}

}  // namespace bedtwin::bed
