#include "analysis/plot.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace bedtwin::analysis {
namespace {

// At most ~2·buckets points per series: min and max of each bucket, in order.
void decimate(const PlotSeries& s, std::vector<double>& x, std::vector<double>& y, std::size_t buckets = 1500) {
  const std::size_t n = std::min(s.x.size(), s.y.size());
  if (n <= 2 * buckets) {
    x.assign(s.x.begin(), s.x.begin() + static_cast<long>(n)), y.assign(s.y.begin(), s.y.begin() + static_cast<long>(n));
    return;
  }
  for (std::size_t b = 0; b < buckets; ++b) {
    const std::size_t i0 = b * n / buckets, i1 = (b + 1) * n / buckets;
    std::size_t lo = i0, hi = i0;
    for (std::size_t i = i0; i < i1; ++i) {
      if (s.y[i] < s.y[lo]) lo = i;
      if (s.y[i] > s.y[hi]) hi = i;
    }
    for (std::size_t i : {std::min(lo, hi), std::max(lo, hi)}) x.push_back(s.x[i]), y.push_back(s.y[i]);
  }
}

double nice_step(double span, int target) {
  const double raw = span / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * mag >= raw) return m * mag;
  return 10.0 * mag;
}

std::string label_of(double v, double step) {
  char buf[32];
  if (std::abs(v) < step * 1e-6) v = 0.0;
  const double a = std::abs(v);
  if (a != 0.0 && (a >= 1e5 || a < 1e-3)) std::snprintf(buf, sizeof buf, "%.2g", v);
  else {
    const int decimals = std::clamp(static_cast<int>(std::ceil(-std::log10(step))), 0, 6);
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

void draw_panel(cairo_t* cr, const PlotPanel& p, double ox, double oy, double w, double h) {
  const double left = 78, right = 16, top = 28, bottom = 44;
  const double px = ox + left, py = oy + top, pw = w - left - right, ph = h - top - bottom;
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  auto tx = [&](double v) { return p.logx ? std::log10(std::max(v, 1e-300)) : v; };
  auto ty = [&](double v) { return p.logy ? std::log10(std::max(v, 1e-300)) : v; };
  for (const auto& s : p.series)
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || (p.logx && s.x[i] <= 0) || (p.logy && s.y[i] <= 0)) continue;
      x0 = std::min(x0, tx(s.x[i])), x1 = std::max(x1, tx(s.x[i])), y0 = std::min(y0, ty(s.y[i])), y1 = std::max(y1, ty(s.y[i]));
    }
  for (const auto& d : p.discs)
    if (!p.logx && !p.logy && std::isfinite(d.x) && std::isfinite(d.y) && d.r >= 0)
      x0 = std::min(x0, d.x - d.r), x1 = std::max(x1, d.x + d.r), y0 = std::min(y0, d.y - d.r), y1 = std::max(y1, d.y + d.r);
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + (y0 == 0 ? 1.0 : std::abs(y0) * 0.1);
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad, y1 += pad;
  if (p.equal_aspect && !p.logx && !p.logy) {
    // Widen the range that is short for its side of the plot area.
    const double sx = (x1 - x0) / pw, sy = (y1 - y0) / ph;
    if (sx > sy) {
      const double c = 0.5 * (y0 + y1), half = 0.5 * sx * ph;
      y0 = c - half, y1 = c + half;
    } else {
      const double c = 0.5 * (x0 + x1), half = 0.5 * sy * pw;
      x0 = c - half, x1 = c + half;
    }
  }
  auto X = [&](double v) { return px + (tx(v) - x0) / (x1 - x0) * pw; };
  auto Y = [&](double v) { return py + ph - (ty(v) - y0) / (y1 - y0) * ph; };

  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_rectangle(cr, ox, oy, w, h);
  cairo_fill(cr);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, 11);
  // Grid and ticks.
  auto ticks = [&](double a, double b, bool log) {
    std::vector<double> t;
    if (log) {
      for (double e = std::floor(a); e <= std::ceil(b); e += 1.0)
        for (double m : {1.0, 2.0, 5.0}) {
          const double v = std::log10(m) + e;
          if (v >= a && v <= b) t.push_back(v);
        }
    } else {
      const double st = nice_step(b - a, 6);
      for (double v = std::ceil(a / st) * st; v <= b + 1e-12 * st; v += st) t.push_back(v);
    }
    return t;
  };
  cairo_set_line_width(cr, 0.6);
  const auto xt = ticks(x0, x1, p.logx), yt = ticks(y0, y1, p.logy);
  const double xst = p.logx ? 1.0 : nice_step(x1 - x0, 6), yst = p.logy ? 1.0 : nice_step(y1 - y0, 6);
  for (double v : xt) {
    const double xx = px + (v - x0) / (x1 - x0) * pw;
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, xx, py), cairo_line_to(cr, xx, py + ph), cairo_stroke(cr);
    const std::string s = label_of(p.logx ? std::pow(10.0, v) : v, p.logx ? std::pow(10.0, v) : xst);
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_move_to(cr, xx - e.width / 2, py + ph + 15), cairo_show_text(cr, s.c_str());
  }
  for (double v : yt) {
    const double yy = py + ph - (v - y0) / (y1 - y0) * ph;
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, px, yy), cairo_line_to(cr, px + pw, yy), cairo_stroke(cr);
    const std::string s = label_of(p.logy ? std::pow(10.0, v) : v, p.logy ? std::pow(10.0, v) : yst);
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_move_to(cr, px - e.width - 6, yy + 4), cairo_show_text(cr, s.c_str());
  }
  cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
  cairo_set_line_width(cr, 1.0);
  cairo_rectangle(cr, px, py, pw, ph);
  cairo_stroke(cr);
  // Labels.
  cairo_set_font_size(cr, 13);
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_move_to(cr, px, oy + 18), cairo_show_text(cr, p.title.c_str());
  cairo_set_font_size(cr, 11);
  {
    cairo_text_extents_t e;
    cairo_text_extents(cr, p.xlabel.c_str(), &e);
    cairo_move_to(cr, px + pw / 2 - e.width / 2, py + ph + 34), cairo_show_text(cr, p.xlabel.c_str());
    cairo_text_extents(cr, p.ylabel.c_str(), &e);
    cairo_save(cr);
    cairo_move_to(cr, ox + 16, py + ph / 2 + e.width / 2);
    cairo_rotate(cr, -M_PI / 2);
    cairo_show_text(cr, p.ylabel.c_str());
    cairo_restore(cr);
  }
  // Discs, then series, clipped to the plot area.
  cairo_save(cr);
  cairo_rectangle(cr, px, py, pw, ph);
  cairo_clip(cr);
  for (const auto& d : p.discs) {
    if (p.logx || p.logy || !(d.r > 0)) continue;
    cairo_set_source_rgb(cr, d.rgb[0], d.rgb[1], d.rgb[2]);
    cairo_arc(cr, X(d.x), Y(d.y), d.r / (x1 - x0) * pw, 0, 2 * M_PI);
    cairo_fill(cr);
  }
  for (const auto& s : p.series) {
    std::vector<double> x, y;
    decimate(s, x, y);
    cairo_set_source_rgb(cr, s.rgb[0], s.rgb[1], s.rgb[2]);
    cairo_set_line_width(cr, s.width);
    const double dash[] = {6.0, 4.0};
    cairo_set_dash(cr, dash, s.dashed ? 2 : 0, 0);
    if (s.marker > 0.0) {
      for (std::size_t i = 0; i < x.size(); ++i) {
        if (!std::isfinite(y[i]) || (p.logy && y[i] <= 0) || (p.logx && x[i] <= 0)) continue;
        cairo_new_sub_path(cr);
        cairo_arc(cr, X(x[i]), Y(y[i]), s.marker, 0, 2 * M_PI);
      }
      cairo_fill(cr);
      continue;
    }
    bool pen = false;
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (!std::isfinite(y[i]) || (p.logy && y[i] <= 0) || (p.logx && x[i] <= 0)) {
        pen = false;
        continue;
      }
      if (!pen) cairo_move_to(cr, X(x[i]), Y(y[i]));
      else cairo_line_to(cr, X(x[i]), Y(y[i]));
      pen = true;
    }
    cairo_stroke(cr);
  }
  cairo_set_dash(cr, nullptr, 0, 0);
  cairo_restore(cr);
  // Legend, top right.
  double ly = py + 14;
  for (const auto& s : p.series) {
    if (s.label.empty()) continue;
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.label.c_str(), &e);
    const double lx = px + pw - e.width - 40;
    cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
    cairo_rectangle(cr, lx - 4, ly - 11, e.width + 40, 15);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, s.rgb[0], s.rgb[1], s.rgb[2]);
    cairo_set_line_width(cr, 2.0);
    const double dash[] = {6.0, 4.0};
    cairo_set_dash(cr, dash, s.dashed ? 2 : 0, 0);
    if (s.marker > 0.0) {
      cairo_new_sub_path(cr);
      cairo_arc(cr, lx + 12, ly - 4, s.marker, 0, 2 * M_PI);
      cairo_fill(cr);
    } else {
      cairo_move_to(cr, lx, ly - 4), cairo_line_to(cr, lx + 24, ly - 4), cairo_stroke(cr);
    }
    cairo_set_dash(cr, nullptr, 0, 0);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, lx + 30, ly), cairo_show_text(cr, s.label.c_str());
    ly += 16;
  }
}

}  // namespace

void write_plot_png(const std::string& path, const std::vector<PlotPanel>& panels, int width, int panel_height) {
  if (panels.empty()) throw std::runtime_error("plot: no panels");
  const int height = panel_height * static_cast<int>(panels.size());
  cairo_surface_t* surf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  cairo_t* cr = cairo_create(surf);
  for (std::size_t i = 0; i < panels.size(); ++i)
    draw_panel(cr, panels[i], 0, static_cast<double>(i) * panel_height, width, panel_height);
  cairo_destroy(cr);
  const cairo_status_t st = cairo_surface_write_to_png(surf, path.c_str());
  cairo_surface_destroy(surf);
  if (st != CAIRO_STATUS_SUCCESS) throw std::runtime_error("plot: cannot write " + path + ": " + cairo_status_to_string(st));
}

}  // namespace bedtwin::analysis
