// bedtwin: the command-line tool. Local: dem, run, couple, verify, bench, synth-bench, compare,
// diagnose. Client of bedtwin-server:
// submit, jobs, status, cancel, results, import, measurements.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <fmt/core.h>
#include <iostream>
#include <nlohmann/json.hpp>

#include "bedtwin/version.h"
#include "clients/cli/analysis_cmds.h"
#include "clients/cli/bed_cmds.h"
#include "clients/cli/remote.h"
#include "solver/program/program.h"
#include "solver/coupling/scene.h"
#include "solver/common/folder_lock.h"
#include "solver/dem/resume_journal.h"
#include "solver/dem/bench_cases.h"
#include "solver/dem/scene.h"
#include "solver/verify/report.h"
#include "solver/dem/verification.h"
#include "analysis/plot.h"
#include "solver/common/atomic_file.h"

namespace {

using nlohmann::json;

extern "C" void on_stop_signal(int) { bedtwin::dem::request_stop(); }

int cmd_dem(const std::string& scene, const bedtwin::dem::SceneRunOptions& o, bool as_json) {
  // SIGTERM, SIGINT and SIGUSR1 write a checkpoint and stop with exit status 3.
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop_signal);
  const auto s = bedtwin::dem::run_scene_file(scene, o);
  if (s.checkpointed) {
    std::cerr << "bedtwin: stopped at step " << s.steps << "; checkpoint written to " << s.checkpoint
              << " (continue with --restart " << s.checkpoint << ")\n";
    if (as_json) std::cout << json{{"checkpointed", true}, {"checkpoint", s.checkpoint}, {"steps", s.steps}}.dump(2) << "\n";
    return bedtwin::dem::kExitCheckpointed;
  }
  if (as_json) {
    json j = bedtwin::dem::summary_figures(s);
    j["scene"] = s.name;
    j["wall_s"] = s.wall_s;
    j["out_dir"] = s.out_dir;
    j["files"] = s.files;
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  fmt::print("scene            {}\n", s.name);
  fmt::print("bodies / spheres {} / {}\n", s.bodies, s.spheres);
  fmt::print("time step        {:.3g} s = {:.1f} % of the Rayleigh step {:.3g} s\n", s.dt,
             100.0 * s.dt / s.rayleigh_dt, s.rayleigh_dt);
  fmt::print("simulated        {} steps, {:.4g} s in {:.2f} s wall ({:.3g} sphere-steps/s)\n", s.steps,
             s.sim_time, s.wall_s, s.spheres * static_cast<double>(s.steps) / s.wall_s);
  fmt::print("kinetic energy   {:.4g} J (dissipated {:.4g} J)\n",
             s.energy.kinetic_translational + s.energy.kinetic_rotational, s.energy.dissipated);
  fmt::print("contacts         {:.2f} per sphere, max overlap {:.2f} % of radius\n",
             s.contacts.mean_contacts_per_sphere, 100.0 * s.contacts.max_overlap_fraction);
  if (s.surface_angle) {
    if (s.surface_angle_samples > 0)
      fmt::print("surface angle    {:.1f}° ± {:.1f}° (mean and spread of {} samples over the run's second half; surface_angle.csv)\n",
                 s.surface_angle_mean_deg, s.surface_angle_sd_deg, s.surface_angle_samples);
    else
      fmt::print("surface angle    none: no sample of the second half had three bins of surface to fit\n");
  }
  fmt::print("output           {} ({} files; open particles.pvd / contacts.pvd in ParaView)\n",
             s.out_dir, s.files.size());
  return 0;
}

// The worker: one program into one run folder (the server's local executor runs this too).
int cmd_run(const std::string& file, bedtwin::program::WorkerOptions o, bool events) {
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop_signal);
  json program;
  {
    std::ifstream in(file);
    if (!in) {
      std::cerr << "bedtwin: cannot open program file '" << file << "'\n";
      return bedtwin::program::kExitInvalid;
    }
    try {
      program = json::parse(in);
    } catch (const json::parse_error& e) {
      std::cerr << "bedtwin: program file '" << file << "' is not JSON: " << e.what() << "\n";
      return bedtwin::program::kExitInvalid;
    }
  }
  const bool tty = isatty(STDERR_FILENO) != 0;
  o.emit = [&](const json& ev) {
    if (events) {
      std::cout << ev.dump() << "\n" << std::flush;
      return;
    }
    const std::string kind = ev.value("event", "");
    if (kind == "started")
      fmt::print(stderr, "{} '{}': {} spheres in {} bodies, {} steps of {:.3g} s{}\n", ev["type"].get<std::string>(),
                 ev["name"].get<std::string>(), ev["spheres"].get<int>(), ev["bodies"].get<int>(),
                 ev["total"].get<long long>(), ev["dt"].get<double>(), ev["resumed"].get<bool>() ? " (resumed)" : "");
    else if (kind == "progress")
      fmt::print(stderr, "{}step {}/{} ({:.1f} %), t = {:.4g} s{}", tty ? "\r" : "", ev["step"].get<long long>(),
                 ev["total"].get<long long>(), ev["percent"].get<double>(), ev["sim_time"].get<double>(), tty ? "\033[K" : "\n");
    else if (kind == "checkpointed")
      fmt::print(stderr, "\nstopped {}; checkpoint written; run the same command again to continue\n",
                 ev.contains("message") ? "(" + ev["message"].get<std::string>() + ")" : "at step " + std::to_string(ev.value("step", 0LL)));
    else if (kind == "stopped")
      fmt::print(stderr, "\nstopped: {}\n", ev.value("message", std::string("no checkpoint")));
    else if (kind == "error")
      fmt::print(stderr, "\nbedtwin: error: {}\n", ev["message"].get<std::string>());
    else if (kind == "done")
      std::cout << (tty ? "\n" : "") << ev["summary"].dump(2) << "\n";
  };
  return bedtwin::program::run_worker(program, o);
}

int cmd_couple(const std::string& file, const std::string& out, int threads, bool quiet, bool as_json, bool fresh) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument("cannot open scene file '" + file + "'");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument("scene file '" + file + "' is not JSON: " + e.what());
  }
  bedtwin::coupling::CoupledRunOptions o;
  o.out_dir = out;
  o.threads = threads;
  // SIGTERM, SIGINT and SIGUSR1 save the run's state in OUT (resume.json) and stop with exit
  // status 3; the same command continues it (--fresh starts over).
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_stop_signal);
  o.should_stop = [] { return bedtwin::dem::stop_requested(); };
  o.resume_dir = out;
  const bedtwin::FolderLock lock(out);  // two runs never write one folder
  if (fresh) bedtwin::dem::clear_resume_points(out);
  const bool tty = isatty(STDERR_FILENO) != 0;
  auto last = std::chrono::steady_clock::now();
  if (!quiet)
    o.on_progress = [&](std::int64_t k, std::int64_t total, double t, const char* phase) {
      const auto now = std::chrono::steady_clock::now();
      if (k < total && now - last < std::chrono::milliseconds(tty ? 200 : 5000)) return;
      last = now;
      fmt::print(stderr, "{}{} {}/{} ({:.1f} %), t = {:.4g} s{}", tty ? "\r" : "", phase, k, total, 100.0 * k / total, t,
                 tty ? "\033[K" : "\n");
      if (tty && k == total) fmt::print(stderr, "\n");
    };
  std::vector<std::string> told;  // the set-up's warnings, printed before the run
  o.on_warning = [&](const std::string& w) {
    fmt::print(stderr, "bedtwin: warning: {}\n", w);
    told.push_back(w);
  };
  bedtwin::coupling::CoupledSummary s;
  try {
    s = bedtwin::coupling::run_coupled_scene(doc, ".", o);
  } catch (const bedtwin::coupling::CoupledRunStopped& e) {
    const auto rp = bedtwin::dem::read_resume_point(out);
    fmt::print(stderr, "\n{}; {}\n", e.what(), rp.stage.empty() ? "nothing saved" : "saved (" + rp.detail + "): run the same command again to continue");
    return rp.stage.empty() ? 4 : bedtwin::dem::kExitCheckpointed;
  }
  for (const auto& w : s.warnings())
    if (std::find(told.begin(), told.end(), w) == told.end()) fmt::print(stderr, "bedtwin: warning: {}\n", w);
  if (as_json) {
    std::cout << s.to_json().dump(2) << "\n";
    return 0;
  }
  const json j = s.to_json();
  fmt::print("coupled scene    {}\n", s.name);
  fmt::print("bed              {} spheres in {} bodies, settled {} steps\n", s.spheres, s.bodies, s.settle_steps);
  const double main_gap = s.sleepers.is_array() && !s.sleepers.empty() ? s.sleepers[0].value("hanging_gap_m", 0.0) : 0.0;
  fmt::print("sleeper          {} nodes, {} hex8 elements, {:.1f} kg{}{}\n", s.fe_nodes, s.fe_elements, s.sleeper_mass,
             s.mfbd_modes > 0 ? fmt::format("; reduced to {} modes (to {:.0f} Hz) with a static correction", s.mfbd_modes, s.mfbd_highest_mode_hz)
                              : std::string(),
             main_gap > 0 ? fmt::format("; hung {:.3g} mm above the bed", 1e3 * main_gap) : std::string());
  fmt::print("coupling         {} MFBD steps of {:.3g} s, {} DEM steps each ({:.3g} s)\n", s.coupling_steps, s.fe_dt, s.substeps, s.dem_dt);
  if (s.rails.is_object())
    fmt::print("rails            {} over {} sleepers, {:.3g} m, {} elements, {:.1f} kg, pads {:.3g} N/m\n", s.rails.value("rails", 0),
               s.rails["seats_on"].size(), s.rails.value("length_m", 0.0), s.rails.value("elements", 0), s.rails.value("mass_kg", 0.0),
               s.rails["pad"].value("stiffness_N_per_m", 0.0));
  fmt::print("settlement       {:.4g} mm at t = {:.4g} s; peak sleeper acceleration {:.4g} m/s^2\n", 1e3 * s.final_settlement,
             s.sim_time, s.peak_acceleration);
  fmt::print("bed reaction     mean {:.4g} N for a mean load of {:.4g} N (plus the sleeper's weight {:.4g} N)\n", s.mean_reaction,
             s.mean_load, 9.81 * s.sleeper_mass);
  fmt::print("interface work   DEM side {:.4g} J, MFBD side {:.4g} J\n", s.work_dem, s.work_fe);
  if (s.sleepers.is_array() && s.sleepers.size() > 1)
    for (const auto& sl : s.sleepers)
      fmt::print("sleeper {:<8} settlement {:.4g} mm, peak acceleration {:.4g} m/s^2, mean reaction {:.4g} N for {:.4g} N{}\n",
                 sl.value("sleeper", 0), 1e3 * sl.value("final_settlement_m", 0.0), sl.value("peak_acceleration_m_s2", 0.0),
                 sl.value("mean_bed_reaction_N", 0.0), sl.value("mean_load_N", 0.0),
                 (sl.contains("mean_rail_seat_force_N") ? fmt::format(" and {:.4g} N from the rails", sl.value("mean_rail_seat_force_N", 0.0)) : std::string()) +
                     (sl.value("hanging_gap_m", 0.0) > 0 ? fmt::format(", hung {:.3g} mm above the bed", 1e3 * sl.value("hanging_gap_m", 0.0)) : std::string()) +
                     (sl.value("main", false) ? " (main)" : ""));
  fmt::print("wall time        DEM {:.2f} s, MFBD {:.2f} s, coupling {:.2f} s ({:.1f} % MFBD + coupling)\n", s.wall_dem, s.wall_fe,
             s.wall_transfer, 100.0 * j["wall_split"]["mfbd_and_coupling_fraction"].get<double>());
  fmt::print("output           {} (open sleeper.pvd{} and particles.pvd in ParaView)\n", out,
             s.sleepers.is_array() && s.sleepers.size() > 1 ? ", the other sleepers' sleeper<N>.pvd" : "");
  return 0;
}

// The rebound curves of the Chung & Ooi sweeps: DIR/chung-ooi.png (one panel per test, the
// reference as lines and the DEM as dots) and DIR/chung-ooi.csv (every point).
void write_impact_plots(const std::string& dir) {
  namespace an = bedtwin::analysis;
  const auto curves = bedtwin::dem::chung_ooi_curves();
  std::filesystem::create_directories(dir);
  std::string csv = "test,material,source,incident_slip_over_normal,rebound_slip_over_normal\n";
  std::vector<an::PlotPanel> panels;
  const std::array<std::array<double, 3>, 2> colours{an::kBaseColour, an::kExtendedColour};
  for (const auto& c : curves) {
    if (panels.empty() || panels.back().title.rfind(c.test, 0) != 0) {
      an::PlotPanel p;
      p.title = c.test + ": " + c.what;
      p.xlabel = "slip of the contact point before / approach speed, v_t / v_n";
      p.ylabel = "after: v_t' / v_n'";
      p.logx = true;
      panels.push_back(std::move(p));
    }
    auto& p = panels.back();
    const auto colour = colours[(p.series.size() / 2) % 2];
    an::PlotSeries ref{c.material + ", continuous-time solution", c.reference_x, c.reference_y, colour, 1.4, false};
    an::PlotSeries dem{c.material + ", DEM", c.dem_x, c.dem_y, colour, 1.0, false};
    dem.marker = 3.5;
    p.series.push_back(std::move(ref));
    p.series.push_back(std::move(dem));
    for (std::size_t k = 0; k < c.reference_x.size(); ++k)
      csv += fmt::format("{},{},reference,{:.9g},{:.9g}\n", c.test, c.material, c.reference_x[k], c.reference_y[k]);
    for (std::size_t k = 0; k < c.dem_x.size(); ++k)
      csv += fmt::format("{},{},dem,{:.9g},{:.9g}\n", c.test, c.material, c.dem_x[k], c.dem_y[k]);
  }
  const std::string png = (std::filesystem::path(dir) / "chung-ooi.png").string();
  an::write_plot_png(png, panels, 960, 300);
  bedtwin::write_file_atomic((std::filesystem::path(dir) / "chung-ooi.csv").string(), csv);
  std::cerr << "rebound curves: " << png << " and chung-ooi.csv\n";
}

int cmd_verify(const std::string& filter, bool as_json, const std::string& plots) {
  if (!plots.empty()) write_impact_plots(plots);
  const auto results = bedtwin::verify::run(filter);
  int failed = 0;
  json arr = json::array();
  for (const auto& r : results) {
    if (!r.pass) ++failed;
    arr.push_back({{"name", r.name},
                   {"reference", r.reference},
                   {"reference_value", r.reference_value},
                   {"value", r.value},
                   {"tolerance", r.tolerance},
                   {"tolerance_kind", r.absolute ? "absolute" : "relative"},
                   {"unit", r.unit},
                   {"pass", r.pass}});
  }
  if (as_json) {
    std::cout << arr.dump(2) << "\n";
  } else {
    for (const auto& r : results)
      fmt::print("{:<4} {:<48} value {:<13.7g} reference {:<13.7g} tol {}{:g} {}\n    {}\n",
                 r.pass ? "PASS" : "FAIL", r.name, r.value, r.reference_value,
                 r.absolute ? "±" : "rel ", r.tolerance, r.unit, r.reference);
    fmt::print("{} cases, {} passed, {} failed\n", results.size(), results.size() - failed, failed);
  }
  if (results.empty()) {
    std::cerr << "no verification case matches '" << filter << "'\n";
    return 2;
  }
  return failed == 0 ? 0 : 1;
}

int cmd_bench(const bedtwin::dem::BenchOptions& o, bool as_json) {
  const auto r = bedtwin::dem::run_bench(o);
  json j{{"case", r.case_name},
         {"spheres", r.spheres},
         {"steps", r.steps},
         {"wall_s", r.wall_s},
         {"sphere_steps_per_s", r.sphere_steps_per_s},
         {"threads", r.threads},
         {"contacts_per_sphere", r.contacts_per_sphere},
         {"neighbour_pairs_per_sphere", r.neighbour_pairs_per_sphere},
         {"rebuilds", r.rebuilds},
         {"settle_steps", r.settle_steps},
         {"settle_wall_s", r.settle_wall_s},
         {"kinetic_energy_after_settle_J", r.kinetic_energy_J},
         {"bed_height_m", r.bed_height_m},
         {"bed_from_cache", r.bed_from_cache}};
  if (r.threads > 1) {
    j["thread_round_trip_before_ns"] = r.round_trip_before_ns;
    j["thread_round_trip_after_ns"] = r.round_trip_after_ns;
  }
  if (r.clumps > 0) {
    j["clumps"] = r.clumps;
    j["clump_steps_per_s"] = r.clump_steps_per_s;
  }
  if (as_json) {
    std::cout << j.dump() << "\n";
  } else {
    fmt::print("{}: {} spheres x {} steps in {:.2f} s on {} thread(s) = {:.3g} sphere-steps/s, "
               "{:.2f} contacts per sphere, {} neighbour-list rebuilds\n",
               r.case_name, r.spheres, r.steps, r.wall_s, r.threads, r.sphere_steps_per_s,
               r.contacts_per_sphere, r.rebuilds);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"BedTwin: digital twin of a railway ballast-bed test bench"};
  app.set_version_flag("--version", std::string("bedtwin ") + bedtwin::dem::build_id());  // version+commit[+dirty.hash]
  app.require_subcommand(1);

  auto* dem = app.add_subcommand("dem", "Run a plain DEM scene (docs/scene-format.md)");
  std::string scene;
  bedtwin::dem::SceneRunOptions dem_opts;
  bool dem_json = false;
  dem->add_option("scene", scene, "Scene file (JSON)")->required()->check(CLI::ExistingFile);
  dem->add_option("--out", dem_opts.out_dir, "Output folder (default: the scene's output.dir)");
  dem->add_option("--threads", dem_opts.threads, "Threads (default: the scene's, else all cores)")->check(CLI::Range(1, 1024));
  dem->add_option("--steps", dem_opts.steps, "Override the number of steps")->check(CLI::Range(1LL, 1000000000000LL));
  dem->add_option("--restart", dem_opts.restart, "Continue from a checkpoint of the same scene")->check(CLI::ExistingFile);
  dem->add_option("--checkpoint", dem_opts.checkpoint, "Checkpoint file (default: OUT/checkpoint.bin)");
  dem->add_option("--checkpoint-every", dem_opts.checkpoint_every, "Steps between checkpoints (default: only on SIGTERM/SIGINT/SIGUSR1)")->check(CLI::Range(0LL, 1000000000000LL));
  dem->add_flag("--quiet", dem_opts.quiet, "No progress on the terminal");
  dem->add_flag("--json", dem_json, "Print the summary as JSON");

  auto* verify = app.add_subcommand("verify", "Run the verification cases against their references");
  std::string filter;
  bool verify_json = false;
  verify->add_option("--filter", filter, "Only cases whose name contains TEXT");
  verify->add_flag("--json", verify_json, "JSON array of {name, reference, value, tolerance, pass}");
  std::string verify_plots;
  verify->add_option("--plots", verify_plots, "Also write the Chung & Ooi rebound curves (chung-ooi.png, chung-ooi.csv) into DIR");

  auto* bench = app.add_subcommand("bench", "Benchmarks side by side with the peer codes");
  auto* bench_dem = bench->add_subcommand("dem", "DEM speed cases (shared/bench/*.md)");
  bench->require_subcommand(1);
  bedtwin::dem::BenchOptions bo;
  bool bench_json = false;
  bench_dem->add_option("--case", bo.case_name, "dense-bed or clump-bed")->check(CLI::IsMember({"dense-bed", "clump-bed"}));
  bench_dem->add_option("--threads", bo.threads, "Threads of the timed phase")->check(CLI::Range(1, 1024));
  bench_dem->add_option("--settle-steps", bo.settle_steps, "Settling steps (default: the case's)");
  bench_dem->add_option("--steps", bo.timed_steps, "Timed steps (default: the case's)");
  bench_dem->add_option("--stones", bo.stones_dir, "Folder of stoneS/M/L.multisphere (clump-bed)");
  bench_dem->add_option("--bed", bo.bed_cache, "Checkpoint of the settled bed: reused if present, else written after settling");
  bench_dem->add_flag("--quiet", bo.quiet, "No progress on the terminal");
  bench_dem->add_flag("--json", bench_json, "Print one JSON object");

  auto* run = app.add_subcommand("run", "Run a program into a run folder (the job worker; docs/programs.md)");
  std::string run_program;
  bedtwin::program::WorkerOptions run_opts;
  bool run_events = false;
  run->add_option("program", run_program, "Program file (JSON)")->required();
  run->add_option("--out", run_opts.out_dir, "Run folder; an unfinished run of the same program there resumes")->required();
  run->add_option("--threads", run_opts.threads, "Solver threads (default: all cores)")->check(CLI::Range(1, 1024));
  run->add_option("--checkpoint-every", run_opts.checkpoint_every, "Steps between checkpoints (default: a tenth of the run)")->check(CLI::Range(1LL, 1000000000000LL));
  run->add_option("--files-root", run_opts.base_dir, "Folder that relative file names in the program resolve against (default: the current one, as for the server)");
  run->add_flag("--fresh", run_opts.fresh, "Start over instead of resuming");
  run->add_flag("--events", run_events, "JSON lines on stdout (started, progress, checkpointed, error, done)");

  auto* couple = app.add_subcommand("couple", "Run a coupled scene: a flexible sleeper on a DEM bed (docs/coupled-scene.md)");
  std::string couple_scene, couple_out = "out/coupled";
  int couple_threads = 0;
  bool couple_quiet = false, couple_json = false, couple_fresh = false;
  couple->add_option("scene", couple_scene, "Coupled scene file (JSON)")->required()->check(CLI::ExistingFile);
  couple->add_option("--out", couple_out, "Output folder")->capture_default_str();
  couple->add_option("--threads", couple_threads, "DEM threads (default: the bed scene's)")->check(CLI::Range(1, 1024));
  couple->add_flag("--quiet", couple_quiet, "No progress on the terminal");
  couple->add_flag("--json", couple_json, "Print the summary as JSON");
  couple->add_flag("--fresh", couple_fresh, "Start over even if OUT holds a stopped run's state");

  auto remote = bedtwin::cli::add_remote_commands(app);
  auto analysis = bedtwin::cli::add_analysis_commands(app);
  auto bed = bedtwin::cli::add_bed_commands(app);

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run) return cmd_run(run_program, run_opts, run_events);
    if (*couple) return cmd_couple(couple_scene, couple_out, couple_threads, couple_quiet, couple_json, couple_fresh);
    if (const int rc = remote(); rc >= 0) return rc;
    if (const int rc = analysis(); rc >= 0) return rc;
    if (const int rc = bed(); rc >= 0) return rc;
    if (*dem) return cmd_dem(scene, dem_opts, dem_json);
    if (*verify) return cmd_verify(filter, verify_json, verify_plots);
    if (*bench_dem) return cmd_bench(bo, bench_json);
  } catch (const std::exception& e) {
    std::cerr << "bedtwin: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
