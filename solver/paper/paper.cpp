#include "solver/paper/paper.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "analysis/plot.h"
#include "analysis/signal.h"
#include "solver/bed/builder.h"
#include "solver/common/atomic_file.h"
#include "solver/coupling/scene.h"
#include "solver/dem/system.h"
#include "solver/loading/loading.h"
#include "solver/probes/probes.h"

namespace bedtwin::paper {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// [paper] The study's figures (../shared/reference/paper.md, "Reported results").
struct StudyCase {
  double pressure;
  double settlement_s4_mm;                 // sleeper 4 without USP (NaN: not reported)
  double usp_reduction_lo, usp_reduction_hi;  // % over sleepers 3–5
  double contacts_max_change, contacts_mean_change;  // % with USP, sleeper 4
};
const StudyCase kStudy[] = {{15.0, NAN, 6.3, 27.2, 1.64, 2.1}, {20.0, 4.55, 15.4, 28.0, 1.94, 2.32}, {25.0, 8.13, 15.6, 27.5, 9.42, 13.97}};

const StudyCase* study_case(double p) {
  for (const auto& s : kStudy)
    if (std::abs(s.pressure - p) < 1e-9) return &s;
  return nullptr;
}

std::string case_name(double p, bool usp) {
  char b[64];
  std::snprintf(b, sizeof b, "%gMPa-%s", p, usp ? "usp" : "none");
  return b;
}

std::string f(double v, int digits = 3) {
  if (!std::isfinite(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::string pct(double v) {
  if (!std::isfinite(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, "%+.1f %%", v);
  return b;
}

// Columns of a case's series.csv by header name.
std::map<std::string, std::vector<double>> read_series(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("paper: cannot read '" + file.string() + "'");
  std::string line, cell;
  std::getline(in, line);
  std::vector<std::string> names;
  std::istringstream hs(line);
  while (std::getline(hs, cell, ',')) names.push_back(cell);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::istringstream is(line);
    for (std::size_t k = 0; k < names.size() && std::getline(is, cell, ','); ++k) cols[names[k]].push_back(std::stod(cell));
  }
  return cols;
}

// The peak |a| of a uniformly sampled series from `after` on, low-passed first (zero phase) at
// fc; NaN for a series too short to filter.
double lowpass_peak(const std::vector<double>& t, std::vector<double> a, double after, double fc) {
  if (t.size() < 8 || t.size() != a.size() || !(t.back() > t.front())) return NAN;
  analysis::zero_phase_lowpass(a, static_cast<double>(t.size() - 1) / (t.back() - t.front()), fc);
  double peak = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= after) peak = std::max(peak, std::abs(a[i]));
  return peak;
}

// A figure for JSON: null where it is not a number.
json figure(double v) { return std::isfinite(v) ? json(v) : json(); }

// Least-squares slope of log y on log x (the exponent n of y ∝ x^n); NaN unless every y > 0.
double log_slope(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() < 2) return NAN;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > 0 && y[i] > 0)) return NAN;
    const double a = std::log(x[i]), b = std::log(y[i]);
    sx += a;
    sy += b;
    sxx += a * a;
    sxy += a * b;
  }
  const double n = static_cast<double>(x.size());
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace

double load_scale(const json& bed_options) {
  const bed::BedBuildOptions o = bed::bed_build_options_from_json(bed_options, "bed options");
  const bed::CrossSection study;
  const double area = o.section.sleeper_length * o.section.sleeper_width / (study.sleeper_length * study.sleeper_width);
  return area * std::min(1.0, o.ballast.youngs_modulus / 5e8);
}

std::array<int, 2> case_mesh(const PaperOptions& o, const json& bed_options) {
  const bed::BedBuildOptions bo = bed::bed_build_options_from_json(bed_options, "bed options");
  // The sleeper's mesh: along its whole length at least mesh_along elements and no longer than
  // 0.1625 m (16 on the study's 2.6 m sleeper: a node within 0.1 m of each rail seat), an even
  // number (a half-width bed cuts it at the centre); two across at least, two high. The base's
  // elements are also no larger than element_d50 × the bed's median stone size, so that the pad
  // under it meets each stone with nodes of its own (on the mini bed the pad's effect on the
  // contact count changed sign between 8 × 2 and 16 × 4 elements: docs/paper.md).
  const double h = o.element_d50 > 0 ? o.element_d50 * bed::size_passing(bo.curve, 0.5) : 0.0;
  auto count = [h](double length, int least) {
    return h > 0 ? std::max(least, static_cast<int>(std::ceil(length / h - 1e-9))) : least;
  };
  const int along = count(bo.section.sleeper_length, std::max(o.mesh_along, 2 * static_cast<int>(std::ceil(bo.section.sleeper_length / 0.325 - 1e-9))));
  const int across = count(bo.section.sleeper_width, 2);
  if (along + along % 2 > 400 || across > 400)
    throw std::invalid_argument("paper: element_d50 " + f(o.element_d50) + " asks for " + std::to_string(along + along % 2) + " × " +
                                std::to_string(across) + " elements under the sleeper (at most 400 each way): a larger element_d50");
  return {along + along % 2, across};
}

json case_scene(const PaperOptions& o, const json& bed_options, double pressure_MPa, bool usp) {
  const double s = load_scale(bed_options);
  const loading::Calibration cal;
  const double A0 = s * cal.force_for_pressure(pressure_MPa, "pressures");
  const bed::BedBuildOptions bo = bed::bed_build_options_from_json(bed_options, "bed options");
  const auto [along, across] = case_mesh(o, bed_options);
  json sleeper{{"mesh", {along, across, 2}}, {"damping", {{"rayleigh_alpha", 20.0}, {"rayleigh_beta", 1e-5}}}, {"guided", true},
               {"pad", {{"model", usp ? o.pad_model : std::string("none")}, {"stiffness", s * o.pad_stiffness}, {"thickness", o.pad_thickness}}}};
  return json{{"name", "paper case " + case_name(pressure_MPa, usp)},
              {"description", "The study's case at " + f(pressure_MPa) + " MPa " + (usp ? "with" : "without") +
                                  " the under-sleeper pad: F4 per Eq. 11 at " + f(o.frequency_Hz) + " Hz for " + f(o.cycles) +
                                  " cycles, A0 = the calibration table's axle weight × " + f(s, 4) + " (docs/paper.md)"},
              {"bed", {{"saved", fs::absolute(o.bed_dir).string()}}},
              {"sleeper", sleeper},
              {"loading", {{"stages", {{{"type", "cyclic"}, {"name", "main"}, {"amplitude_kN", 1e-3 * A0}, {"frequency_Hz", o.frequency_Hz},
                                        {"cycles", o.cycles}, {"actuators", {"F4"}}}}}}},
              {"load", {{"plate_half_length", std::min(0.1, 0.15 * bo.section.sleeper_length)}}},
              {"coupling", {{"substeps", o.substeps}, {"integrator", "newmark"}}},
              {"output", {{"vtu", false}}}};
}

namespace {

// bed.json of a saved bed and the hash of its text; the error names the folder.
std::pair<json, std::string> read_bed_meta(const std::string& dir) {
  try {
    const std::string text = read_file((fs::path(dir) / "bed.json").string());
    return {json::parse(text), probes::fnv1a_hex(text)};
  } catch (const std::exception& e) {
    throw std::invalid_argument("paper: '" + dir + "' is not a saved bed: " + e.what());
  }
}

}  // namespace

std::string element_d50_refusal(const PaperOptions& o, const json& bed_options) {
  const bed::BedBuildOptions bo = bed::bed_build_options_from_json(bed_options, "bed options");
  std::array<int, 2> mesh{};
  try {
    mesh = case_mesh(o, bed_options);
  } catch (const std::invalid_argument& e) {  // too many elements: that is the reason then
    const std::string w = e.what();
    return w.rfind("paper: ", 0) == 0 ? w.substr(7) : w;
  }
  if (o.pad_model != "springs") return {};
  const auto [along, across] = mesh;
  const double d50 = bed::size_passing(bo.curve, 0.5);
  const double a = bo.section.sleeper_length / along, b = bo.section.sleeper_width / across;
  if (!(std::sqrt(a * b) < coupling::kSprungPadLeastElementD50 * d50)) return {};
  std::ostringstream os;
  os.precision(3);
  os << "element_d50 " << o.element_d50 << " meshes the sleeper's base in " << along << " × " << across << " elements of " << 1e3 * a
     << " × " << 1e3 * b << " mm, smaller than " << coupling::kSprungPadLeastElementD50 << " of the bed's median stone size ("
     << 1e3 * d50 << " mm; by the geometric mean of length and width), where the sprung pad was measured to chatter against single "
        "stones (docs/paper.md \"The pad's mesh\"): a larger element_d50 (0: the sleeper's own mesh rule)";
  return os.str();
}

void check_replicas(const std::string& bed_dir, const std::vector<std::string>& replicas) {
  // Each the same build as the first bed but for the seed.
  std::vector<std::string> dirs{bed_dir};
  dirs.insert(dirs.end(), replicas.begin(), replicas.end());
  std::vector<std::pair<json, std::string>> metas;
  for (const auto& d : dirs) metas.push_back(read_bed_meta(d));
  auto without_seed = [](json options) {
    options.erase("seed");
    return options;
  };
  // What was done to a bed after it was built (further compaction, a stiffer modulus) and its
  // step must match too.
  // A stiffening's settings, not what it measured on that packing (its rise, energy, void
  // ratios, wall time differ from bed to bed).
  auto history = [](const json& meta) {
    const json& r = meta.at("report");
    json stiffening = json::array();
    for (const json& st : r.value("stiffening", json::array())) {
      json settings;
      for (const char* k : {"from_Pa", "to_Pa", "ramp_s", "settle_s", "stages", "time_step_s"})
        settings[k] = st.value(k, json());
      stiffening.push_back(settings);
    }
    return json{{"preload_cycles", r.value("preload_cycles", json())}, {"stiffening", stiffening},
                {"time_step_s", r.value("time_step_s", json())}};
  };
  for (std::size_t k = 1; k < metas.size(); ++k) {
    const json& b = metas[k].first.at("options");
    if (without_seed(metas[0].first.at("options")) != without_seed(b) || history(metas[0].first) != history(metas[k].first))
      throw std::invalid_argument("paper: replica '" + dirs[k] + "' was not built with the options of '" + bed_dir +
                                  "', or was compacted or stiffened otherwise since (only the seed may differ: it would not be "
                                  "another packing of the same bed)");
    for (std::size_t i = 0; i < k; ++i)
      if (metas[i].second == metas[k].second || metas[i].first.at("options").value("seed", json()) == b.value("seed", json()))
        throw std::invalid_argument("paper: replica '" + dirs[k] + "' is the same packing as '" + dirs[i] + "' (the same seed)");
  }
}

json run_paper(const PaperOptions& o) {
  if (o.pressures_MPa.empty()) throw std::invalid_argument("paper: no pressures");
  for (double p : o.pressures_MPa)
    if (!(std::isfinite(p) && p > 0)) throw std::invalid_argument("paper: pressures must be positive");
  if (!(o.frequency_Hz > 0 && o.frequency_Hz <= 30)) throw std::invalid_argument("paper: frequency must be in (0, 30] Hz");
  if (!(o.cycles > 0 && o.cycles <= 1000)) throw std::invalid_argument("paper: cycles must be in (0, 1000]");
  if (!(o.sample_hz > 0)) throw std::invalid_argument("paper: sample_hz must be positive");
  if (o.pad_model != "springs" && o.pad_model != "hex8") throw std::invalid_argument("paper: pad model '" + o.pad_model + "' (accepted: springs, hex8)");
  for (std::size_t i = 0; i < o.pressures_MPa.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (o.pressures_MPa[i] == o.pressures_MPa[j]) throw std::invalid_argument("paper: the pressure " + f(o.pressures_MPa[i]) + " MPa is listed twice");
  check_replicas(o.bed_dir, o.replicas);
  // The beds: the first, then its other packings.
  std::vector<std::string> dirs{o.bed_dir};
  dirs.insert(dirs.end(), o.replicas.begin(), o.replicas.end());
  std::vector<std::pair<json, std::string>> metas;
  for (const auto& d : dirs) metas.push_back(read_bed_meta(d));
  // The replicas have the first bed's options: one mesh for all.
  if (const std::string why = element_d50_refusal(o, metas[0].first.at("options")); !why.empty())
    throw std::invalid_argument("paper: " + why);
  json cases = json::array();
  const int count = static_cast<int>(2 * o.pressures_MPa.size() * dirs.size());
  int index = 0;
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    PaperOptions ok = o;
    ok.bed_dir = dirs[k];
    const json& opts = metas[k].first.at("options");
    const std::string& bed_hash = metas[k].second;
    const double dem_dt = metas[k].first.at("report").at("time_step_s");
    const fs::path base = k == 0 ? fs::path(o.out_dir) : fs::path(o.out_dir) / "replicas" / std::to_string(k);
    for (double p : o.pressures_MPa)
      for (bool usp : {false, true}) {
        ++index;
        const std::string name = case_name(p, usp);
        const std::string label = k == 0 ? name : name + " (replica " + std::to_string(k) + ")";
        const fs::path dir = base / "cases" / name;
        json scene = case_scene(ok, opts, p, usp);
        // Samples at sample_hz.
        scene["output"]["every"] = std::max<std::int64_t>(1, std::llround(1.0 / (o.sample_hz * dem_dt * o.substeps)));
        const std::string text = scene.dump(2) + "\n";
        const fs::path scene_file = dir / "scene.json", summary_file = dir / "output" / "summary.json";
        // A finished case is kept when its scene and its bed (bed.json's hash) are the same.
        const bool same_scene = fs::exists(scene_file) && read_file(scene_file.string()) == text;
        bool done = !o.fresh && same_scene && fs::exists(summary_file);
        if (done) {
          const json old = json::parse(read_file(summary_file.string()));
          done = old.contains("saved_bed") && old["saved_bed"].is_object() && old["saved_bed"].value("bed_json_hash", "") == bed_hash;
        }
        json entry{{"name", name}, {"pressure_MPa", p}, {"usp", usp}, {"dir", dir.string()}, {"replica", k}, {"bed_dir", dirs[k]}};
        if (!done) {
          coupling::CoupledRunOptions co;
          co.out_dir = (dir / "output").string();
          co.resume_dir = (dir / "resume").string();
          co.threads = o.threads;
          co.should_stop = o.should_stop;
          // No figures of another scene or bed may stand for this case; a stopped run of another
          // scene cannot continue (a stopped run of this scene on another bed is refused by its
          // journal, which holds the bed's hash: start it over).
          fs::remove(summary_file);
          if (o.fresh || !same_scene) fs::remove_all(co.resume_dir);
          fs::create_directories(dir);
          write_file_atomic(scene_file.string(), text);
          co.on_progress = [&](std::int64_t, std::int64_t, double t, const char*) {
            if (o.on_progress) o.on_progress(label, index, count, t, o.cycles / o.frequency_Hz);
          };
          try {
            coupling::run_coupled_scene(scene, "", co);
          } catch (const dem::BlowUpError& e) {
            // A case whose run blows up (a body too fast, an overlap beyond the guard) does not
            // stop the others; the report marks it failed and the next run tries it again. Any
            // other error (the scene, the disk) stops the command.
            write_file_atomic((dir / "error.txt").string(), std::string(e.what()) + "\n");
            entry["error"] = e.what();
            cases.push_back(entry);
            continue;
          }
          fs::remove(dir / "error.txt");
        }
        entry["summary"] = json::parse(read_file(summary_file.string()));
        cases.push_back(entry);
      }
  }
  bool any = false;
  for (const auto& c : cases) any = any || !c.contains("error");
  if (!any) throw std::runtime_error("paper: every case failed; the first: " + cases.front().at("error").get<std::string>());
  return write_paper_report(o, cases);
}

json write_paper_report(const PaperOptions& o, const json& cases) {
  const fs::path out = o.out_dir, plots = out / "plots";
  fs::create_directories(plots);
  const json bed_meta = json::parse(read_file((fs::path(o.bed_dir) / "bed.json").string()));
  const json& rep = bed_meta.at("report");
  const double s = load_scale(bed_meta.at("options"));
  const bed::BedBuildOptions bed_options = bed::bed_build_options_from_json(bed_meta.at("options"), "bed options");
  // Per case: the final settlement (the load is back at zero after whole cycles), contacts, the
  // monitoring points' peaks.
  struct Row {
    double p;
    bool usp;
    double settlement_mm, cmax, cmean, sleeper_acc, mismatch;
    std::map<std::string, double> point_acc, point_acc_raw, point_depth;  // point_acc: low-passed (accel_lowpass_Hz > 0)
    std::map<std::string, std::vector<double>> series;
    std::string error;  // a case that failed: no figures (NaN), its error instead
    std::vector<double> layer_mean;  // mean stone–stone contact force by depth under the sleeper at peak load, N
    std::vector<std::array<double, 2>> layer_depth;  // mm
    int replica = 0;  // which packing of the bed (0: the first)
  };
  std::vector<Row> rows;
  for (const auto& c : cases) {
    if (c.contains("error")) {
      rows.push_back({c.at("pressure_MPa"), c.at("usp"), NAN, NAN, NAN, NAN, NAN, {}, {}, {}, {}, c.at("error").get<std::string>(), {}, {},
                      c.value("replica", 0)});
      continue;
    }
    const json& sm = c.at("summary");
    Row r{c.at("pressure_MPa"), c.at("usp"), 1e3 * sm.at("final_settlement_m").get<double>(), sm.at("sleeper_contacts").at("max"),
          sm.at("sleeper_contacts").at("mean"), sm.at("peak_acceleration_after_m_s2"), sm.value("interface_work_mismatch", 0.0), {}, {}, {}, {}, {}, {}, {}};
    r.series = read_series(fs::path(c.at("dir").get<std::string>()) / "output" / "series.csv");
    if (sm.contains("points") && sm["points"].is_array())
      for (const auto& pt : sm["points"]) {
        const std::string name = pt.at("point");
        r.point_acc_raw[name] = r.point_acc[name] = pt.at("peak_acceleration_m_s2");
        r.point_depth[name] = pt.at("depth_m");
        const auto col = r.series.find("point" + name + "_acceleration_m/s^2");
        if (o.accel_lowpass_Hz > 0 && col != r.series.end())
          r.point_acc[name] = lowpass_peak(r.series.at("time_s"), col->second, sm.value("peaks_after_s", 0.0), o.accel_lowpass_Hz);
      }
    if (sm.contains("forces_by_depth_at_peak_load") && sm["forces_by_depth_at_peak_load"].is_object())
      for (const auto& l : sm["forces_by_depth_at_peak_load"].at("layers")) {
        r.layer_mean.push_back(l.at("mean_N"));
        r.layer_depth.push_back({l.at("depth_mm")[0].get<double>(), l.at("depth_mm")[1].get<double>()});
      }
    r.replica = c.value("replica", 0);
    rows.push_back(std::move(r));
  }
  // Several packings of the bed: each case's figures are their means over the beds (failed if it
  // failed on any), the plots show the first bed's curves, and each bed's figures stay in
  // `bed_rows` for the report.
  int beds = 1;
  for (const auto& r : rows) beds = std::max(beds, r.replica + 1);
  const std::vector<Row> bed_rows = rows;
  if (beds > 1) {
    std::vector<Row> means;
    for (const auto& first : bed_rows) {
      if (first.replica != 0) continue;
      std::vector<const Row*> all;
      for (const auto& r : bed_rows)
        if (std::abs(r.p - first.p) < 1e-9 && r.usp == first.usp) all.push_back(&r);
      Row m = first;
      if (static_cast<int>(all.size()) != beds) m.error = "not run on every bed";
      for (const Row* r : all)
        if (!r->error.empty()) m.error += (m.error.empty() ? "" : "; ") + std::string(r->replica ? "replica " + std::to_string(r->replica) : "the first bed") + ": " + r->error;
      auto mean = [&](double Row::*field) {
        double sum = 0;
        for (const Row* r : all) sum += r->*field;
        return m.error.empty() ? sum / static_cast<double>(all.size()) : NAN;
      };
      m.settlement_mm = mean(&Row::settlement_mm);
      m.cmax = mean(&Row::cmax);
      m.cmean = mean(&Row::cmean);
      m.sleeper_acc = mean(&Row::sleeper_acc);
      m.mismatch = NAN;  // the worst bed's: a chattering case on any bed is not sound
      if (m.error.empty()) {
        m.mismatch = 0;
        for (const Row* r : all) m.mismatch = std::max(m.mismatch, r->mismatch);
      }
      using PointMap = std::map<std::string, double> Row::*;
      for (PointMap acc : {&Row::point_acc, &Row::point_acc_raw}) {
        std::map<std::string, double> avg;
        for (const auto& [pt, v] : first.*acc) {
          double sum = 0;
          bool everywhere = true;
          for (const Row* r : all) {
            const auto it = (r->*acc).find(pt);
            everywhere = everywhere && it != (r->*acc).end();
            if (it != (r->*acc).end()) sum += it->second;
          }
          if (everywhere) avg[pt] = sum / static_cast<double>(all.size());
        }
        m.*acc = m.error.empty() ? avg : std::map<std::string, double>{};
      }
      bool layers = m.error.empty();
      for (const Row* r : all) layers = layers && r->layer_mean.size() == first.layer_mean.size();
      if (layers)
        for (std::size_t l = 0; l < m.layer_mean.size(); ++l) {
          double sum = 0;
          for (const Row* r : all) sum += r->layer_mean[l];
          m.layer_mean[l] = sum / static_cast<double>(all.size());
        }
      else
        m.layer_mean.clear();
      means.push_back(std::move(m));
    }
    rows = std::move(means);
  }
  auto find = [&](double p, bool usp) -> const Row* {
    for (const auto& r : rows)
      if (std::abs(r.p - p) < 1e-9 && r.usp == usp) return &r;
    throw std::invalid_argument("paper: no case " + case_name(p, usp) + " among the cases");
  };
  // Per cent change from a to b; NaN (null in JSON, "–" in the report) where a is zero.
  auto change = [](double a, double b) { return std::abs(a) > 1e-12 ? 100.0 * (b - a) / std::abs(a) : NAN; };
  // Bed k's own row of a case (nullptr: not run there).
  auto bed_row = [&](int k, double p, bool usp) -> const Row* {
    for (const auto& r : bed_rows)
      if (r.replica == k && std::abs(r.p - p) < 1e-9 && r.usp == usp) return &r;
    return nullptr;
  };
  // With several packings: each bed's per cent change from the case without the pad to the one
  // with it, at pressure p.
  auto bed_changes = [&](double p, double Row::*field) {
    json per = json::array();
    for (int k = 0; k < beds; ++k) {
      const Row *a = bed_row(k, p, false), *b = bed_row(k, p, true);
      per.push_back(a && b ? figure(change(a->*field, b->*field)) : json());
    }
    return per;
  };

  // The findings.
  json findings = json::array();
  {  // 1. USP lowers settlement, at every pressure.
    bool all = true;
    json per = json::array();
    for (double p : o.pressures_MPa) {
      const Row *a = find(p, false), *b = find(p, true);
      const double red = -change(a->settlement_mm, b->settlement_mm);
      per.push_back({{"pressure_MPa", p}, {"reduction_percent", figure(red)}});
      if (beds > 1) per.back()["per_bed_change_percent"] = bed_changes(p, &Row::settlement_mm);
      all = all && b->settlement_mm < a->settlement_mm;
    }
    findings.push_back({{"finding", "USP lowers settlement"}, {"reproduced", all}, {"per_pressure", per}});
  }
  {  // 2. USP raises the sleeper–ballast contact count (max and mean), at every pressure.
    bool all = true;
    json per = json::array();
    for (double p : o.pressures_MPa) {
      const Row *a = find(p, false), *b = find(p, true);
      per.push_back({{"pressure_MPa", p}, {"max_change_percent", figure(change(a->cmax, b->cmax))},
                     {"mean_change_percent", figure(change(a->cmean, b->cmean))}});
      if (beds > 1) per.back()["per_bed_mean_change_percent"] = bed_changes(p, &Row::cmean);
      all = all && b->cmean > a->cmean;
    }
    findings.push_back({{"finding", "USP raises the sleeper-ballast contact count (mean)"}, {"reproduced", all}, {"per_pressure", per}});
  }
  {  // 3. Peak ballast acceleration falls with depth (points 2, 3, 4 under sleeper 4), every case.
    bool all = true, any = false;
    json per = json::array();
    for (const auto& r : rows) {
      all = all && r.error.empty();  // a failed case decides nothing: not reproduced
      if (!r.point_acc.count("2") || !r.point_acc.count("3") || !r.point_acc.count("4")) continue;
      any = true;
      const double a2 = r.point_acc.at("2"), a3 = r.point_acc.at("3"), a4 = r.point_acc.at("4");
      per.push_back({{"case", case_name(r.p, r.usp)}, {"point2_m_s2", a2}, {"point3_m_s2", a3}, {"point4_m_s2", a4}});
      all = all && a2 > a3 && a3 > a4;
    }
    findings.push_back({{"finding", "peak ballast acceleration falls with depth (points 2 > 3 > 4)"}, {"reproduced", any && all}, {"per_case", per}});
  }
  // Findings about the load need two load levels at least.
  const int levels = static_cast<int>(std::set<double>(o.pressures_MPa.begin(), o.pressures_MPa.end()).size());
  {  // 4. Settlement grows faster than linearly with load (without USP): exponent of S ∝ F^n.
    std::vector<double> F, S;
    const loading::Calibration cal;
    for (double p : o.pressures_MPa) {
      F.push_back(cal.force_for_pressure(p, "pressures"));
      S.push_back(find(p, false)->settlement_mm);
    }
    const double n = log_slope(F, S);
    findings.push_back({{"finding", "settlement grows faster than linearly with load"}, {"reproduced", std::isfinite(n) && n > 1.0},
                        {"exponent", std::isfinite(n) ? json(n) : json()}, {"study_exponent", 2.5}});
    if (levels < 2) findings.back()["tested"] = false;  // one load level: no exponent
  }
  {  // 5. USP lowers the peak ballast acceleration at most points (points 2, 3, 4 at each pressure).
    int lower = 0, pairs = 0;
    bool complete = true;
    json per = json::array();
    for (double p : o.pressures_MPa) {
      const Row *a = find(p, false), *b = find(p, true);
      complete = complete && a->error.empty() && b->error.empty();
      for (const auto& [pt, acc] : a->point_acc) {
        if (!b->point_acc.count(pt)) continue;
        ++pairs;
        lower += b->point_acc.at(pt) < acc;
        per.push_back({{"pressure_MPa", p}, {"point", pt}, {"change_percent", figure(change(acc, b->point_acc.at(pt)))}});
      }
    }
    findings.push_back({{"finding", "USP lowers the peak ballast acceleration at most points"}, {"reproduced", complete && pairs > 0 && 2 * lower > pairs},
                        {"lower", lower}, {"of", pairs}, {"per_point", per}});
  }
  {  // 6. The peak ballast acceleration grows with load: at every point, without the pad, the
     // highest pressure's peak above the lowest's.
    const double plo = *std::min_element(o.pressures_MPa.begin(), o.pressures_MPa.end());
    const double phi = *std::max_element(o.pressures_MPa.begin(), o.pressures_MPa.end());
    const Row *a = find(plo, false), *b = find(phi, false);
    bool all = phi > plo && a->error.empty() && b->error.empty() && !a->point_acc.empty();
    json per = json::array();
    for (const auto& [pt, acc] : a->point_acc) {
      all = all && b->point_acc.count(pt);
      if (!b->point_acc.count(pt)) continue;
      per.push_back({{"point", pt}, {"low_m_s2", acc}, {"high_m_s2", b->point_acc.at(pt)}});
      all = all && b->point_acc.at(pt) > acc;
    }
    findings.push_back({{"finding", "peak ballast acceleration grows with load (without USP, every point)"}, {"reproduced", all},
                        {"low_MPa", plo}, {"high_MPa", phi}, {"per_point", per}});
    if (levels < 2) findings.back()["tested"] = false;
  }
  {  // 7. The contact forces under the sleeper decay with depth: at peak load the mean force of the
     // top layer above the deepest layer's, every case.
    bool all = true, any = false;
    json per = json::array();
    for (const auto& r : rows) {
      all = all && r.error.empty();
      if (r.layer_mean.size() < 2) continue;
      any = true;
      per.push_back({{"case", case_name(r.p, r.usp)}, {"top_N", r.layer_mean.front()}, {"bottom_N", r.layer_mean.back()}});
      all = all && r.layer_mean.front() > r.layer_mean.back();
    }
    findings.push_back({{"finding", "contact forces under the sleeper decay with depth (top layer > deepest, at peak load)"},
                        {"reproduced", any && all}, {"per_case", per}, {"recorded", any}});
  }
  {  // 8. USP lowers the contact forces under the sleeper: the top layer's mean at peak load, every pressure.
    bool all = true;
    json per = json::array();
    for (double p : o.pressures_MPa) {
      const Row *a = find(p, false), *b = find(p, true);
      const bool have = !a->layer_mean.empty() && !b->layer_mean.empty();
      per.push_back({{"pressure_MPa", p}, {"change_percent", have ? figure(change(a->layer_mean.front(), b->layer_mean.front())) : json()}});
      all = all && have && b->layer_mean.front() < a->layer_mean.front();
    }
    bool recorded = false;
    for (const auto& r : rows) recorded = recorded || !r.layer_mean.empty();
    findings.push_back({{"finding", "USP lowers the contact forces under the sleeper (top layer, at peak load)"}, {"reproduced", all},
                        {"per_pressure_force", per}, {"recorded", recorded}});
  }

  // Plots: settlement and contacts over time; peak acceleration against depth.
  const std::array<double, 3> colours[] = {{0.0, 0.45, 0.74}, {0.85, 0.33, 0.10}, {0.47, 0.67, 0.19}, {0.49, 0.18, 0.56}, {0.30, 0.30, 0.30}};
  auto colour = [&](double p) {
    for (std::size_t i = 0; i < o.pressures_MPa.size(); ++i)
      if (std::abs(o.pressures_MPa[i] - p) < 1e-9) return colours[i % 5];
    return colours[4];
  };
  analysis::PlotPanel settle{"Sleeper 4 settlement", "time (s)", "settlement (mm)", false, false, false, {}, {}};
  analysis::PlotPanel contacts{"Sleeper 4 - ballast contacts", "time (s)", "contacts", false, false, false, {}, {}};
  for (const auto& r : rows) {
    if (!r.error.empty()) continue;
    analysis::PlotSeries a{case_name(r.p, r.usp), r.series.at("time_s"), {}, colour(r.p), 1.4, r.usp};
    for (double v : r.series.at("sleeper_settlement_m")) a.y.push_back(1e3 * v);
    settle.series.push_back(a);
    a.y = r.series.at("sleeper_contacts");
    contacts.series.push_back(a);
  }
  analysis::write_plot_png((plots / "settlement.png").string(), {settle, contacts});
  analysis::PlotPanel depth{"Peak ballast acceleration under sleeper 4 (points 2, 3, 4)", "peak acceleration (m/s^2)", "depth below sleeper (mm)",
                            false, false, false, {}, {}};
  for (const auto& r : rows) {
    analysis::PlotSeries a{case_name(r.p, r.usp), {}, {}, colour(r.p), 1.4, r.usp};
    for (const char* pt : {"2", "3", "4"})
      if (r.point_acc.count(pt)) {
        a.x.push_back(r.point_acc.at(pt));
        a.y.push_back(-1e3 * r.point_depth.at(pt));
      }
    if (!a.x.empty()) depth.series.push_back(a);
  }
  if (!depth.series.empty()) analysis::write_plot_png((plots / "acceleration-depth.png").string(), {depth});

  // The report.
  std::ostringstream md;
  const json& ac = rep.at("after_compaction");
  md << "# The study's cases on this bed\n\n"
     << "Bed `" << o.bed_dir << "` (" << rep.at("preset").get<std::string>() << " preset, " << rep.at("stones") << " stones, "
     << rep.at("spheres") << " spheres, " << rep.at("preload_cycles") << " preload cycles, void ratio (spheres) "
     << f(ac.at("void_ratio_spheres").get<double>()) << " against the study's 0.332; stones of " << f(bed_options.ballast.youngs_modulus / 1e9)
     << " GPa";
  for (const auto& st : rep.value("stiffening", json::array()))
    md << ", stiffened from " << f(st.at("from_Pa").get<double>() / 1e9) << " GPa after packing (the sleeper rose "
       << f(st.at("sleeper_rise_mm").get<double>()) << " mm)";
  md << "). Each case: the flexible sleeper 4 on the bed, F4 = ½A0[sin(2πft − π/2) + 1] at "
     << f(o.frequency_Hz) << " Hz for " << f(o.cycles) << " cycles; A0 the calibration table's axle weight (15/20/25 MPa → 18.8/25/31 t) × "
     << f(s, 4) << "; with USP the `" << o.pad_model << "` pad of " << f(s * o.pad_stiffness * 1e-6, 4) << " kN/mm (the study's 80 kN/mm × the same factor), "
     << f(1e3 * o.pad_thickness) << " mm.\n\n"
     << "The factor keeps the mean stress under the sleeper relative to the ballast's Young's modulus as on the slice preset "
        "(the study's sleeper, 0.5 GPa) at the study's load, and the study's load on stiffer stones: (sleeper base area / 0.78 m²) × "
        "min(1, E / 0.5 GPa); 1 on the slice. "
        "How far this model is from the study's: the study had seven sleepers, a compacted bed (50 preload cycles, e = 0.332), "
        "20–40 spheres per stone and near-real granite stiffness (G ≈ 1e10 Pa); settlement figures at another scale are compared "
        "by their ratios and trends, not their millimetres.\n\n";
  md << "## Settlement (the study's Table 4)\n\n"
     << "| pressure | ours without USP (mm) | ours with USP (mm) | USP reduction | study sleeper 4 without USP (mm) | study USP reduction | ours / study |\n"
     << "|---|---|---|---|---|---|---|\n";
  for (double p : o.pressures_MPa) {
    const Row *a = find(p, false), *b = find(p, true);
    const StudyCase* st = study_case(p);
    const double red = -change(a->settlement_mm, b->settlement_mm);
    md << "| " << f(p) << " MPa | " << f(a->settlement_mm) << " | " << f(b->settlement_mm) << " | " << pct(-red) << " | "
       << (st ? f(st->settlement_s4_mm) : "–") << " | " << (st ? "−" + f(st->usp_reduction_lo) + " to −" + f(st->usp_reduction_hi) + " %" : "–")
       << " | " << (st && std::isfinite(st->settlement_s4_mm) ? f(a->settlement_mm / st->settlement_s4_mm) : "–") << " |\n";
  }
  md << "\n";
  for (double p : o.pressures_MPa) {
    const Row *a = find(p, false), *b = find(p, true);
    const StudyCase* st = study_case(p);
    const double red = -change(a->settlement_mm, b->settlement_mm);
    md << "- " << f(p) << " MPa: ";
    if (!st) {
      md << "the study has no case at this pressure; the pad changes our settlement by " << pct(-red) << ".\n";
      continue;
    }
    if (!std::isfinite(red))
      md << "no settlement without the pad to compare the pad's with";
    else if (red > st->usp_reduction_hi)
      md << "the pad lowers our settlement more than the study's (" << f(red) << " % against at most " << f(st->usp_reduction_hi) << " %)";
    else if (red >= st->usp_reduction_lo)
      md << "the pad lowers our settlement by " << f(red) << " %, within the study's range";
    else if (red > 0)
      md << "the pad lowers our settlement less than the study's (" << f(red) << " % against " << f(st->usp_reduction_lo) << "–" << f(st->usp_reduction_hi) << " %)";
    else
      md << "the pad does not lower our settlement (" << pct(-red) << "), where the study's fell by " << f(st->usp_reduction_lo) << "–" << f(st->usp_reduction_hi) << " %";
    if (std::isfinite(st->settlement_s4_mm) && std::isfinite(red))
      md << "; without the pad ours is " << f(a->settlement_mm / st->settlement_s4_mm) << "× the study's " << f(st->settlement_s4_mm)
         << " mm (this bed: " << rep.at("preload_cycles").get<double>() << " preload cycles against the study's 50, ballast of "
         << f(1e-9 * bed_options.ballast.youngs_modulus) << " GPa against near-real granite, the " << rep.at("preset").get<std::string>() << " preset)";
    md << ".\n";
  }
  md << "\n## Sleeper–ballast contacts (the study's Table 3)\n\n"
     << "| pressure | without USP max / mean | with USP max / mean | change max / mean | study change max / mean |\n|---|---|---|---|---|\n";
  for (double p : o.pressures_MPa) {
    const Row *a = find(p, false), *b = find(p, true);
    const StudyCase* st = study_case(p);
    md << "| " << f(p) << " MPa | " << f(a->cmax) << " / " << f(a->cmean, 4) << " | " << f(b->cmax) << " / " << f(b->cmean, 4) << " | "
       << pct(change(a->cmax, b->cmax)) << " / " << pct(change(a->cmean, b->cmean)) << " | "
       << (st ? pct(st->contacts_max_change) + " / " + pct(st->contacts_mean_change) : "–") << " |\n";
  }
  md << "\nOne contact per touched face, edge or vertex of the sleeper's (or pad's) surface mesh; the study counted EDEM's particle–geometry contacts, "
        "so counts are compared by their change with the pad.\n\n";
  md << "## Ballast acceleration against depth (monitoring points 2, 3, 4 under sleeper 4)\n\n"
     << "| case | sleeper peak (m/s²) | point 2 | point 3 | point 4 |\n|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    md << "| " << case_name(r.p, r.usp) << " | " << f(r.sleeper_acc);
    for (const char* pt : {"2", "3", "4"}) md << " | " << (r.point_acc.count(pt) ? f(r.point_acc.at(pt)) : "–");
    md << " |\n";
  }
  md << "\nPeaks from 0.5 s on (the study's), over the whole of a shorter run; a point's acceleration is the change of its stones' "
        "mass-weighted mean vertical velocity over a sample (1/" << f(o.sample_hz) << " s)";
  if (o.accel_lowpass_Hz > 0) {
    md << ", low-passed at " << f(o.accel_lowpass_Hz) << " Hz (zero-phase Butterworth, 4th-order magnitude) as an accelerometer's "
          "conditioning would; the findings use these. Unfiltered, the single stones' knocks dominate:\n\n"
       << "| case | point 2 raw | point 3 raw | point 4 raw |\n|---|---|---|---|\n";
    for (const auto& r : rows) {
      md << "| " << case_name(r.p, r.usp);
      for (const char* pt : {"2", "3", "4"}) md << " | " << (r.point_acc_raw.count(pt) ? f(r.point_acc_raw.at(pt)) : "–");
      md << " |\n";
    }
  } else {
    md << ".\n";
  }
  md << "\n";
  {  // The force network under the sleeper by depth at peak load.
    const Row* any = nullptr;
    for (const auto& r : rows)
      if (!r.layer_depth.empty()) any = &r;
    if (any) {
      md << "## Contact forces under sleeper 4 by depth (at peak load)\n\nMean stone–stone contact force (N) in layers below the sleeper's "
            "bottom, under its footprint, at the sample of the largest load:\n\n| case |";
      for (const auto& d : any->layer_depth) md << " " << f(d[0]) << "–" << f(d[1]) << " mm |";
      md << "\n|---|";
      for (std::size_t k = 0; k < any->layer_depth.size(); ++k) md << "---|";
      md << "\n";
      for (const auto& r : rows) {
        md << "| " << case_name(r.p, r.usp) << " |";
        for (std::size_t k = 0; k < any->layer_depth.size(); ++k) md << " " << (k < r.layer_mean.size() ? f(r.layer_mean[k]) : "–") << " |";
        md << "\n";
      }
      md << "\n";
    }
  }
  md << "## The study's qualitative findings\n\n| finding | reproduced | figures |\n|---|---|---|\n";
  for (const auto& fd : findings) {
    std::string figs;
    if (fd.contains("per_pressure"))
      for (const auto& pp : fd["per_pressure"]) {
        figs += (figs.empty() ? "" : "; ") + f(pp.at("pressure_MPa").get<double>()) + " MPa: ";
        auto v = [](const json& j) { return j.is_number() ? j.get<double>() : NAN; };
        if (pp.contains("reduction_percent")) figs += "settlement " + pct(-v(pp["reduction_percent"])) + " with the pad";
        else figs += pct(v(pp["max_change_percent"])) + " max, " + pct(v(pp["mean_change_percent"])) + " mean";
      }
    if (fd.contains("per_case"))
      for (const auto& pc : fd["per_case"]) {
        if (!pc.contains("point2_m_s2")) continue;
        figs += (figs.empty() ? "" : "; ") + pc.at("case").get<std::string>() + ": " + f(pc["point2_m_s2"].get<double>()) + " > " +
                f(pc["point3_m_s2"].get<double>()) + " > " + f(pc["point4_m_s2"].get<double>()) + " m/s²";
      }
    if (fd.contains("per_pressure_force"))
      for (const auto& pp : fd["per_pressure_force"])
        figs += (figs.empty() ? "" : "; ") + f(pp.at("pressure_MPa").get<double>()) + " MPa: " +
                pct(pp["change_percent"].is_number() ? pp["change_percent"].get<double>() : NAN) + " with the pad";
    if (fd.contains("per_case") && !fd["per_case"].empty() && fd["per_case"][0].contains("top_N")) {
      figs.clear();
      for (const auto& pc : fd["per_case"])
        figs += (figs.empty() ? "" : "; ") + pc.at("case").get<std::string>() + ": " + f(pc["top_N"].get<double>()) + " N > " +
                f(pc["bottom_N"].get<double>()) + " N";
    }
    if (fd.contains("recorded") && !fd["recorded"].get<bool>()) figs = "not recorded in these cases (they ran before the force layers were)";
    if (fd.contains("lower")) figs = std::to_string(fd["lower"].get<int>()) + " of " + std::to_string(fd["of"].get<int>()) + " point peaks lower with the pad";
    if (fd.contains("low_MPa"))
      for (const auto& pp : fd["per_point"])
        figs += (figs.empty() ? "" : "; ") + std::string("point ") + pp.at("point").get<std::string>() + ": " + f(pp.at("low_m_s2").get<double>()) +
                " → " + f(pp.at("high_m_s2").get<double>()) + " m/s² (" + f(fd["low_MPa"].get<double>()) + " → " + f(fd["high_MPa"].get<double>()) + " MPa)";
    if (fd.contains("exponent")) figs = "S ∝ F^n, n = " + (fd["exponent"].is_null() ? std::string("–") : f(fd["exponent"].get<double>())) + " (study: ≈ 2.5)";
    const bool tested = fd.value("tested", true);
    if (!tested) figs = "one load level in these cases (give two pressures or more)";
    md << "| " << fd.at("finding").get<std::string>() << " | " << (!tested ? "not tested" : fd.at("reproduced").get<bool>() ? "yes" : "**no**") << " | " << figs << " |\n";
  }
  if (beds > 1) {
    md << "\n## Several packings\n\nEvery figure above is the mean over " << beds << " packings of the bed (the first, `" << o.bed_dir
       << "`, and";
    for (std::size_t k = 0; k < o.replicas.size(); ++k) md << (k ? ", `" : " `") << o.replicas[k] << "`";
    md << "; the same build but for the seed); the findings are decided on the means. Each bed's own:\n\n| case |";
    for (int k = 0; k < beds; ++k) md << (k ? " replica " + std::to_string(k) : std::string(" first bed")) << " |";
    md << "\n|---|";
    for (int k = 0; k < beds; ++k) md << "---|";
    md << "\n";
    for (const auto& m : rows) {
      md << "| " << case_name(m.p, m.usp) << " |";
      for (int k = 0; k < beds; ++k) {
        const Row* r = bed_row(k, m.p, m.usp);
        if (!r || !r->error.empty()) md << " failed |";
        else md << " " << f(r->settlement_mm) << " mm, " << f(r->cmean, 3) << " contacts (max " << f(r->cmax) << ") |";
      }
      md << "\n";
    }
  }
  // The exchange's soundness: the interface works of the two sides agree within a few per cent
  // when the staggered exchange is stable; far apart, the case's figures are not to be trusted.
  md << "\n## Soundness of each case\n\n| case | interface works apart |\n|---|---|\n";
  bool sound = true;
  for (const auto& r : rows) {
    if (!r.error.empty()) {
      md << "| " << case_name(r.p, r.usp) << " | **failed**: " << r.error << " |\n";
      sound = false;
      continue;
    }
    md << "| " << case_name(r.p, r.usp) << " | " << f(100 * r.mismatch, 2) << " %" << (r.mismatch > coupling::kSoundInterfaceMismatch ? " (**chatter: do not trust this case**)" : "") << " |\n";
    sound = sound && r.mismatch <= coupling::kSoundInterfaceMismatch;
  }
  md << "\n";
  md << "\n![settlement and contacts](plots/settlement.png)\n\n";
  if (!depth.series.empty()) md << "![acceleration against depth](plots/acceleration-depth.png)\n";
  write_file_atomic((out / "report.md").string(), md.str());

  json result{{"bed", {{"dir", o.bed_dir}, {"preset", rep.at("preset")}, {"stones", rep.at("stones")}, {"preload_cycles", rep.at("preload_cycles")},
                       {"void_ratio_spheres", ac.at("void_ratio_spheres")}}},
              {"load_scale", s},
              {"frequency_Hz", o.frequency_Hz},
              {"cycles", o.cycles},
              {"pad_model", o.pad_model},
              {"accel_lowpass_Hz", o.accel_lowpass_Hz},
              {"cases", json::array()},
              {"findings", findings},
              {"sound", sound},
              {"report", (out / "report.md").string()}};
  if (beds > 1) {
    result["replicas"] = o.replicas;
    result["beds"] = beds;
  }
  for (const auto& r : rows)
    result["cases"].push_back({{"name", case_name(r.p, r.usp)}, {"pressure_MPa", r.p}, {"usp", r.usp}, {"settlement_mm", figure(r.settlement_mm)},
                               {"contacts_max", figure(r.cmax)}, {"contacts_mean", figure(r.cmean)},
                               {"sleeper_peak_acceleration_m_s2", figure(r.sleeper_acc)}, {"interface_work_mismatch", figure(r.mismatch)},
                               {"point_peak_acceleration_m_s2", r.point_acc},
                               {"point_peak_acceleration_unfiltered_m_s2", r.point_acc_raw},
                               {"contact_force_by_depth_N", r.layer_mean},
                               {"error", r.error.empty() ? json() : json(r.error)}});
  if (beds > 1)
    for (auto& c : result["cases"]) {
      json per = json::array();
      for (int k = 0; k < beds; ++k)
        if (const Row* b = bed_row(k, c["pressure_MPa"].get<double>(), c["usp"].get<bool>()))
          per.push_back({{"replica", b->replica}, {"settlement_mm", figure(b->settlement_mm)}, {"contacts_mean", figure(b->cmean)},
                         {"contacts_max", figure(b->cmax)}, {"interface_work_mismatch", figure(b->mismatch)},
                         {"error", b->error.empty() ? json() : json(b->error)}});
      c["per_bed"] = per;
    }
  write_file_atomic((out / "paper.json").string(), result.dump(2) + "\n");
  return result;
}

}  // namespace bedtwin::paper
