#include "solver/bed/geometry.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace bedtwin::bed {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

void CrossSection::validate() const {
  auto need = [](bool ok, const char* field, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("bed.") + field + ": " + what);
  };
  need(depth_below_sleeper >= 0.02 && depth_below_sleeper < 2.0, "depth_below_sleeper_m", "must be 0.02–2 m");
  need(sleeper_length >= 0.05 && sleeper_length < 5.0, "sleeper_length_m", "must be 0.05–5 m");
  need(top_width >= sleeper_length && top_width < 10.0, "top_width_m", "must be at least the sleeper length and below 10 m");
  need(side_slope >= 0.5 && side_slope <= 5.0, "side_slope", "must be 0.5–5 (horizontal per vertical)");
  need(shoulder_height >= 0.0 && shoulder_height < 1.0, "shoulder_height_m", "must be 0–1 m");
  need(sleeper_width >= 0.02 && sleeper_width < spacing, "sleeper_width_m", "must be 0.02 m up to the spacing");
  need(sleeper_height >= 0.01 && sleeper_height < 0.5, "sleeper_height_m", "must be 0.01–0.5 m");
  need(spacing >= 0.05 && spacing < 2.0, "spacing_m", "must be 0.05–2 m");
}

double CrossSection::surface(double y) const {
  const double a = std::abs(y);
  if (a <= 0.5 * sleeper_length) return sleeper_top();
  if (a <= 0.5 * top_width) return shoulder_top();
  return std::max(0.0, shoulder_top() - (a - 0.5 * top_width) / side_slope);
}

double CrossSection::area(double half) const {
  // ∫_{-half}^{half} surface(y) dy, piece by piece.
  const double l = 0.5 * sleeper_length, w = 0.5 * top_width, b = base_half_width();
  auto one_side = [&](double h) {
    double s = std::min(h, l) * sleeper_top();
    if (h > l) s += (std::min(h, w) - l) * shoulder_top();
    if (h > w) {
      const double x = std::min(h, b) - w;  // along the slope
      s += x * shoulder_top() - 0.5 * x * x / side_slope;
    }
    return s;
  };
  return 2.0 * one_side(half);
}

std::vector<std::string> bed_preset_names() { return {"full7", "bench3", "slice"}; }

BedPreset bed_preset(const std::string& name) {
  if (name == "full7") return {"full7", 7, 7 * 0.6, false, false, "the study's model: seven sleepers, end walls, full width"};
  if (name == "bench3") return {"bench3", 3, 3 * 0.6, false, false, "the three loaded sleepers, end walls, full width"};
  if (name == "slice") return {"slice", 1, 0.6, true, true, "one sleeper bay, periodic along the track, half width by symmetry"};
  throw std::invalid_argument("bed.preset: unknown preset '" + name + "' (full7, bench3, slice)");
}

BedPlan plan_bed(const BedPreset& preset, const CrossSection& xs, const SieveCurve& curve,
                 const std::vector<TemplateSize>& templates, const PlanOptions& o) {
  xs.validate();
  if (!(o.void_ratio > 0.1 && o.void_ratio < 2.0)) throw std::invalid_argument("bed.void_ratio: must be 0.1–2");
  BedPlan p;
  p.preset = preset;
  p.void_ratio = o.void_ratio;
  const double length = preset.sleepers * xs.spacing;
  const double half = xs.base_half_width();
  const double width_share = preset.half_width ? 0.5 : 1.0;
  const double section = xs.area(half) * width_share;
  p.sleeper_volume = preset.sleepers * xs.sleeper_length * width_share * xs.sleeper_width * xs.sleeper_height;
  p.bulk_volume = section * length - p.sleeper_volume;
  p.solid_volume = p.bulk_volume / (1.0 + o.void_ratio);
  p.solid_mass = p.solid_volume * o.density;
  dem::Rng rng(o.seed);
  p.stones = sample_gradation(curve, templates, p.solid_volume, rng);
  p.spheres_per_stone = o.spheres_per_stone;
  p.spheres = static_cast<double>(p.stones.stones.size()) * o.spheres_per_stone;
  double dmin = 1e300;
  for (const auto& s : p.stones.stones) dmin = std::min(dmin, s.sieve_size);
  p.smallest_sphere = o.min_sphere_fraction * dmin;
  const double g = o.youngs_modulus / (2.0 * (1.0 + o.poisson_ratio));
  p.time_step = o.dt_fraction * kPi * p.smallest_sphere * std::sqrt(o.density / g) / (0.1631 * o.poisson_ratio + 0.8766);
  p.simulated_time = o.deposition_s + o.preload_cycles / o.preload_hz + o.program_s;
  p.sphere_steps = p.spheres * p.simulated_time / p.time_step;
  return p;
}

nlohmann::json BedPlan::to_json() const {
  return {{"preset", preset.name},
          {"description", preset.description},
          {"sleepers", preset.sleepers},
          {"periodic", preset.periodic},
          {"half_width", preset.half_width},
          {"bulk_volume_m3", bulk_volume},
          {"sleeper_volume_m3", sleeper_volume},
          {"void_ratio", void_ratio},
          {"solid_volume_m3", solid_volume},
          {"solid_mass_kg", solid_mass},
          {"stones", stones.stones.size()},
          {"spheres_per_stone", spheres_per_stone},
          {"spheres", spheres},
          {"smallest_sphere_mm", 1e3 * smallest_sphere},
          {"time_step_s", time_step},
          {"simulated_s", simulated_time},
          {"sphere_steps", sphere_steps}};
}

}  // namespace bedtwin::bed
