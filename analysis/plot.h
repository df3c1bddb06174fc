#pragma once
// Line plots as PNG (cairo) for reports: one or more panels stacked vertically, each with axes,
// ticks, labels and a legend.
#include <array>
#include <string>
#include <vector>

namespace bedtwin::analysis {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::array<double, 3> rgb{0.1, 0.1, 0.1};
  double width = 1.2;
  bool dashed = false;
  double marker = 0.0;  // > 0: a filled circle of this radius (px) at each point, no line
};

// A filled circle in data coordinates (a sphere's section, a particle).
struct PlotDisc {
  double x = 0, y = 0, r = 0;
  std::array<double, 3> rgb{0.5, 0.5, 0.5};
};

struct PlotPanel {
  std::string title, xlabel, ylabel;
  bool logx = false, logy = false;
  bool equal_aspect = false;  // one unit is as long on both axes (drawings, sections)
  std::vector<PlotDisc> discs;  // drawn under the series
  std::vector<PlotSeries> series;
};

// Writes the panels (width × panel_height each) to a PNG; throws std::runtime_error on failure.
void write_plot_png(const std::string& path, const std::vector<PlotPanel>& panels, int width = 960, int panel_height = 320);

// Colours used across reports.
inline constexpr std::array<double, 3> kMeasuredColour{0.10, 0.10, 0.10};
inline constexpr std::array<double, 3> kBaseColour{0.85, 0.33, 0.10};
inline constexpr std::array<double, 3> kExtendedColour{0.00, 0.45, 0.74};

}  // namespace bedtwin::analysis
