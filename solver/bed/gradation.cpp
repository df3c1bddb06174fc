#include "solver/bed/gradation.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace bedtwin::bed {

SieveCurve tbt2140_special() {
  SieveCurve c;
  c.name = "TB/T 2140-2008 special grade (band midpoints; 0 % at 22.4 mm)";
  c.sizes = {0.0224, 0.0315, 0.040, 0.050, 0.063};
  c.passing = {0.0, 0.13, 0.475, 0.845, 1.0};
  c.lower = {0.0, 0.01, 0.30, 0.70, 1.0};
  c.upper = {0.03, 0.25, 0.65, 0.99, 1.0};
  return c;
}

SieveCurve parse_sieve_curve(const nlohmann::json& j, const std::string& where) {
  auto fail = [&](const std::string& key, const std::string& why) {
    return std::invalid_argument(where + (key.empty() ? "" : "." + key) + ": " + why);
  };
  if (!j.is_object()) throw fail("", "expected {sieves_mm, passing_percent}");
  for (const auto& [k, v] : j.items())
    if (k != "name" && k != "sieves_mm" && k != "passing_percent" && k != "lower_percent" && k != "upper_percent")
      throw fail(k, "unknown key");
  auto numbers = [&](const std::string& key, bool required) {
    std::vector<double> out;
    if (!j.contains(key)) {
      if (required) throw fail(key, "required");
      return out;
    }
    if (!j[key].is_array()) throw fail(key, "expected an array of numbers");
    for (const auto& x : j[key]) {
      if (!x.is_number() || !std::isfinite(x.get<double>())) throw fail(key, "expected finite numbers");
      out.push_back(x.get<double>());
    }
    return out;
  };
  SieveCurve c;
  c.name = j.value("name", std::string("user curve"));
  const auto s = numbers("sieves_mm", true), p = numbers("passing_percent", true);
  if (s.size() < 2) throw fail("sieves_mm", "needs at least two sieves");
  if (p.size() != s.size()) throw fail("passing_percent", "needs one value per sieve (" + std::to_string(s.size()) + ")");
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (!(s[k] > 0)) throw fail("sieves_mm", "sizes must be > 0");
    if (k && !(s[k] > s[k - 1])) throw fail("sieves_mm", "sizes must increase");
    if (p[k] < 0 || p[k] > 100) throw fail("passing_percent", "values must be 0–100");
    if (k && p[k] < p[k - 1]) throw fail("passing_percent", "must not decrease");
  }
  if (p.front() != 0.0) throw fail("passing_percent", "the first sieve must pass 0 % (add a smaller sieve)");
  if (p.back() != 100.0) throw fail("passing_percent", "the last sieve must pass 100 %");
  for (std::size_t k = 0; k < s.size(); ++k) c.sizes.push_back(s[k] * 1e-3), c.passing.push_back(p[k] * 1e-2);
  for (auto [key, dst] : {std::pair{"lower_percent", &c.lower}, {"upper_percent", &c.upper}}) {
    const auto v = numbers(key, false);
    if (!v.empty() && v.size() != s.size()) throw fail(key, "needs one value per sieve");
    for (double x : v) dst->push_back(x * 1e-2);
  }
  return c;
}

double passing_at(const SieveCurve& c, double d) {
  if (d <= c.sizes.front()) return c.passing.front();
  if (d >= c.sizes.back()) return c.passing.back();
  const auto k = static_cast<std::size_t>(std::upper_bound(c.sizes.begin(), c.sizes.end(), d) - c.sizes.begin());
  const double t = std::log(d / c.sizes[k - 1]) / std::log(c.sizes[k] / c.sizes[k - 1]);
  return c.passing[k - 1] + t * (c.passing[k] - c.passing[k - 1]);
}

double size_passing(const SieveCurve& c, double fraction) {
  if (!(fraction >= 0.0 && fraction <= 1.0)) throw std::invalid_argument("size_passing: the fraction must be within [0, 1]");
  if (fraction <= c.passing.front()) return c.sizes.front();
  for (std::size_t k = 1; k < c.sizes.size(); ++k)
    if (fraction <= c.passing[k]) {
      const double t = (fraction - c.passing[k - 1]) / (c.passing[k] - c.passing[k - 1]);
      return c.sizes[k - 1] * std::pow(c.sizes[k] / c.sizes[k - 1], t);
    }
  return c.sizes.back();
}

std::vector<double> sieve_analysis(const SieveCurve& c, const std::vector<StoneDraw>& stones) {
  std::vector<double> out(c.sizes.size(), 0.0);
  double total = 0.0;
  for (const auto& s : stones) {
    total += s.volume;
    for (std::size_t k = 0; k < c.sizes.size(); ++k)
      if (s.sieve_size <= c.sizes[k] * (1.0 + 1e-12)) out[k] += s.volume;
  }
  if (total > 0)
    for (auto& x : out) x /= total;
  return out;
}

GradationSample sample_gradation(const SieveCurve& c, const std::vector<TemplateSize>& templates,
                                 double total_volume, dem::Rng& rng) {
  if (templates.empty()) throw std::invalid_argument("gradation: no stone templates");
  if (!(total_volume > 0)) throw std::invalid_argument("gradation: total volume must be > 0");
  for (const auto& t : templates)
    if (!(t.volume > 0 && t.sieve_size > 0)) throw std::invalid_argument("gradation: template without volume or sieve size");
  GradationSample out;
  const int nt = static_cast<int>(templates.size());
  for (std::size_t k = 1; k < c.sizes.size(); ++k) {
    const double target = total_volume * (c.passing[k] - c.passing[k - 1]);
    const double a = c.sizes[k - 1], b = c.sizes[k];
    double acc = 0.0;
    while (true) {
      // Mass uniform in log d within the interval → number density ∝ d⁻⁴: invert its CDF.
      const double u = rng.uniform();
      const double d = std::pow(std::pow(a, -3.0) - u * (std::pow(a, -3.0) - std::pow(b, -3.0)), -1.0 / 3.0);
      const int t = std::min(nt - 1, static_cast<int>(rng.uniform() * nt));
      const double s = d / templates[t].sieve_size;
      const double v = templates[t].volume * s * s * s;
      if (acc + 0.5 * v > target) break;
      out.stones.push_back({t, s, d, v});
      acc += v;
    }
  }
  std::stable_sort(out.stones.begin(), out.stones.end(), [](const StoneDraw& x, const StoneDraw& y) { return x.volume > y.volume; });
  for (const auto& s : out.stones) out.total_volume += s.volume;
  out.achieved = sieve_analysis(c, out.stones);
  for (std::size_t k = 0; k < c.sizes.size(); ++k) {
    out.max_deviation = std::max(out.max_deviation, std::abs(out.achieved[k] - c.passing[k]));
    if (!c.lower.empty() && (out.achieved[k] < c.lower[k] - 1e-12 || out.achieved[k] > c.upper[k] + 1e-12)) out.within_band = false;
  }
  return out;
}

nlohmann::json to_json(const SieveCurve& c, const GradationSample& s) {
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t k = 0; k < c.sizes.size(); ++k) {
    nlohmann::json r{{"sieve_mm", c.sizes[k] * 1e3}, {"target_percent", 100 * c.passing[k]}, {"achieved_percent", 100 * s.achieved[k]}};
    if (!c.lower.empty()) r["band_percent"] = {100 * c.lower[k], 100 * c.upper[k]};
    rows.push_back(r);
  }
  return {{"curve", c.name}, {"stones", s.stones.size()}, {"solid_volume_m3", s.total_volume},
          {"max_deviation_percent", 100 * s.max_deviation}, {"within_band", s.within_band}, {"sieves", rows}};
}

}  // namespace bedtwin::bed
