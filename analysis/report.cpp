#include "analysis/report.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include "analysis/causes.h"
#include "analysis/plot.h"
#include "solver/common/atomic_file.h"

namespace bedtwin::analysis {
namespace fs = std::filesystem;
namespace {

struct Model {
  std::string label;
  SimResult sim;
  double shift;
  std::array<double, 3> rgb;
};

std::string num(double v, int digits = 3) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

// Display scale of a channel: kN, MPa, mm, m/s².
std::pair<double, std::string> display(const MeasuredChannel& m) {
  if (m.quantity == "force") return {1e-3, "kN"};
  if (m.quantity == "oil_pressure") return {1e-6, "MPa"};
  if (m.unit == "m") return {1e3, "mm"};
  return {1.0, m.unit};
}

// One PNG per channel; returns the Markdown that shows them.
std::string channel_plots(const std::string& dir, const Comparator& cmp, const std::vector<Model>& models) {
  fs::create_directories(fs::path(dir) / "plots");
  std::string md;
  const auto held = cmp.held_out();
  const double f0 = std::max(cmp.main_frequency(), 0.1);
  for (const auto& m : cmp.channels()) {
    const auto [scale, unit] = display(m);
    const bool slow = m.quantity == "settlement" || m.quantity == "ballast_displacement";
    // Overlay: the whole log for displacements (settlement curve), the last three held-out cycles otherwise.
    const Comparator::Window w = slow ? Comparator::Window{cmp.train().t0, held.t1} : Comparator::Window{held.t1 - 3.0 / f0, held.t1};
    std::vector<PlotPanel> panels(2);
    panels[0].title = m.name + " (" + m.quantity + ")" + (slow ? ": whole log" : ": last three held-out cycles");
    panels[0].xlabel = "program time [s]";
    panels[0].ylabel = m.name + " [" + unit + "]";
    panels[1].title = "residual (simulated − measured)";
    panels[1].xlabel = "program time [s]";
    panels[1].ylabel = "[" + unit + "]";
    bool first = true;
    for (const auto& mod : models) {
      const Aligned a = cmp.aligned(mod.sim, mod.shift, m.name, w);
      if (a.t.empty()) continue;
      if (first) {
        PlotSeries s{"measured", a.t, a.meas, kMeasuredColour, 1.0};
        for (double& v : s.y) v *= scale;
        panels[0].series.push_back(std::move(s));
        first = false;
      }
      PlotSeries s{mod.label, a.t, a.sim, mod.rgb, 1.4};
      for (double& v : s.y) v *= scale;
      panels[0].series.push_back(s);
      PlotSeries r{mod.label, a.t, {}, mod.rgb, 1.0};
      for (std::size_t i = 0; i < a.t.size(); ++i) r.y.push_back((a.sim[i] - a.meas[i]) * scale);
      panels[1].series.push_back(std::move(r));
    }
    if (panels[0].series.empty()) continue;
    if (m.spectral) {
      PlotPanel sp;
      sp.title = m.name + ": third-octave band RMS, held-out window";
      sp.xlabel = "frequency [Hz]";
      sp.ylabel = "band RMS [" + unit + "]";
      sp.logx = sp.logy = true;
      bool firstb = true;
      for (const auto& mod : models) {
        const json b = cmp.bands(mod.sim, mod.shift, m.name, held);
        if (b.is_null()) continue;
        const std::vector<double> f = b["centre_Hz"];
        if (firstb) sp.series.push_back({"measured", f, b["measured_rms"].get<std::vector<double>>(), kMeasuredColour, 1.6});
        firstb = false;
        sp.series.push_back({mod.label, f, b["simulated_rms"].get<std::vector<double>>(), mod.rgb, 1.6});
      }
      panels.insert(panels.begin(), sp);
    }
    const std::string file = "plots/" + m.name + ".png";
    write_plot_png((fs::path(dir) / file).string(), panels);
    md += "![" + m.name + "](" + file + ")\n\n";
  }
  return md;
}

std::string nrmse_table(const std::map<std::string, double>& before, const std::map<std::string, double>& after,
                        const std::map<std::string, double>& floor, bool with_after) {
  std::string t = with_after ? "| channel | held-out NRMSE, base | with the extension | change | noise floor |\n|---|---|---|---|---|\n"
                             : "| channel | NRMSE | noise floor |\n|---|---|---|\n";
  for (const auto& [ch, b] : before) {
    const double fl = floor.count(ch) ? floor.at(ch) : std::nan("");
    if (with_after) {
      const double a = after.count(ch) ? after.at(ch) : b;
      t += "| " + ch + " | " + num(b) + " | " + num(a) + " | " + num(100.0 * (a / b - 1.0), 3) + " % | " + num(fl) + " |\n";
    } else {
      t += "| " + ch + " | " + num(b) + " | " + num(fl) + " |\n";
    }
  }
  return t;
}

std::string program_line(const loading::LoadingProgram& prog) {
  std::string s;
  for (const auto& st : prog.stages) {
    s += "- " + st.type + (st.name.empty() ? "" : " \"" + st.name + "\"") + ": ";
    if (st.type == "rest") s += num(st.duration_s) + " s\n";
    else
      s += num(st.amplitude_N / 1e3, 4) + " kN (" + num(prog.pressure_for_force(st.amplitude_N), 3) + " MPa) at " + num(st.frequency_Hz) +
           " Hz, " + num(st.cycles(), 4) + " cycles\n";
  }
  return s;
}

}  // namespace

std::string write_comparison_report(const std::string& dir, const BenchLog& log, const json& program, const ModelParameters& model) {
  const auto [prog, p] = setup_for_log(log, program, model);
  const Comparator cmp(log, prog);
  SimResult sim = simulate(p, {}, prog, {cmp.sim_start(), cmp.sim_end(), 7});
  const double shift = cmp.refine_shift(sim);
  fs::create_directories(dir);
  const Comparator::Window all{cmp.train().t0, cmp.held_out().t1};
  const json c = compare_log(log, program, model);
  write_file_atomic((fs::path(dir) / "comparison.json").string(), c.dump(2) + "\n");
  std::string md = "# Comparison: " + log.name + "\n\n";
  md += "Model: the reduced bench model (docs/diagnosis.md), configuration from the log. Program:\n\n" + program_line(prog) + "\n";
  md += "Aligned on " + cmp.aligned_on() + ": program time = log time " + (shift >= 0 ? "+ " : "− ") + num(std::abs(shift), 4) + " s.\n\n";
  md += "Deterministic channels: NRMSE = RMS(sim − meas)/std(meas) over samples; acceleration: over third-octave band RMS (" +
        num(20.0) + "–" + num(500.0) + " Hz).\n\n";
  std::map<std::string, double> nr;
  for (const auto& [k, v] : c["channels"].items()) nr[k] = v["nrmse"].get<double>();
  md += nrmse_table(nr, {}, cmp.noise_floor(all), false) + "\n";
  md += channel_plots(dir, cmp, {{"model", std::move(sim), shift, kBaseColour}});
  const std::string path = (fs::path(dir) / "report.md").string();
  write_file_atomic(path, md);
  return path;
}

std::string write_diagnosis_report(const std::string& dir, const BenchLog& log, const json& program, const DiagnoseOptions& o,
                                   const Diagnosis& d) {
  const auto [prog, p] = setup_for_log(log, program, o.model);
  const Comparator cmp(log, prog, o.compare);
  const SimOptions so{cmp.sim_start(), cmp.sim_end(), o.ripple_seed};
  std::vector<Model> models;
  SimResult base = simulate(p, {}, prog, so);
  const double sb = cmp.refine_shift(base);
  models.push_back({"base model", std::move(base), sb, kBaseColour});
  if (!d.chosen.empty()) {
    SimResult ext = simulate(p, d.extensions, prog, so);
    const double se = cmp.refine_shift(ext);
    models.push_back({"extended model", std::move(ext), se, kExtendedColour});
  }
  fs::create_directories(dir);
  json j = d.to_json();
  write_file_atomic((fs::path(dir) / "diagnosis.json").string(), j.dump(2) + "\n");
  std::string md = "# Diagnosis: " + log.name + "\n\n";
  md += "**Verdict: " + d.verdict + ".** " + d.summary + "\n\n";
  md += "Program:\n\n" + program_line(prog) + "\n";
  md += "Training window: program time " + num(cmp.train().t0, 4) + "–" + num(cmp.train().t1, 4) + " s; held out: " +
        num(cmp.held_out().t0, 4) + "–" + num(cmp.held_out().t1, 4) + " s. Aligned on " + cmp.aligned_on() + ".\n\n";
  if (!d.chosen.empty()) {
    md += "## Named cause" + std::string(d.chosen.size() > 1 ? "s" : "") + "\n\n";
    for (const auto& c : d.chosen) {
      const Cause* cd = find_cause(c.name);
      md += "### " + c.name + " — " + cd->title + "\n\n";
      md += "| parameter | value | 1σ |\n|---|---|---|\n";
      for (std::size_t k = 0; k < c.values.size(); ++k)
        md += "| " + c.parameter_names[k] + (c.units[k].empty() ? "" : " [" + c.units[k] + "]") + " | " + num(c.values[k], 4) +
              (k < c.at_bound.size() && c.at_bound[k] != 0 ? (c.at_bound[k] > 0 ? " (top of its range)" : " (bottom of its range)") : "") +
              " | " + num(c.uncertainty[k], 2) + " |\n";
      if (!c.variant.empty()) md += "| " + std::string(c.name == "hanging_sleeper" ? "sleeper" : "channel") + " | " + c.variant + " | |\n";
      md += "\nSignature of this cause: " + cd->signature + ". ΔAIC against the " +
            std::string(&c == &d.chosen.front() ? "base model" : "previous cause") + ": " + num(c.delta_aic, 4) + ".\n\n";
    }
    if (!d.separating_measurement.empty()) md += "The data do not tell these apart; " + d.separating_measurement + ".\n\n";
  }
  md += "## Gain on the held-out window\n\n" + nrmse_table(d.base_held, d.final_held, d.noise_floor, true);
  md += "\nOverall held-out NRMSE: " + num(j["gain"]["heldout_nrmse_before"].get<double>()) + " → " +
        num(j["gain"]["heldout_nrmse_after"].get<double>()) + " (" + num(100.0 * j["gain"]["reduction"].get<double>(), 3) + " % lower).\n\n";
  md += "## Candidates\n\nEach fitted on the training window, scored on the held-out window; AIC = n_eff·ln G + 2p with n_eff = " +
        num(d.n_eff, 4) +
        " (G: geometric mean over channels of NRMSE² + the channel's noise level², the likelihood with one residual variance per "
        "channel; J: mean NRMSE², the overall held-out NRMSE²).\n\n| cause | parameters | held-out G | held-out J | ΔAIC |\n|---|---|---|---|---|\n";
  md += "| (base model) | | " + num(d.base_G_held, 4) + " | " + num(d.base_J_held, 4) + " | 0 |\n";
  for (const auto& c : d.ranked) {
    std::string ps;
    for (std::size_t k = 0; k < c.values.size(); ++k)
      ps += (k ? ", " : "") + c.parameter_names[k] + " " + num(c.values[k]) + " " + c.units[k] +
            (k < c.at_bound.size() && c.at_bound[k] != 0 ? (c.at_bound[k] > 0 ? " (top of its range)" : " (bottom of its range)") : "");
    if (!c.variant.empty()) ps += ", " + c.variant;
    md += "| " + c.name + " | " + ps + " | " + num(c.G_held, 4) + " | " + num(c.J_held, 4) + " | " + num(c.delta_aic, 4) + " |\n";
  }
  md += "\n## Channels\n\n" + channel_plots(dir, cmp, models);
  const std::string path = (fs::path(dir) / "report.md").string();
  write_file_atomic(path, md);
  return path;
}

}  // namespace bedtwin::analysis
