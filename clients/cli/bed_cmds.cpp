#include "clients/cli/bed_cmds.h"

#include <array>
#include <cmath>
#include <csignal>
#include <map>
#include <algorithm>
#include <filesystem>
#include <optional>
#include <fmt/core.h>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "solver/bed/builder.h"
#include "solver/common/atomic_file.h"
#include "solver/common/folder_lock.h"
#include "solver/bed/deposit.h"
#include "solver/dem/scene.h"
#include "solver/dem/vtk_writer.h"
#include "solver/probes/probes.h"
#include "solver/program/bed_figures.h"
#include "solver/bed/calibrate.h"
#include "solver/bed/geometry.h"
#include "solver/bed/gradation.h"
#include "solver/bed/sphere_fill.h"
#include "solver/bed/stone.h"
#include "solver/coupling/scene.h"
#include "solver/paper/paper.h"

namespace bedtwin::cli {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct Options {
  std::string out;
  std::vector<std::string> meshes;
  int spheres = 30;
  int resolution = 48;
  bool json_out = false;
  double volume = 0.3;
  std::uint64_t seed = 1;
  std::string curve;
  std::string test;
  bed::CalibrationParams cal;
  int cal_spheres = 30;
  int drops = 40;
  int repose_stones = 400;
  int repose_spheres = 12;
  int repose_heaps = 1;
  std::string preset = "slice";
  std::string params_file, params_out;
  CLI::App* cal_cmd = nullptr;
  // bed build / bed info
  std::string config, bed_dir, program_file;
  double sample_hz = 1000;
  double cycles = -1;
  double deposit_modulus = -1, layer_height = -1;
  int threads = 0;
  bool quiet = false;
  bool fresh = false;
  bool inspect = false;
  CLI::App* build_cmd = nullptr;
  paper::PaperOptions paper;
  bed::StiffenOptions stiffen;
  CLI::App* plan_cmd = nullptr;
};

json read_json_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::invalid_argument("cannot read " + path);
  try {
    return json::parse(f);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(path + ": not JSON: " + e.what());
  }
}

json report_json(const bed::FillReport& r, const bed::StoneMeasures& s) {
  return {{"name", r.name},
          {"spheres", r.spheres},
          {"sieve_size_mm", 1e3 * r.sieve_size},
          {"length_mm", 1e3 * s.length},
          {"width_mm", 1e3 * s.width},
          {"thickness_mm", 1e3 * s.thickness},
          {"elongation", s.elongation},
          {"flatness", s.flatness},
          {"acicular", s.acicular},
          {"laminated", s.laminated},
          {"mesh_volume_m3", r.mesh_volume},
          {"sphere_union_volume_m3", r.union_volume},
          {"volume_error", r.volume_error},
          {"hausdorff_mm", 1e3 * r.hausdorff},
          {"hausdorff_per_sieve_size", r.hausdorff / r.sieve_size},
          {"mean_surface_distance_mm", 1e3 * r.mean_surface_distance},
          {"sphere_radius_mm", {1e3 * r.min_radius, 1e3 * r.max_radius}}};
}

int run_stones(const Options& o) {
  std::vector<bed::TriangleMesh> meshes;
  if (o.meshes.empty()) {
    // The four synthetic templates at the middle of the gradation (40 mm sieve size).
    for (auto p : bed::default_stone_params()) {
      p.sieve_size = 0.040;
      meshes.push_back(bed::synthetic_stone(p));
    }
  } else {
    for (const auto& f : o.meshes) {
      auto m = bed::read_stone_mesh(f);
      m.name = fs::path(f).stem().string();
      meshes.push_back(std::move(m));
    }
  }
  if (!o.out.empty()) fs::create_directories(o.out);
  bed::FillOptions fo;
  fo.spheres = o.spheres;
  fo.resolution = o.resolution;
  json all = json::array();
  if (!o.json_out)
    fmt::print("{:<10} {:>7} {:>9} {:>6} {:>6} {:>11} {:>11} {:>10}\n", "stone", "spheres", "sieve mm", "L/I", "S/I",
               "vol. error", "Hausdorff", "mean dist");
  for (const auto& m : meshes) {
    const auto f = bed::fill_spheres(m, fo);
    const auto s = bed::measure_stone(m);
    json j = report_json(f.report, s);
    if (!o.out.empty()) {
      const fs::path base = fs::path(o.out) / m.name;
      j["files"] = json::array();
      if (o.meshes.empty()) {
        bed::write_obj(m, base.string() + ".obj");
        j["files"].push_back(base.string() + ".obj");
      }
      bed::write_clump_file(f, base.string() + ".clump");
      bed::write_clump_vtu(f, base.string() + "-spheres.vtu");
      j["files"].push_back(base.string() + ".clump");
      j["files"].push_back(base.string() + "-spheres.vtu");
    }
    if (!o.json_out)
      fmt::print("{:<10} {:>7} {:>9.1f} {:>6.2f} {:>6.2f} {:>10.1f}% {:>8.1f} mm {:>7.2f} mm\n", m.name, f.report.spheres,
                 1e3 * f.report.sieve_size, s.elongation, s.flatness, 100 * f.report.volume_error, 1e3 * f.report.hausdorff,
                 1e3 * f.report.mean_surface_distance);
    all.push_back(j);
  }
  if (o.json_out) std::cout << json{{"stones", all}}.dump(2) << "\n";
  return 0;
}

int run_gradation(const Options& o) {
  bed::SieveCurve curve = bed::tbt2140_special();
  if (!o.curve.empty()) {
    std::ifstream f(o.curve);
    if (!f) throw std::invalid_argument("cannot read " + o.curve);
    json j;
    try {
      j = json::parse(f);
    } catch (const json::parse_error& e) {
      throw std::invalid_argument(o.curve + ": not JSON: " + e.what());
    }
    curve = bed::parse_sieve_curve(j, o.curve);
  }
  std::vector<bed::TemplateSize> t;
  for (const auto& p : bed::default_stone_params()) {
    const auto m = bed::synthetic_stone(p);
    t.push_back({bed::mesh_mass_properties(m).volume, bed::measure_stone(m).sieve_size});
  }
  dem::Rng rng(o.seed);
  const auto s = bed::sample_gradation(curve, t, o.volume, rng);
  const json j = bed::to_json(curve, s);
  if (o.json_out) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  fmt::print("{}\n{} stones, {:.4f} m³ of stone\n\n{:>9} {:>9} {:>10} {:>12}\n", curve.name, s.stones.size(), s.total_volume,
             "sieve mm", "target %", "achieved %", "band %");
  for (const auto& r : j["sieves"])
    fmt::print("{:>9.1f} {:>9.1f} {:>10.1f} {:>12}\n", r["sieve_mm"].get<double>(), r["target_percent"].get<double>(),
               r["achieved_percent"].get<double>(),
               r.contains("band_percent") ? fmt::format("{:.0f}–{:.0f}", r["band_percent"][0].get<double>(), r["band_percent"][1].get<double>()) : "");
  fmt::print("\nlargest deviation {:.2f} percentage points; {}\n", 100 * s.max_deviation,
             s.within_band ? "inside the standard's band" : "OUTSIDE the standard's band");
  return 0;
}

void print_result(const bed::CalibrationResult& r) {
  fmt::print("{:<7} {:<58} {:>9.4g} (±{:.2g}) {:<3} target {:>7.4g} ± {:<6.3g} {:>4}  ({} trials, {:.1f} s)\n", r.test, r.quantity,
             r.value, r.std_error, r.unit, r.target, r.tolerance, r.pass ? "pass" : "FAIL", r.trials.size(), r.wall_s);
}

int run_calibrate(Options o) {
  if (!o.params_file.empty()) {
    // The file first, then whatever was given on the command line on top.
    const auto cli = o.cal;
    o.cal = bed::calibration_params_from_json(read_json_file(o.params_file), o.params_file);
    if (o.cal_cmd->count("--mu-s")) o.cal.sliding_friction = cli.sliding_friction;
    if (o.cal_cmd->count("--e")) o.cal.restitution = cli.restitution;
    if (o.cal_cmd->count("--mu-r")) o.cal.rolling_friction = cli.rolling_friction;
    if (o.cal_cmd->count("--modulus")) o.cal.youngs_modulus = cli.youngs_modulus;
    o.cal.threads = cli.threads;
  }
  const auto stones = bed::calibration_stones(o.cal_spheres);
  std::vector<bed::CalibrationResult> results;
  auto want = [&](const char* t) { return o.test == t || o.test == "all"; };
  if (o.test == "search") {
    const auto fit = bed::calibrate(o.cal, bed::CalibrationTargets{}, stones, true);
    if (!o.params_out.empty()) {
      json out = fit.to_json();
      out.erase("iterations");
      out["stones"] = {{"templates", "the four default template stones (docs/bed.md)"}, {"spheres_per_stone", o.cal_spheres}};
      std::ofstream f(o.params_out);
      f << out.dump(2) << "\n";
      if (!f) throw std::runtime_error("cannot write " + o.params_out);
    }
    if (o.json_out) {
      std::cout << fit.to_json().dump(2) << "\n";
    } else {
      fmt::print("calibrated: mu_s = {:.4f}, e = {:.4f}, mu_r = {:.4f} ({})\n", fit.params.sliding_friction,
                 fit.params.restitution, fit.params.rolling_friction, fit.converged ? "converged" : "NOT converged");
      for (const auto& r : fit.results) print_result(r);
    }
    bool ok = fit.converged;
    for (const auto& r : fit.results) ok = ok && r.pass;
    return ok ? 0 : 1;
  }
  if (want("tilt")) results.push_back(bed::tilt_test(o.cal, stones));
  if (want("drop")) results.push_back(bed::drop_test(o.cal, stones, o.drops));
  if (want("roll")) results.push_back(bed::roll_test(o.cal, stones, 6));
  if (want("repose")) {
    bed::ReposeOptions ro;
    ro.stones = o.repose_stones;
    ro.spheres = o.repose_spheres;
    ro.seed = o.seed;
    ro.heaps = o.repose_heaps;
    results.push_back(bed::repose_test(o.cal, ro));
  }
  bool ok = true;
  for (const auto& r : results) ok = ok && r.pass;
  if (o.json_out) {
    if (results.size() == 1) {
      std::cout << results[0].to_json().dump(2) << "\n";
    } else {
      json a = json::array();
      for (const auto& r : results) a.push_back(r.to_json());
      std::cout << a.dump(2) << "\n";
    }
  } else {
    for (const auto& r : results) print_result(r);
  }
  return ok ? 0 : 1;
}

int run_plan(const Options& o) {
  std::vector<bed::TemplateSize> t;
  for (const auto& p : bed::default_stone_params()) {
    const auto m = bed::synthetic_stone(p);
    t.push_back({bed::mesh_mass_properties(m).volume, bed::measure_stone(m).sieve_size});
  }
  bed::PlanOptions po;  // the builder's spheres per stone and sphere floor unless --spheres says
  if (o.plan_cmd && o.plan_cmd->count("--spheres")) po.spheres_per_stone = o.spheres;
  po.seed = o.seed;
  const bed::CrossSection xs;
  std::vector<std::string> names = o.preset == "all" ? bed::bed_preset_names() : std::vector<std::string>{o.preset};
  json all = json::array();
  for (const auto& n : names) {
    const auto plan = bed::plan_bed(bed::bed_preset(n), xs, bed::tbt2140_special(), t, po);
    all.push_back(plan.to_json());
    if (o.json_out) continue;
    fmt::print("{:<7} {}\n  ballast {:.3f} m³ bulk, {:.3f} m³ of stone ({:.0f} kg) at void ratio {:.3f}\n"
               "  {} stones × {} spheres = {:.3g} spheres; smallest sphere {:.1f} mm, step {:.3g} s\n"
               "  {:.1f} s simulated (deposition, {} preload cycles, the program) = {:.3g} sphere-steps\n",
               n, plan.preset.description, plan.bulk_volume, plan.solid_volume, plan.solid_mass, plan.void_ratio,
               plan.stones.stones.size(), plan.spheres_per_stone, plan.spheres, 1e3 * plan.smallest_sphere, plan.time_step,
               plan.simulated_time, po.preload_cycles, plan.sphere_steps);
  }
  if (o.json_out) std::cout << (all.size() == 1 ? all[0] : all).dump(2) << "\n";
  else fmt::print("\nDivide the sphere-steps by the rate of `bedtwin bench dem --case clump-bed` for the wall time.\n");
  return 0;
}

void print_bed(const json& r) {
  const auto& a = r["after_compaction"];
  const auto& b = r["before_compaction"];
  fmt::print("bed {}: {} stones, {} spheres (rained {}, levelled out {}, trimmed {})\n", r["preset"].get<std::string>(),
             r["stones"].get<int>(), r["spheres"].get<int>(), r["rained_stones"].get<double>(), r["levelled_out"].get<double>(),
             r["trimmed_out"].get<double>());
  fmt::print("  gradation of the bed: max deviation {:.2f} percentage points from the target\n", r["max_gradation_deviation_pp"].get<double>());
  // The stones' figure is scaled up from their spheres; where that fills the box it says nothing.
  const auto stones = [](const json& v) {
    return v["solid_stones_m3"].get<double>() < v["volume_m3"].get<double>() ? fmt::format("{:.3f}", v["void_ratio_stones"].get<double>())
                                                                              : std::string("n/a");
  };
  fmt::print("  void ratio in the control volume ({:.4f} m³ under the middle sleeper): stones {} → {} after compaction "
             "(sphere model {:.3f} → {:.3f}; the study: 0.332){}\n",
             a["volume_m3"].get<double>(), stones(b), stones(a), b["void_ratio_spheres"].get<double>(), a["void_ratio_spheres"].get<double>(),
             (stones(a) == "n/a" || stones(b) == "n/a") ? "\n    stones n/a: their spheres, scaled up to each stone's volume, fill the whole box (too few spheres a stone "
                                  "for that estimate; the sphere model's figure stands)"
                                : "");
  fmt::print("  sleeper settlement during the preload {:.2f} mm over {} cycles; {} ballast contacts on the sleeper\n",
             r["sleeper_settlement_mm"].get<double>(), r["preload_cycles"].get<double>(), r["sleeper_contacts"].get<double>());
  fmt::print("  {:.3g} s simulated at dt {:.3g} s, {:.3g} sphere-steps, {:.0f} s wall\n", r["simulated_s"].get<double>(),
             r["time_step_s"].get<double>(), r["sphere_steps"].get<double>(), r["wall_s"].get<double>());
  for (const auto& p : r.value("phases", json::array()))
    fmt::print("    {:<36} {:8.0f} s wall  {:7.3f} s simulated  ({})\n", p["phase"].get<std::string>(), p["wall_s"].get<double>(),
               p["simulated_s"].get<double>(), p.value("build", std::string("build unrecorded")));
  const json builds = r.value("builds", json::array());
  if (builds.size() > 1) {
    std::string list;
    for (const auto& b : builds) list += (list.empty() ? "" : ", ") + b.get<std::string>();
    fmt::print("  computed by more than one program build: {}\n", list);
  }
}

extern "C" void on_stop(int) { dem::request_stop(); }

json to_json_compaction(const bed::CompactionOptions& c) {
  return {{"cycles", c.cycles}, {"frequency_Hz", c.frequency}, {"min_force_N", c.min_force}, {"max_force_N", c.max_force}};
}

// A look at a build in progress: its last resume point as VTU, and where the heap still moves.
int inspect_build(bed::BedBuildOptions bo) {
  bo.inspect_only = true;
  bo.on_progress = nullptr;
  const auto rp = bed::read_resume_point(bo.resume_dir);
  const bed::Bed bed = bed::build_bed(bo);
  const auto& sys = *bed.sys;
  const std::string vtu = bo.resume_dir + "/snapshot.vtu";
  dem::write_particles_vtu(sys, vtu);
  constexpr double kSpeed = 0.05;
  // Moving stones by distance from the track centre line (y) and by height, in 0.25 m and 0.1 m bins.
  std::map<int, std::array<int, 2>> by_y, by_z;
  int moving = 0;
  for (int b = 0; b < sys.body_count(); ++b) {
    const auto& x = sys.body_position(b);
    const bool fast = sys.body_velocity(b).norm() > kSpeed;
    moving += fast;
    auto& cy = by_y[static_cast<int>(std::floor(std::abs(x.y()) / 0.25))];
    auto& cz = by_z[static_cast<int>(std::floor(x.z() / 0.1))];
    ++cy[0], ++cz[0];
    cy[1] += fast, cz[1] += fast;
  }
  fmt::print("resume point: {} ({:.3f} s simulated)\n", rp.detail, rp.simulated_s);
  fmt::print("  {} stones, {} spheres, {} frozen; {} ({:.1f} %) faster than {} m/s\n", sys.body_count(), sys.sphere_count(),
             sys.frozen_count(), moving, 100.0 * moving / std::max(1, sys.body_count()), kSpeed);
  fmt::print("  by |y| (m):");
  for (const auto& [k, c] : by_y) fmt::print("  {:.2f}-{:.2f}: {}/{}", 0.25 * k, 0.25 * (k + 1), c[1], c[0]);
  fmt::print("\n  by z (m):  ");
  for (const auto& [k, c] : by_z) fmt::print("  {:.1f}-{:.1f}: {}/{}", 0.1 * k, 0.1 * (k + 1), c[1], c[0]);
  fmt::print("\n  (moving/all per bin)\n  snapshot: {} (ParaView: spheres with velocity, clump_id{})\n", vtu,
             sys.frozen_count() ? ", frozen" : "");
  return 0;
}

int run_bed_build(const Options& o) {
  bed::BedBuildOptions bo;
  if (!o.config.empty()) bo = bed::bed_build_options_from_json(read_json_file(o.config), o.config);
  auto* b = o.build_cmd;
  if (b->count("--preset")) bo.preset = o.preset;
  if (b->count("--spheres")) bo.spheres_per_stone = o.spheres;
  if (b->count("--seed")) bo.seed = o.seed;
  if (o.cycles >= 0) bo.compaction.cycles = o.cycles;
  if (!o.params_file.empty()) bo.ballast = bed::calibration_params_from_json(read_json_file(o.params_file), o.params_file);
  if (o.deposit_modulus >= 0) bo.deposit_modulus = o.deposit_modulus;
  if (o.layer_height >= 0) bo.layer_height = o.layer_height;
  bo.threads = o.threads;
  // SIGINT/SIGTERM stop the build; its resume points (after every layer, phase and preload
  // cycle) stay in OUT/resume, and the same command continues from the last.
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop);
  bo.should_stop = [] { return dem::stop_requested(); };
  bo.resume_dir = o.out + "/resume";
  const FolderLock lock(o.out);  // two builds never write one folder
  if (o.inspect) {
    if (o.fresh) throw std::invalid_argument("--inspect looks at the resume point --fresh would remove: give one of them");
    return inspect_build(bo);
  }
  if (o.fresh) std::filesystem::remove_all(bo.resume_dir);
  if (!o.quiet)
    bo.on_progress = [](const std::string& phase, double t, const std::string& detail) {
      fmt::print(stderr, "[bed] t = {:.3f} s  {}: {}\n", t, phase, detail);
    };
  bed::Bed bed;
  try {
    bed = bed::build_bed(bo);
  } catch (const bed::BuildStopped& e) {
    const auto rp = bed::read_resume_point(bo.resume_dir);
    if (rp.stage.empty()) fmt::print(stderr, "{}; no resume point yet: the build starts over\n", e.what());
    else fmt::print(stderr, "{}; resumes from '{}' ({:.3f} s simulated): run the same command again\n", e.what(), rp.detail, rp.simulated_s);
    return rp.stage.empty() ? 4 : dem::kExitCheckpointed;
  }
  bed::save_bed(bed, o.out);
  program::write_section_png(bed, o.out + "/section.png");
  std::filesystem::remove_all(bo.resume_dir);  // only now: a kill before this resumes
  const json r = bed.report.to_json();
  if (o.json_out) std::cout << r.dump(2) << "\n";
  else {
    print_bed(r);
    fmt::print("  saved: {}/bed.json, bed.ckpt (restart), bed.vtu and sleeper*.vtu (ParaView), section.png\n", o.out);
  }
  return 0;
}

// A saved bed is written beside and swapped in whole, so its lock lies beside it
// (PARENT/.NAME.lock). `compact` locks the bed it reads (its resume points go there) and --out
// when that is another folder; `stiffen` locks the folder it writes.
bool same_folder(const std::string& a, const std::string& b) {
  std::error_code e1, e2;
  const auto ca = fs::weakly_canonical(a, e1), cb = fs::weakly_canonical(b, e2);
  return !e1 && !e2 ? ca == cb : a == b;
}

struct BedLocks {
  BedLocks(const Options& o, bool lock_source) {
    const bool in_place = o.out.empty() || same_folder(o.out, o.bed_dir);
    if ((lock_source || in_place) && fs::exists(o.bed_dir)) bed.emplace(FolderLock::beside(o.bed_dir));
    if (!in_place) {
      const fs::path parent = fs::path(o.out).lexically_normal().parent_path();
      if (!parent.empty()) fs::create_directories(parent);
      out.emplace(FolderLock::beside(o.out));
    }
  }
  std::optional<FolderLock> bed, out;
};

// Saves a changed bed to --out or over its folder: written beside, then swapped in (an
// interrupted write leaves the old bed whole); prints the report.
void save_bed_in_place(const Options& o, const bed::Bed& bed) {
  namespace fs = std::filesystem;
  fs::path d = fs::path(o.out.empty() ? o.bed_dir : o.out).lexically_normal();
  if (d.filename().empty()) d = d.parent_path();  // "beds/b/": the swap goes beside beds/b
  const std::string dir = d.string(), partial = dir + ".partial", old = dir + ".old";
  fs::remove_all(partial);
  bed::save_bed(bed, partial);
  program::write_section_png(bed, partial + "/section.png");
  fs::remove_all(old);
  if (fs::exists(dir)) fs::rename(dir, old);
  fs::rename(partial, dir);
  fs::remove_all(old);  // with its compact-resume/
  const json r = bed.report.to_json();
  if (o.json_out) std::cout << r.dump(2) << "\n";
  else {
    print_bed(r);
    fmt::print("  saved: {}\n", dir);
  }
}

int run_bed_compact(const Options& o) {
  namespace fs = std::filesystem;
  const BedLocks locks(o, true);
  auto bed = bed::load_bed(o.bed_dir, o.threads);
  bed::CompactionOptions c = bed.options.compaction;
  c.cycles = o.cycles >= 0 ? o.cycles : c.cycles;
  const auto progress = [&](const std::string& phase, double t, const std::string& detail) {
    if (!o.quiet) fmt::print(stderr, "[bed] t = {:.3f} s  {}: {}\n", t, phase, detail);
  };
  // Stopped (SIGINT/SIGTERM), the preload keeps a resume point after every cycle in
  // DIR/compact-resume; the same command continues it (the bed folder is untouched until the end).
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop);
  bed.options.should_stop = [] { return dem::stop_requested(); };
  const std::string resume_dir = o.bed_dir + "/compact-resume";
  if (o.fresh) fs::remove_all(resume_dir);
  const json identity{{"bed", probes::fnv1a_hex(bedtwin::read_file(o.bed_dir + "/bed.json"))}, {"compaction", to_json_compaction(c)}};
  try {
    bed::compact_bed(bed, c, progress, resume_dir, identity);
  } catch (const bed::BuildStopped& e) {
    const auto rp = bed::read_resume_point(resume_dir);
    fmt::print(stderr, "{}; {}\n", e.what(), rp.stage.empty() ? "nothing saved (stopped in the ramp)" : "resumes from '" + rp.detail + "': run the same command again");
    return rp.stage.empty() ? 4 : dem::kExitCheckpointed;
  }
  bed.options.should_stop = nullptr;
  save_bed_in_place(o, bed);
  if (!o.out.empty() && !same_folder(o.out, o.bed_dir)) fs::remove_all(resume_dir);  // the old bed's went with it
  return 0;
}

int run_bed_stiffen(const Options& o) {
  const BedLocks locks(o, false);
  auto bed = bed::load_bed(o.bed_dir, o.threads);
  const auto progress = [&](const std::string& phase, double t, const std::string& detail) {
    if (!o.quiet) fmt::print(stderr, "[bed] t = {:.4f} s  {}: {}\n", t, phase, detail);
  };
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop);
  bed.options.should_stop = [] { return dem::stop_requested(); };
  try {
    bed::stiffen_bed(bed, o.stiffen, progress);
  } catch (const bed::BuildStopped& e) {
    fmt::print(stderr, "{}; the bed is unchanged\n", e.what());
    return 4;
  }
  bed.options.should_stop = nullptr;
  save_bed_in_place(o, bed);
  return 0;
}

int run_bed_program(const Options& o) {
  const FolderLock lock(o.out);
  auto bed = bed::load_bed(o.bed_dir, o.threads);
  const json doc = read_json_file(o.program_file);
  if (doc.contains("type") && !doc.contains("loading"))
    throw std::invalid_argument(o.program_file + ": not a bench program (no \"loading\" object with stages)");
  loading::LoadingProgram program;
  try {
    program = loading::parse_loading(doc.contains("loading") ? doc["loading"] : doc, "loading");
  } catch (const loading::LoadingError& e) {
    throw std::invalid_argument(o.program_file + ": " + e.what());
  }
  probes::BedRunOptions ro;
  ro.sample_hz = o.sample_hz;
  double last = -1;
  if (!o.quiet)
    ro.on_progress = [&](double t, double d) {
      if (t - last >= 0.05 || t >= d) {
        fmt::print(stderr, "[run] {:.3f} of {:.3f} s\n", t, d);
        last = t;
      }
    };
  probes::BedRun run;
  try {
    run = probes::run_program_on_bed(bed, program, o.bed_dir, ro);
  } catch (const loading::LoadingError& e) {
    throw std::invalid_argument(o.program_file + ": " + e.field() + ": " + e.what());
  }
  probes::write_bed_run(run, o.out);
  program::write_run_png(run, o.out + "/series.png");
  const auto& s = run.summary;
  if (o.json_out) {
    std::cout << s.dump(2) << "\n";
    return 0;
  }
  fmt::print("program on bed {} ({} stones, {} preload cycles): {:.3f} s simulated in {:.0f} s\n", o.bed_dir,
             s["bed"]["stones"].get<int>(), s["bed"]["preload_cycles"].get<double>(), s["simulated_s"].get<double>(), s["wall_s"].get<double>());
  for (const auto& x : s["sleepers"])
    fmt::print("  sleeper {}: settlement {:.3f} mm, contacts max {} mean {:.1f}, peak acceleration {:.3g} m/s², mean reaction {:.2f} kN\n",
               x["sleeper"].get<int>(), x["settlement_mm"].get<double>(), x["contacts_max"].get<double>(), x["contacts_mean"].get<double>(),
               x["peak_acceleration_m_per_s2"].get<double>(), x["mean_reaction_kN"].get<double>());
  for (const auto& x : s["points"])
    fmt::print("  point {} ({:.0f} mm below sleeper {}, {} stones): peak acceleration {:.3g} m/s², max displacement {:.3f} mm\n",
               x["point"].get<std::string>(), x["depth_mm"].get<double>(), x["sleeper"].get<int>(), x["stones"].get<std::size_t>(),
               x["peak_acceleration_m_per_s2"].get<double>(), x["max_displacement_mm"].get<double>());
  fmt::print("  written: {}/series.csv, {}/summary.json, {}/series.png\n", o.out, o.out, o.out);
  return 0;
}

int run_paper(Options& o) {
  paper::PaperOptions& po = o.paper;
  po.bed_dir = o.bed_dir;
  po.out_dir = o.out;
  po.threads = o.threads;
  po.fresh = o.fresh;
  const FolderLock lock(o.out);  // two reports never write one folder
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop);
  po.should_stop = [] { return dem::stop_requested(); };
  double last = -1;
  std::string last_case;
  if (!o.quiet)
    po.on_progress = [&](const std::string& name, int k, int n, double t, double d) {
      if (name != last_case || t - last >= std::min(0.25, d / 10) || t >= d) {  // a tenth of a short case
        fmt::print(stderr, "[paper] case {}/{} {}: {:.2f} of {:.2f} s\n", k, n, name, t, d);
        last = t;
        last_case = name;
      }
    };
  json r;
  try {
    r = paper::run_paper(po);
  } catch (const coupling::CoupledRunStopped& e) {
    fmt::print(stderr, "[paper] stopped ({}); the same command continues\n", e.what());
    return 3;
  }
  if (o.json_out) {
    std::cout << r.dump(2) << "\n";
    return 0;
  }
  fmt::print("the study's cases on {} (load factor {:.4g}, {} cycles at {} Hz)\n", o.bed_dir, r["load_scale"].get<double>(),
             r["cycles"].get<double>(), r["frequency_Hz"].get<double>());
  if (r.contains("beds")) fmt::print("  figures: means over {} packings of the bed (each bed's in the report)\n", r["beds"].get<int>());
  for (const auto& c : r["cases"]) {
    if (c["error"].is_string()) {
      fmt::print("  {:<12} FAILED: {}\n", c["name"].get<std::string>(), c["error"].get<std::string>());
      continue;
    }
    fmt::print("  {:<12} settlement {:.3f} mm, contacts max {:.4g} mean {:.1f}, sleeper peak acceleration {:.3g} m/s²\n", c["name"].get<std::string>(),
               c["settlement_mm"].get<double>(), c["contacts_max"].get<double>(), c["contacts_mean"].get<double>(),
               c["sleeper_peak_acceleration_m_s2"].get<double>());
  }
  for (const auto& f : r["findings"])
    fmt::print("  {}: {}\n", f["finding"].get<std::string>(),
               f.contains("recorded") && !f["recorded"].get<bool>() ? "not recorded in these cases"
               : !f.value("tested", true)                            ? "not tested (one load level)"
               : f["reproduced"].get<bool>()                         ? "reproduced"
                                                                     : "NOT reproduced");
  fmt::print("  report: {}\n", r["report"].get<std::string>());
  return 0;
}

int run_bed_info(const Options& o) {
  const auto bed = bed::load_bed(o.bed_dir, o.threads);
  // Measured again on the loaded state: the saved report and the checkpoint must agree.
  const auto v = bed::void_ratio_in_box(*bed.sys, bed.control_volume, bed.report.after_compaction.cell > 0 ? bed.report.after_compaction.cell : 0.003,
                                        bed.stone_factor);
  const json saved = read_json_file(o.bed_dir + "/bed.json");
  json out = saved["report"];
  out["reloaded_void_ratio_stones"] = v.void_ratio_stones;
  out["reloaded_void_ratio_stones_resolved"] = v.stones_resolved();
  out["reloaded_void_ratio_spheres"] = v.void_ratio_spheres;
  out["reloaded_stones"] = bed.sys->body_count();
  if (o.json_out) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  print_bed(saved["report"]);
  fmt::print("  reloaded from the checkpoint: {} stones, void ratio (stones) {}, (sphere model) {:.3f}\n", bed.sys->body_count(),
             v.stones_resolved() ? fmt::format("{:.3f}", v.void_ratio_stones) : std::string("n/a"), v.void_ratio_spheres);
  return 0;
}

}  // namespace

std::function<int()> add_bed_commands(CLI::App& app) {
  auto o = std::make_shared<Options>();
  auto* stones = app.add_subcommand("stones", "Ballast templates: stone meshes filled with spheres, with volume and surface errors (docs/bed.md)");
  stones->add_option("--mesh", o->meshes, "Stone meshes (STL, OBJ, PLY) to fill instead of the four synthetic templates");
  stones->add_option("--spheres", o->spheres, "Spheres per stone")->check(CLI::Range(1, 1000))->capture_default_str();
  stones->add_option("--resolution", o->resolution, "Voxels along the longest extent")->check(CLI::Range(8, 256))->capture_default_str();
  stones->add_option("--out", o->out, "Write NAME.obj (synthetic ones), NAME.clump (x y z r) and NAME-spheres.vtu (ParaView) here");
  stones->add_flag("--json", o->json_out, "Print one JSON object");
  auto* grad = app.add_subcommand("gradation", "Draw stone sizes for a sieve curve and compare the achieved curve with the target");
  grad->add_option("--volume", o->volume, "Solid volume of stone to draw, m³")->check(CLI::Range(1e-6, 1e3))->capture_default_str();
  grad->add_option("--seed", o->seed, "Random seed")->capture_default_str();
  grad->add_option("--curve", o->curve, "Sieve curve JSON {sieves_mm, passing_percent} (default: TB/T 2140-2008 special grade)");
  grad->add_flag("--json", o->json_out, "Print one JSON object");
  auto* cal = app.add_subcommand("calibrate", "Calibration virtual tests on the template stones (tilt, drop, roll, repose), or the search that meets their targets");
  cal->add_option("test", o->test, "tilt, drop, roll, repose, all, or search")->required()->check(CLI::IsMember({"tilt", "drop", "roll", "repose", "all", "search"}));
  cal->add_option("--mu-s", o->cal.sliding_friction, "Sliding friction μ_s")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  cal->add_option("--e", o->cal.restitution, "Restitution e")->check(CLI::Range(0.01, 1.0))->capture_default_str();
  cal->add_option("--mu-r", o->cal.rolling_friction, "Rolling friction μ_r")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  cal->add_option("--modulus", o->cal.youngs_modulus, "Young's modulus of the stones, Pa")->check(CLI::Range(1e6, 1e12))->capture_default_str();
  cal->add_option("--spheres", o->cal_spheres, "Spheres per template stone")->check(CLI::Range(1, 200))->capture_default_str();
  cal->add_option("--drops", o->drops, "Drops in the drop test")->check(CLI::Range(1, 1000))->capture_default_str();
  cal->add_option("--repose-stones", o->repose_stones, "Stones in the repose cylinder")->check(CLI::Range(20, 5000))->capture_default_str();
  cal->add_option("--repose-spheres", o->repose_spheres, "Spheres per stone in the repose test")->check(CLI::Range(1, 200))->capture_default_str();
  cal->add_option("--heaps", o->repose_heaps, "Repose test only: heaps of seeds SEED, SEED+1, ...; the angle is their mean, with its standard error")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cal->add_option("--seed", o->seed, "Random seed of the repose test's stones (sizes, templates, orientations)")->capture_default_str();
  cal->add_option("--threads", o->cal.threads, "Threads (trials run in parallel; results do not depend on it)")->check(CLI::Range(0, 1024));
  cal->add_option("--params", o->params_file, "Parameters from a JSON file (e.g. one written by search --out); flags given override it")->check(CLI::ExistingFile);
  cal->add_option("--out", o->params_out, "search: write the calibrated parameters and the tests' results here");
  cal->add_flag("--json", o->json_out, "Print JSON: {test, value, unit, target, pass, ...}");
  o->cal_cmd = cal;
  auto* bedcmd = app.add_subcommand("bed", "The ballast bed of a preset (full7, bench3, slice)");
  bedcmd->require_subcommand(1);
  auto* plan = bedcmd->add_subcommand("plan", "What a preset holds and costs: volumes, stones, spheres, time step, sphere-steps");
  plan->add_option("--preset", o->preset, "full7, bench3, slice or all")->check(CLI::IsMember({"full7", "bench3", "slice", "all"}))->capture_default_str();
  plan->add_option("--spheres", o->spheres, "Spheres per stone (default 8, the builder's)")->check(CLI::Range(1, 1000));
  o->plan_cmd = plan;
  plan->add_option("--seed", o->seed, "Random seed of the gradation draw")->capture_default_str();
  plan->add_flag("--json", o->json_out, "Print JSON");
  auto* build = bedcmd->add_subcommand("build", "Build a bed: rain, level, place the sleepers, fill cribs and shoulders, trim, compact; save it");
  build->add_option("--config", o->config, "Bed options JSON (preset, section, curve, ballast, spheres_per_stone, compaction, ...)")->check(CLI::ExistingFile);
  build->add_option("--preset", o->preset, "full7, bench3 or slice")->check(CLI::IsMember({"full7", "bench3", "slice"}));
  build->add_option("--spheres", o->spheres, "Spheres per stone (default 8)")->check(CLI::Range(1, 100));
  build->add_option("--cycles", o->cycles, "Compaction preload cycles (default 50, the study's)")->check(CLI::Range(0.0, 1000.0));
  build->add_option("--seed", o->seed, "Random seed");
  build->add_option("--params", o->params_file, "Ballast parameters (a `calibrate search --out` file)")->check(CLI::ExistingFile);
  build->add_option("--threads", o->threads, "Threads (0: all cores; the bed does not depend on it)")->check(CLI::Range(0, 1024));
  build->add_option("--deposit-modulus", o->deposit_modulus,
                    "Rain and settle with stones of this Young's modulus (Pa), then ramp them to their own before the preload (0: their own)")
      ->check(CLI::Range(0.0, 1e12));
  build->add_option("--layer-height", o->layer_height, "Rise of the heap per rained layer, m, above 0.01 and below 1 (default 0.12)");
  build->add_option("--out", o->out, "Folder for bed.json, bed.ckpt, bed.vtu")->required();
  build->add_flag("--fresh", o->fresh, "Start over even if OUT/resume holds a stopped build");
  build->add_flag("--inspect", o->inspect, "Do not build: write the last resume point in OUT/resume as snapshot.vtu and say where the heap still moves");
  build->add_flag("--json", o->json_out, "Print the report as JSON");
  build->add_flag("--quiet", o->quiet, "No progress lines");
  o->build_cmd = build;
  auto* compact = bedcmd->add_subcommand("compact", "Continue the compaction preload of a saved bed (cycles add up) and save it");
  compact->add_option("dir", o->bed_dir, "Bed folder")->required()->check(CLI::ExistingDirectory);
  compact->add_option("--cycles", o->cycles, "Preload cycles to add (default: the bed's own setting)")->check(CLI::Range(0.0, 1000.0));
  compact->add_option("--out", o->out, "Save here instead of in place");
  compact->add_option("--threads", o->threads, "Threads (0: all cores)")->check(CLI::Range(0, 1024));
  compact->add_flag("--fresh", o->fresh, "Start the cycles over even if DIR/compact-resume holds a stopped preload");
  compact->add_flag("--json", o->json_out, "Print the report as JSON");
  compact->add_flag("--quiet", o->quiet, "No progress lines");
  auto* stiff = bedcmd->add_subcommand("stiffen", "Ramp a saved bed's stones to another Young's modulus (time step scaled with it), settle, and save it");
  stiff->add_option("dir", o->bed_dir, "Bed folder")->required()->check(CLI::ExistingDirectory);
  stiff->add_option("--modulus", o->stiffen.youngs_modulus, "The stones' new Young's modulus, Pa")->check(CLI::Range(1e6, 1e12))->capture_default_str();
  stiff->add_option("--ramp", o->stiffen.ramp_s, "Ramp time, s (the modulus changes in equal ratios)")->check(CLI::Range(1e-4, 2.0))->capture_default_str();
  stiff->add_option("--stages", o->stiffen.stages, "Steps of the ramp")->check(CLI::Range(1, 1000))->capture_default_str();
  stiff->add_option("--settle", o->stiffen.settle_s, "Rest at the new modulus, s")->check(CLI::Range(0.0, 5.0))->capture_default_str();
  stiff->add_option("--out", o->out, "Save here instead of in place");
  stiff->add_option("--threads", o->threads, "Threads (0: all cores)")->check(CLI::Range(0, 1024));
  stiff->add_flag("--json", o->json_out, "Print the report as JSON");
  stiff->add_flag("--quiet", o->quiet, "No progress lines");
  auto* brun = bedcmd->add_subcommand("run", "Run a loading program on a saved bed (rigid sleepers) with the study's probes");
  brun->add_option("dir", o->bed_dir, "Bed folder")->required()->check(CLI::ExistingDirectory);
  brun->add_option("--program", o->program_file, "Bench program JSON (its \"loading\" object) or a loading object")->required()->check(CLI::ExistingFile);
  brun->add_option("--out", o->out, "Folder for series.csv and summary.json")->required();
  brun->add_option("--sample-hz", o->sample_hz, "Series sampling rate")->check(CLI::Range(1.0, 1e6))->capture_default_str();
  brun->add_option("--threads", o->threads, "Threads (0: all cores)")->check(CLI::Range(0, 1024));
  brun->add_flag("--json", o->json_out, "Print the summary as JSON");
  brun->add_flag("--quiet", o->quiet, "No progress lines");
  auto* info = bedcmd->add_subcommand("info", "Load a saved bed, check it against its report and print it");
  info->add_option("dir", o->bed_dir, "Bed folder")->required()->check(CLI::ExistingDirectory);
  info->add_option("--threads", o->threads, "Threads")->check(CLI::Range(0, 1024));
  info->add_flag("--json", o->json_out, "Print JSON");
  auto* pap = app.add_subcommand("paper", "The study's six cases (15/20/25 MPa, with and without USP) on a saved bed, and the report against the study (docs/paper.md)");
  pap->add_option("--bed", o->bed_dir, "Bed folder (bedtwin bed build --out)")->required()->check(CLI::ExistingDirectory);
  pap->add_option("--out", o->out, "Folder for cases/, report.md, plots/, paper.json")->required();
  pap->add_option("--replicas", o->paper.replicas,
                  "Other packings of the bed (built with its options and another --seed): the cases run on each too, and the figures and "
                  "findings are the means over all the beds")
      ->check(CLI::ExistingDirectory);
  pap->add_option("--pressures", o->paper.pressures_MPa, "Oil pressures, MPa")->capture_default_str();
  pap->add_option("--cycles", o->paper.cycles, "Load cycles per case")->check(CLI::Range(0.01, 1000.0))->capture_default_str();
  pap->add_option("--frequency", o->paper.frequency_Hz, "Loading frequency, Hz")->check(CLI::Range(0.01, 30.0))->capture_default_str();
  pap->add_option("--pad-model", o->paper.pad_model, "The USP: springs (the study's joint) or hex8 (bonded)")->check(CLI::IsMember({"springs", "hex8"}))->capture_default_str();
  pap->add_option("--substeps", o->paper.substeps, "DEM steps per MFBD step")->check(CLI::Range(1, 100))->capture_default_str();
  pap->add_option("--element-d50", o->paper.element_d50, "No element of the sleeper's base (and its pad) longer or wider than this × the bed's median stone size; 0: the sleeper's own mesh rule; a sprung pad meshed finer than half a median stone is refused (it chatters)")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  pap->add_option("--sample-hz", o->paper.sample_hz, "Series sampling rate")->check(CLI::Range(1.0, 1e6))->capture_default_str();
  pap->add_option("--accel-lowpass", o->paper.accel_lowpass_Hz, "Low-pass (Hz) on the monitoring points' accelerations before their peaks; 0: unfiltered")->check(CLI::Range(0.0, 1e5))->capture_default_str();
  pap->add_option("--threads", o->threads, "DEM threads (0: all cores; results do not depend on it)")->check(CLI::Range(0, 1024));
  pap->add_flag("--fresh", o->fresh, "Run every case again (otherwise finished cases of the same scene are kept, stopped ones continue)");
  pap->add_flag("--json", o->json_out, "Print paper.json");
  pap->add_flag("--quiet", o->quiet, "No progress lines");
  return [=]() -> int {
    if (*pap) return run_paper(*o);
    if (*plan) return run_plan(*o);
    if (*build) return run_bed_build(*o);
    if (*info) return run_bed_info(*o);
    if (*compact) return run_bed_compact(*o);
    if (*stiff) return run_bed_stiffen(*o);
    if (*brun) return run_bed_program(*o);
    if (*cal) return run_calibrate(*o);
    if (*stones) return run_stones(*o);
    if (*grad) return run_gradation(*o);
    return -1;
  };
}

}  // namespace bedtwin::cli
