#include "solver/probes/probes.h"

#include "solver/dem/resume_journal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "solver/common/atomic_file.h"

namespace bedtwin::probes {

std::string fnv1a_hex(const std::string& data) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : data) h = (h ^ c) * 0x100000001b3ULL;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

namespace {
using dem::Vec3;
using nlohmann::json;

double mesh_bottom(const dem::DemSystem& sys, int mesh) {
  double z = 1e300;
  for (const auto& v : sys.mesh(mesh).vertices) z = std::min(z, v.z());
  return z;
}

}  // namespace

std::vector<int> sleeper_numbers(const bed::BedPreset& preset) {
  if (preset.name == "full7") return {1, 2, 3, 4, 5, 6, 7};
  if (preset.name == "bench3") return {3, 4, 5};
  if (preset.name == "slice") return {4};
  std::vector<int> n;
  for (int k = 0; k < preset.sleepers; ++k) n.push_back(k + 1);
  return n;
}

std::vector<MonitoringPoint> study_points(const bed::Bed& bed) {
  const auto numbers = sleeper_numbers(bed.preset);
  const auto& xs = bed.options.section;
  struct Spec { const char* name; int sleeper; double depth; };
  const Spec specs[] = {{"1", 3, 0.2}, {"2", 4, 0.05}, {"3", 4, 0.2}, {"4", 4, 0.35}, {"5", 5, 0.2}};
  // Under the rail seat: 0.75 m from the centre on a 2.6 m sleeper, proportionally on others.
  const double y = 0.75 * xs.sleeper_length / 2.6;
  std::vector<MonitoringPoint> out;
  for (const auto& s : specs) {
    const auto it = std::find(numbers.begin(), numbers.end(), s.sleeper);
    if (it == numbers.end()) continue;
    const auto k = static_cast<std::size_t>(it - numbers.begin());
    // Depths are the study's below a 350 mm layer; on another section they scale with it.
    const double depth = s.depth * xs.depth_below_sleeper / 0.35;
    MonitoringPoint p;
    p.name = s.name;
    p.sleeper = s.sleeper;
    p.depth = depth;
    p.position = Vec3(bed.sleepers[k].x_centre, y, xs.sleeper_bottom() - depth);
    out.push_back(p);
  }
  return out;
}

double point_radius(const bed::CrossSection& section) { return 0.06 * section.depth_below_sleeper / 0.35; }

std::vector<ForceLayer> forces_by_depth(const dem::DemSystem& sys, double x_lo, double x_hi, double y_lo, double y_hi, double z_top,
                                        double depth, int bins) {
  if (!(depth > 0) || bins < 1) throw std::invalid_argument("forces_by_depth: depth and bins must be positive");
  std::vector<ForceLayer> out(static_cast<std::size_t>(bins));
  const double h = depth / bins;
  for (int k = 0; k < bins; ++k) out[static_cast<std::size_t>(k)].depth_lo = k * h, out[static_cast<std::size_t>(k)].depth_hi = (k + 1) * h;
  std::vector<double> sum(out.size(), 0.0);
  for (const auto& c : sys.contacts()) {
    if (c.j < 0) continue;  // walls and meshes: not the stones' network
    const Vec3& x = c.point;
    if (x.x() < x_lo || x.x() > x_hi || x.y() < y_lo || x.y() > y_hi) continue;
    const double d = z_top - x.z();
    if (d < 0 || d >= depth) continue;
    const auto k = static_cast<std::size_t>(std::min(bins - 1, static_cast<int>(d / h)));
    const double f = c.force.norm();
    ++out[k].contacts;
    sum[k] += f;
    out[k].max_N = std::max(out[k].max_N, f);
  }
  for (std::size_t k = 0; k < out.size(); ++k) out[k].mean_N = out[k].contacts ? sum[k] / out[k].contacts : 0.0;
  return out;
}

nlohmann::json to_json(const std::vector<ForceLayer>& layers) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& l : layers)
    a.push_back({{"depth_mm", {1e3 * l.depth_lo, 1e3 * l.depth_hi}}, {"contacts", l.contacts}, {"mean_N", l.mean_N}, {"max_N", l.max_N}});
  return a;
}

PointTracker::PointTracker(const dem::DemSystem& sys, std::vector<MonitoringPoint> points, double radius)
    : points_(std::move(points)), members_(points_.size()), within_(points_.size(), 0) {
  for (std::size_t p = 0; p < points_.size(); ++p) {
    std::vector<std::pair<double, int>> dist;
    for (int b = 0; b < sys.body_count(); ++b) {
      Vec3 d = sys.body_position(b) - points_[p].position;
      if (sys.periodic(0)) d.x() -= sys.period_length(0) * std::nearbyint(d.x() / sys.period_length(0));
      dist.push_back({d.norm(), sys.body_id(b)});
    }
    std::sort(dist.begin(), dist.end());
    const double r = points_[p].radius > 0 ? points_[p].radius : radius;
    for (const auto& [d, id] : dist) {
      if (d > r && members_[p].size() >= 3) break;
      members_[p].push_back(id);
      if (d <= r) ++within_[p];
    }
  }
}

void PointTracker::set_members(std::vector<std::vector<int>> members, std::vector<std::size_t> within) {
  if (members.size() != points_.size() || within.size() != points_.size()) throw std::invalid_argument("monitoring points: stones for " + std::to_string(members.size()) +
                                                                    " points, the run has " + std::to_string(points_.size()));
  for (const auto& m : members)
    if (m.empty()) throw std::invalid_argument("monitoring points: a point without stones");
  members_ = std::move(members);
  within_ = std::move(within);
}

void PointTracker::state(const dem::DemSystem& sys, std::vector<double>& z, std::vector<double>& vz) {
  slot_of_.resize(static_cast<std::size_t>(sys.body_count()));
  for (int b = 0; b < sys.body_count(); ++b) slot_of_[static_cast<std::size_t>(sys.body_id(b))] = b;
  z.assign(points_.size(), 0.0);
  vz.assign(points_.size(), 0.0);
  for (std::size_t p = 0; p < points_.size(); ++p) {
    double m = 0, mz = 0, mv = 0;
    for (int id : members_[p]) {
      const int b = slot_of_[static_cast<std::size_t>(id)];
      const double mb = sys.body_mass(b);
      m += mb;
      mz += mb * sys.body_unwrapped_position(b).z();
      mv += mb * sys.body_velocity(b).z();
    }
    z[p] = mz / m;
    vz[p] = mv / m;
  }
}

BedRun run_program_on_bed(bed::Bed& bed, const loading::LoadingProgram& program, const std::string& bed_dir,
                          const BedRunOptions& o) {
  if (!(o.sample_hz > 0 && o.sample_hz <= 1e6)) throw std::invalid_argument("bed run: sample_hz must be in (0, 10⁶]");
  if (!(o.averaging_radius >= 0 && o.averaging_radius < 1)) throw std::invalid_argument("bed run: averaging_radius must be in [0, 1) m");
  const double radius = o.averaging_radius > 0 ? o.averaging_radius : point_radius(bed.options.section);
  const auto t_wall = std::chrono::steady_clock::now();
  dem::DemSystem& sys = *bed.sys;
  const auto numbers = sleeper_numbers(bed.preset);
  // Every actuator the program drives must have its sleeper.
  for (std::size_t i = 0; i < program.stages.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      const auto& st = program.stages[i];
      if (st.type == "rest" || !st.active[a]) continue;
      if (std::find(numbers.begin(), numbers.end(), 3 + a) == numbers.end()) {
        std::string have;
        for (int n : numbers) have += (have.empty() ? "" : ", ") + std::to_string(n);
        throw loading::LoadingError("loading.stages[" + std::to_string(i) + "].actuators",
                                    "actuator F" + std::to_string(3 + a) + " acts on sleeper " + std::to_string(3 + a) + ", which the " +
                                        bed.preset.name + " bed does not have (it has sleeper " + have +
                                        "); name the actuators the bed can carry, e.g. \"actuators\": [\"F4\"]");
      }
    }
  const double share = bed.preset.half_width ? 0.5 : 1.0;
  const double dt = sys.settings().dt;
  const double t0 = sys.time();
  std::vector<int> actuator(bed.sleepers.size(), -1);  // 0..2 for F3..F5, −1 unloaded
  for (std::size_t k = 0; k < bed.sleepers.size(); ++k)
    if (numbers[k] >= 3 && numbers[k] <= 5) actuator[k] = numbers[k] - 3;
  const bed::SleeperLoad load = [&](double t, int k) {
    const int a = actuator[static_cast<std::size_t>(k)];
    return a < 0 ? 0.0 : share * program.force(t - t0)[static_cast<std::size_t>(a)];
  };
  // Monitoring points: the stones near each, fixed at the start.
  PointTracker tracker(sys, study_points(bed), radius);
  const auto& points = tracker.points();
  std::vector<double> z_now, vz_now;
  std::vector<double> z_start, vz_prev;
  tracker.state(sys, z_start, vz_prev);
  std::vector<double> bottom0, v_prev;
  for (const auto& s : bed.sleepers) {
    bottom0.push_back(mesh_bottom(sys, s.mesh));
    v_prev.push_back(s.velocity);
  }

  BedRun run;
  run.columns = {{"time", "s"}, {"F3", "kN"}, {"F4", "kN"}, {"F5", "kN"}};
  for (int n : numbers) {
    const std::string s = "sleeper" + std::to_string(n);
    for (const auto& c : std::vector<std::pair<std::string, std::string>>{
             {"_settlement", "mm"}, {"_velocity", "m/s"}, {"_acceleration", "m/s2"}, {"_contacts", "-"}, {"_reaction", "kN"}})
      run.columns.push_back({s + c.first, c.second});
  }
  for (const auto& p : points) {
    run.columns.push_back({"point" + p.name + "_displacement", "mm"});
    run.columns.push_back({"point" + p.name + "_acceleration", "m/s2"});
  }
  const double duration = program.duration();
  // Peaks from report_after_s on [paper]; over the whole run when it is shorter than that.
  const double peaks_after = duration > o.report_after_s ? o.report_after_s : 0.0;
  const auto per_sample = std::max<std::int64_t>(1, std::llround(1.0 / (o.sample_hz * dt)));
  const double ts = static_cast<double>(per_sample) * dt;
  const auto total = static_cast<std::int64_t>(std::llround(duration / dt));
  struct SleeperStats { double cmax = 0, csum = 0, amax = 0, rsum = 0; int n = 0; };
  std::vector<SleeperStats> stats(bed.sleepers.size());
  std::vector<double> point_amax(points.size(), 0.0), point_dmax(points.size(), 0.0);
  auto sample = [&](double tau) {
    std::vector<double> row{tau};
    const auto f = program.force(tau);
    for (double x : f) row.push_back(1e-3 * x);
    for (std::size_t k = 0; k < bed.sleepers.size(); ++k) {
      const auto& s = bed.sleepers[k];
      const double acc = (s.velocity - v_prev[k]) / ts;
      v_prev[k] = s.velocity;
      const double contacts = static_cast<double>(sys.mesh_loads(s.mesh).size());
      const double reaction = sys.mesh_force(s.mesh).z();
      row.insert(row.end(), {1e3 * (bottom0[k] - mesh_bottom(sys, s.mesh)), s.velocity, acc, contacts, 1e-3 * reaction});
      auto& st = stats[k];
      st.cmax = std::max(st.cmax, contacts);
      st.csum += contacts;
      st.rsum += reaction;
      ++st.n;
      if (tau >= peaks_after) st.amax = std::max(st.amax, std::abs(acc));
    }
    tracker.state(sys, z_now, vz_now);
    for (std::size_t p = 0; p < points.size(); ++p) {
      const double acc = (vz_now[p] - vz_prev[p]) / ts;
      vz_prev[p] = vz_now[p];
      const double disp = 1e3 * (z_start[p] - z_now[p]);
      row.insert(row.end(), {disp, acc});
      point_dmax[p] = std::max(point_dmax[p], disp);
      if (tau >= peaks_after) point_amax[p] = std::max(point_amax[p], std::abs(acc));
    }
    run.rows.push_back(std::move(row));
  };
  std::int64_t done = 0;
  bool stopped = false;
  // A saved state: the bed (loaded afresh, so the start figures above are the run's) moves on to
  // where it stood, with the samples and peaks so far.
  dem::ResumeJournal journal(o.resume_dir, "bedtwin-bed-run-resume", o.identity, "program or bed");
  const json resumed = journal.load();
  if (!resumed.is_null()) {
    sys.read_checkpoint(journal.checkpoint(resumed));
    const json& l = resumed.at("loop");
    done = l.at("done");
    run.rows = l.at("rows").get<std::vector<std::vector<double>>>();
    const auto sv = l.at("sleeper_velocity").get<std::vector<double>>();
    for (std::size_t k = 0; k < bed.sleepers.size() && k < sv.size(); ++k) bed.sleepers[k].velocity = sv[k];
    v_prev = l.at("v_prev").get<std::vector<double>>();
    vz_prev = l.at("vz_prev").get<std::vector<double>>();
    point_amax = l.at("point_amax").get<std::vector<double>>();
    point_dmax = l.at("point_dmax").get<std::vector<double>>();
    const auto st = l.at("stats").get<std::vector<std::vector<double>>>();
    if (st.size() != stats.size() || v_prev.size() != bed.sleepers.size() || vz_prev.size() != points.size())
      throw std::runtime_error("bed run: the resume state does not fit this bed");
    for (std::size_t k = 0; k < stats.size(); ++k) stats[k] = {st[k].at(0), st[k].at(1), st[k].at(2), st[k].at(3), static_cast<int>(st[k].at(4))};
  }
  auto save = [&] {
    json st = json::array(), sv = json::array();
    for (const auto& x : stats) st.push_back({x.cmax, x.csum, x.amax, x.rsum, x.n});
    for (const auto& s : bed.sleepers) sv.push_back(s.velocity);
    journal.save({{"stage", "run"}, {"detail", "program time " + std::to_string(static_cast<double>(done) * dt) + " s"},
                  {"simulated_s", static_cast<double>(done) * dt},
                  {"loop", {{"done", done}, {"rows", run.rows}, {"sleeper_velocity", sv}, {"v_prev", v_prev}, {"vz_prev", vz_prev},
                            {"point_amax", point_amax}, {"point_dmax", point_dmax}, {"stats", st}}}},
                 sys);
  };
  std::int64_t since_save = 0;
  while (done < total) {
    const auto n = std::min(per_sample, total - done);
    bed::run_bed(bed, n, load);
    done += n;
    sample(static_cast<double>(done) * dt);
    if (o.on_progress) o.on_progress(static_cast<double>(done) * dt, duration);
    if (done >= total) break;
    const bool stop = o.should_stop && o.should_stop();
    if (stop || (o.checkpoint_every > 0 && ++since_save >= o.checkpoint_every)) {
      save();
      since_save = 0;
    }
    if (stop) {
      stopped = true;
      break;
    }
  }
  if (!stopped) journal.clear();

  json sl = json::array(), pts = json::array();
  for (std::size_t k = 0; k < bed.sleepers.size(); ++k) {
    const auto& st = stats[k];
    sl.push_back({{"sleeper", numbers[k]},
                  {"settlement_mm", 1e3 * (bottom0[k] - mesh_bottom(sys, bed.sleepers[k].mesh))},
                  {"contacts_max", st.cmax},
                  {"contacts_mean", st.n ? st.csum / st.n : 0.0},
                  {"peak_acceleration_m_per_s2", st.amax},
                  {"mean_reaction_kN", st.n ? 1e-3 * st.rsum / st.n : 0.0}});
  }
  tracker.state(sys, z_now, vz_now);
  for (std::size_t p = 0; p < points.size(); ++p) {
    pts.push_back({{"point", points[p].name},
                   {"sleeper", points[p].sleeper},
                   {"depth_mm", 1e3 * points[p].depth},
                   {"position_m", {points[p].position.x(), points[p].position.y(), points[p].position.z()}},
                   {"stones", tracker.stones(p)},
                   {"peak_acceleration_m_per_s2", point_amax[p]},
                   {"max_displacement_mm", point_dmax[p]},
                   {"final_displacement_mm", 1e3 * (z_start[p] - z_now[p])}});
  }
  std::string bed_json;
  try {
    bed_json = read_file((std::filesystem::path(bed_dir) / "bed.json").string());
  } catch (const std::exception&) {
    bed_json.clear();
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_wall).count();
  run.summary = {{"bed",
                  {{"dir", bed_dir},
                   {"bed_json_fnv1a", bed_json.empty() ? std::string("unavailable") : fnv1a_hex(bed_json)},
                   {"preset", bed.preset.name},
                   {"seed", bed.options.seed},
                   {"stones", sys.body_count()},
                   {"spheres", sys.sphere_count()},
                   {"void_ratio_spheres", bed.report.after_compaction.void_ratio_spheres},
                   {"preload_cycles", bed.report.preload_cycles}}},
                 {"program", program.to_json()},
                 {"stopped", stopped},
                 {"saved", stopped && journal.active()},
                 {"force_share", share},  // of each actuator's force the model carries (half width: 0.5)
                 {"simulated_s", static_cast<double>(done) * dt},
                 {"time_step_s", dt},
                 {"sample_hz", 1.0 / ts},
                 {"averaging_radius_m", radius},
                 {"peaks_after_s", peaks_after},
                 {"sleepers", sl},
                 {"points", pts},
                 {"wall_s", wall},
                 {"sphere_steps", static_cast<double>(done) * sys.sphere_count()}};
  return run;
}

void write_bed_run(const BedRun& run, const std::string& dir) {
  std::filesystem::create_directories(dir);
  std::string csv;
  for (std::size_t c = 0; c < run.columns.size(); ++c) {
    if (c) csv += ',';
    csv += run.columns[c].first;
    csv += " [";
    csv += run.columns[c].second;
    csv += ']';
  }
  csv += "\n";
  char buf[32];
  for (const auto& row : run.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      std::snprintf(buf, sizeof buf, "%.9g", row[c]);
      if (c) csv += ',';
      csv += buf;
    }
    csv += "\n";
  }
  write_file_atomic((std::filesystem::path(dir) / "series.csv").string(), csv);
  write_file_atomic((std::filesystem::path(dir) / "summary.json").string(), run.summary.dump(2) + "\n");
}

}  // namespace bedtwin::probes
