#pragma once
// Gradation: a target sieve curve (cumulative mass passing square sieves) and stone sizes
// drawn so the generated set has that curve.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/dem/generate.h"

namespace bedtwin::bed {

struct SieveCurve {
  std::string name;
  std::vector<double> sizes;    // sieve apertures, ascending (m)
  std::vector<double> passing;  // cumulative mass fraction passing, non-decreasing, last = 1
  std::vector<double> lower, upper;  // the standard's band (empty when none)
};

// TB/T 2140-2008 special grade [literature]: sieves 22.4/31.5/40/50/63 mm, band 0–3 / 1–25 /
// 30–65 / 70–99 / 100 % passing. Default target: the band midpoints, except 0 % at 22.4 mm
// (inside the 0–3 % band) since the study's stones span 22.4–64 mm.
SieveCurve tbt2140_special();

// {"sieves_mm": [...], "passing_percent": [...]} (and optional "lower_percent", "upper_percent");
// the first sieve must pass 0 %, the last 100 %. Errors name the field under `where`.
SieveCurve parse_sieve_curve(const nlohmann::json& j, const std::string& where);

// Fraction passing at size d: linear in log d between sieves (how sieve curves are drawn).
double passing_at(const SieveCurve& c, double d);

// Its inverse: the size that `fraction` of the mass passes (0.5: the median size d50), on the
// same log-linear curve; the smallest such size where the curve is flat.
double size_passing(const SieveCurve& c, double fraction);

struct TemplateSize {
  double volume = 0;      // m³ at the template's own scale
  double sieve_size = 0;  // m at the template's own scale
};

struct StoneDraw {
  int template_index = 0;
  double scale = 1.0;    // multiply the template's lengths by this
  double sieve_size = 0; // m
  double volume = 0;     // m³
};

struct GradationSample {
  std::vector<StoneDraw> stones;  // largest first (dense packing order)
  std::vector<double> achieved;   // mass fraction passing at each sieve of the curve
  double max_deviation = 0;       // largest |achieved − target| over the sieves (fraction)
  bool within_band = true;        // achieved inside the standard's band at every sieve
  double total_volume = 0;        // m³ of stone
};

// Draws stones until each sieve interval holds its mass share of `total_volume` (m³ of solid):
// within an interval, sizes follow the log-linear curve (number density ∝ d⁻⁴), templates are
// drawn uniformly. Deterministic for the generator's state.
GradationSample sample_gradation(const SieveCurve& c, const std::vector<TemplateSize>& templates,
                                 double total_volume, dem::Rng& rng);

// Achieved curve of any set of stones, by mass, at the sieves of `c`.
std::vector<double> sieve_analysis(const SieveCurve& c, const std::vector<StoneDraw>& stones);

nlohmann::json to_json(const SieveCurve& c, const GradationSample& s);

}  // namespace bedtwin::bed
