#include "solver/program/bed_figures.h"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "analysis/plot.h"

namespace bedtwin::program {

// The bed cut across the track through the middle sleeper's centre: each sphere the plane cuts
// drawn as its section (radius √(r² − d²)), coloured by stone; the sleeper, the profile and the
// control volume drawn over it.
void write_section_png(const bed::Bed& bed, const std::string& path) {
  const auto& sys = *bed.sys;
  const auto& xs = bed.options.section;
  const double xc = bed.sleepers.empty() ? 0.5 * xs.spacing : bed.sleepers[bed.sleepers.size() / 2].x_centre;
  analysis::PlotPanel p;
  p.title = "bed " + bed.preset.name + ": section through the middle sleeper (x = " + fmt::format("{:.3f}", xc) + " m), " +
            std::to_string(sys.body_count()) + " stones";
  p.xlabel = "y across the track (m)";
  p.ylabel = "z above the base (m)";
  p.equal_aspect = true;
  for (int s = 0; s < sys.sphere_count(); ++s) {
    const auto x = sys.sphere_position(s);
    double d = x.x() - xc;
    if (sys.periodic(0)) d -= sys.period_length(0) * std::nearbyint(d / sys.period_length(0));
    const double r = sys.sphere_radius(s);
    if (std::abs(d) >= r) continue;
    // A stone's colour from its number: greys and earth tones, so neighbours differ.
    const auto h = static_cast<std::uint32_t>(sys.body_id(sys.sphere_body(s))) * 2654435761u;
    const double t = static_cast<double>(h >> 8 & 0xff) / 255.0, u = static_cast<double>(h >> 16 & 0xff) / 255.0;
    p.discs.push_back({x.y(), x.z(), std::sqrt(r * r - d * d), {0.45 + 0.35 * t, 0.42 + 0.3 * t * u, 0.36 + 0.25 * u}});
  }
  analysis::PlotSeries surf{"profile", {}, {}, {0.1, 0.1, 0.1}, 1.2, true};
  const double B = xs.base_half_width();
  for (int k = 0; k <= 400; ++k) {
    const double y = (bed.preset.half_width ? 0.0 : -B) + (bed.preset.half_width ? 1.0 : 2.0) * B * k / 400.0;
    surf.x.push_back(y);
    surf.y.push_back(xs.surface(y));
  }
  p.series.push_back(surf);
  if (!bed.sleepers.empty()) {
    double zb = 1e300;
    for (const auto& v : sys.mesh(bed.sleepers[bed.sleepers.size() / 2].mesh).vertices) zb = std::min(zb, v.z());
    const double y0 = bed.preset.half_width ? 0.0 : -0.5 * xs.sleeper_length, y1 = 0.5 * xs.sleeper_length;
    p.series.push_back({"sleeper", {y0, y1, y1, y0, y0}, {zb, zb, zb + xs.sleeper_height, zb + xs.sleeper_height, zb}, {0.0, 0.3, 0.7}, 2.0, false});
  }
  const auto& cv = bed.control_volume;
  p.series.push_back({"control volume", {cv.lo.y(), cv.hi.y(), cv.hi.y(), cv.lo.y(), cv.lo.y()},
                      {cv.lo.z(), cv.lo.z(), cv.hi.z(), cv.hi.z(), cv.lo.z()}, {0.8, 0.1, 0.1}, 1.5, true});
  const double span = (bed.preset.half_width ? 1.0 : 2.0) * B;
  const int width = 1400;
  analysis::write_plot_png(path, {p}, width, static_cast<int>(std::clamp(width * (xs.shoulder_top() * 1.15) / span + 90, 260.0, 1000.0)));
}

// Load and reaction, settlement, and the monitoring points' acceleration against time.
void write_run_png(const probes::BedRun& run, const std::string& path) {
  auto col = [&](const std::string& name) {
    std::vector<double> v;
    std::size_t c = 0;
    while (c < run.columns.size() && run.columns[c].first != name) ++c;
    if (c == run.columns.size()) return v;
    for (const auto& r : run.rows) v.push_back(r[c]);
    return v;
  };
  const auto t = col("time");
  const std::array<std::array<double, 3>, 5> palette{{{0.85, 0.33, 0.10}, {0.0, 0.45, 0.74}, {0.47, 0.67, 0.19}, {0.49, 0.18, 0.56}, {0.3, 0.3, 0.3}}};
  analysis::PlotPanel load{"actuator force and ballast reaction", "time (s)", "kN", false, false, false, {}, {}};
  analysis::PlotPanel settle{"sleeper settlement (positive down)", "time (s)", "mm", false, false, false, {}, {}};
  analysis::PlotPanel acc{"ballast acceleration at the monitoring points", "time (s)", "m/s²", false, false, false, {}, {}};
  std::size_t k = 0;
  for (const auto& x : run.summary["sleepers"]) {
    const std::string n = std::to_string(x["sleeper"].get<int>());
    const auto c = palette[k++ % palette.size()];
    if (n == "3" || n == "4" || n == "5") {
      // What the model carries of the actuator's force (half of it on a half-width bed).
      auto f = col("F" + n);
      const double share = run.summary.value("force_share", 1.0);
      for (double& v : f) v *= share;
      load.series.push_back({share < 1 ? "F" + n + " × " + fmt::format("{:g}", share) + " (the model's share)" : "F" + n, t, f, c, 1.0, true});
    }
    load.series.push_back({"sleeper " + n + " reaction", t, col("sleeper" + n + "_reaction"), c, 1.4, false});
    settle.series.push_back({"sleeper " + n, t, col("sleeper" + n + "_settlement"), c, 1.4, false});
  }
  k = 0;
  for (const auto& x : run.summary["points"]) {
    const std::string n = x["point"].get<std::string>();
    acc.series.push_back({"point " + n, t, col("point" + n + "_acceleration"), palette[k++ % palette.size()], 1.0, false});
  }
  analysis::write_plot_png(path, {load, settle, acc});
}

}  // namespace bedtwin::program
