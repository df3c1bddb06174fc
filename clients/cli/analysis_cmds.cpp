#include "clients/cli/analysis_cmds.h"

#include <fmt/core.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "analysis/benchlog.h"
#include "analysis/blind.h"
#include "analysis/confirm.h"
#include "analysis/diagnose.h"
#include "analysis/reduce.h"
#include "analysis/report.h"
#include "analysis/synth.h"
#include "clients/cli/remote.h"
#include "solver/common/atomic_file.h"
#include "solver/common/folder_lock.h"
#include "solver/coupling/scene.h"
#include "solver/dem/scene.h"
#include "solver/loading/loading.h"

namespace bedtwin::cli {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

json read_json_file(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(std::string("cannot open ") + what + " '" + path + "'");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(std::string(what) + " '" + path + "' is not JSON: " + e.what());
  }
}

analysis::ModelParameters model_from(const std::string& path) {
  if (path.empty()) return {};
  return analysis::read_model_file(read_json_file(path, "model file"));
}

struct Options {
  // synth-bench
  std::string effect = "none", out, truth, program, config, name, from_coupled;
  std::uint64_t seed = 1;
  double pressure = 20.0, cycles = 30.0;
  bool no_usp = false;
  // bench diagnosis
  int cases = 45;
  std::string work = "out/blind";
  // compare / diagnose
  std::string log, model, report;
  bool json_out = false, quiet = false;
  // confirm
  std::string scene, base_run;
  int threads = 0;
};

extern "C" void on_confirm_stop(int) { dem::request_stop(); }

int run_synth(const Options& o) {
  if (!o.from_coupled.empty()) {
    if (o.program.empty()) throw std::invalid_argument("--from-coupled needs --program: the bench program the coupled run's load follows");
    const json cfg = o.config.empty() ? json{{"usp", true}, {"usp_stiffness_kN_per_mm", 80}, {"usp_thickness_mm", 11}} : read_json_file(o.config, "configuration file");
    const auto r = analysis::synthesize_from_coupled(o.from_coupled, read_json_file(o.program, "program file"), cfg,
                                                     analysis::parse_effect(o.effect), o.seed, {},
                                                     o.name.empty() ? "coupled run " + fs::path(o.from_coupled).filename().string() : o.name);
    analysis::write_bench_log(o.out, r.log, 9);
    if (!o.truth.empty()) write_file_atomic(o.truth, r.truth.dump(2) + "\n");
    fmt::print("wrote {} ({} rows, {} channels, {:.2f} s) from the coupled run {}\n", o.out, r.log.time.size(), r.log.channels.size(),
               r.log.time.back(), o.from_coupled);
    return kOk;
  }
  analysis::SynthSpec s;
  s.effect = analysis::parse_effect(o.effect);
  s.seed = o.seed;
  s.program = o.program.empty() ? analysis::default_bench_program(o.pressure, o.cycles) : read_json_file(o.program, "program file");
  if (!o.config.empty()) s.configuration = read_json_file(o.config, "configuration file");
  else if (o.no_usp) s.configuration = {{"usp", false}, {"sleeper_spacing_mm", 600}};
  s.name = o.name;
  const auto r = analysis::synthesize(s);
  analysis::write_bench_log(o.out, r.log, 9);
  if (!o.truth.empty()) write_file_atomic(o.truth, r.truth.dump(2) + "\n");
  if (o.json_out) std::cout << json{{"log", o.out}, {"rows", r.log.time.size()}, {"channels", r.log.channels.size()}}.dump() << "\n";
  else fmt::print("wrote {} ({} rows, {} channels, {:.1f} s)\n", o.out, r.log.time.size(), r.log.channels.size(), r.log.time.back());
  return kOk;
}

json program_of(const Options& o) { return o.program.empty() ? json() : read_json_file(o.program, "program file"); }

int run_compare(const Options& o) {
  const analysis::BenchLog log = analysis::read_bench_log(o.log);
  const json c = analysis::compare_log(log, program_of(o), model_from(o.model));
  std::string report;
  if (!o.report.empty()) report = analysis::write_comparison_report(o.report, log, program_of(o), model_from(o.model));
  if (o.json_out) {
    json j = c;
    if (!report.empty()) j["report"] = report;
    std::cout << j.dump(2) << "\n";
    return kOk;
  }
  fmt::print("log {}: aligned on {} (program time = log time {:+.4f} s)\n", log.name, c["aligned_on"].get<std::string>(),
             c["shift_s"].get<double>());
  fmt::print("{:<9} {:>8} {:>8} {:>8} {:>9} {:>9}\n", "channel", "NRMSE", "noise", "RMS sim/meas", "1st harm.", "phase deg");
  for (const auto& [name, m] : c["channels"].items()) {
    const double noise = c["noise_floor"].contains(name) ? c["noise_floor"][name].get<double>() : std::nan("");
    double h1 = std::nan(""), ph = std::nan("");
    if (m.contains("harmonics")) h1 = m["harmonics"][0]["amplitude_ratio"], ph = m["harmonics"][0]["phase_difference_deg"];
    fmt::print("{:<9} {:>8.3f} {:>8.3f} {:>12.3f} {:>9.3f} {:>9.2f}\n", name, m["nrmse"].get<double>(), noise,
               m.value("rms_ratio", std::nan("")), h1, ph);
  }
  fmt::print("overall NRMSE {:.3f}\n", c["overall_nrmse"].get<double>());
  if (!report.empty()) fmt::print("report: {}\n", report);
  return kOk;
}

int run_reduce(const Options& o) {
  const analysis::BenchLog log = analysis::read_bench_log(o.log);
  analysis::ReduceOptions ro;
  if (!o.quiet) ro.progress = [](const std::string& s) { std::cerr << "  " << s << "\n"; };
  const auto r = analysis::identify_reduced_model(log, program_of(o), model_from(o.model), ro);
  const json j = r.to_json();
  if (!o.out.empty()) {
    if (fs::path(o.out).has_parent_path()) fs::create_directories(fs::path(o.out).parent_path());
    write_file_atomic(o.out, j.dump(2) + "\n");
  }
  if (o.json_out) {
    std::cout << j.dump(2) << "\n";
    return kOk;
  }
  fmt::print("reduced model of {} ({}): cost {:.4g} → {:.4g} in {} evaluations\n", log.name,
             r.single_sleeper ? "single sleeper" : "seven sleepers", r.J_before, r.J_after, r.evaluations);
  for (const auto& [ch, v] : r.nrmse_after) fmt::print("  {:<8} held-out NRMSE {:.3f} → {:.3f}\n", ch, r.nrmse_before.at(ch), v);
  for (const auto& k : j["fit"]["fitted"]) fmt::print("  {:<22} {:.4g}\n", k.get<std::string>(), j["model"][k.get<std::string>()].get<double>());
  if (!o.out.empty()) fmt::print("written to {} (use it with --model)\n", o.out);
  return kOk;
}

int run_diagnose(const Options& o) {
  const analysis::BenchLog log = analysis::read_bench_log(o.log);
  analysis::DiagnoseOptions d;
  d.model = model_from(o.model);
  if (!o.quiet && !o.json_out) d.progress = [](const std::string& s) { std::cerr << "  " << s << "\n"; };
  else if (!o.quiet) d.progress = [](const std::string& s) { std::cerr << s << "\n"; };
  const json program = program_of(o);
  const analysis::Diagnosis r = analysis::diagnose(log, program, d);
  const std::string report_dir = o.report.empty() ? (fs::path(o.log) / "diagnosis").string() : o.report;
  const std::string report = analysis::write_diagnosis_report(report_dir, log, program, d, r);
  json j = r.to_json();
  j["report"] = report;
  if (o.json_out) {
    std::cout << j.dump(2) << "\n";
    return kOk;
  }
  fmt::print("\n{}\n\n", r.summary);
  fmt::print("verdict   {}\n", r.verdict);
  for (const auto& c : j["causes"]) {
    fmt::print("cause     {} — {}\n", c["name"].get<std::string>(), c["title"].get<std::string>());
    for (const auto& [k, v] : c["parameters"].items()) {
      const auto& u = c["uncertainty"].contains(k) ? c["uncertainty"][k] : json();
      fmt::print("          {} = {}{}\n", k, v.dump(), u.is_number() ? fmt::format(" ± {:.3g}", u.get<double>()) : "");
    }
    fmt::print("          signature: {}\n", c["evidence"]["signature"].get<std::string>());
  }
  const double reduction = j["gain"]["reduction"].get<double>();
  fmt::print("gain      held-out NRMSE {:.3f} → {:.3f} ({:.1f} % {})\n", j["gain"]["heldout_nrmse_before"].get<double>(),
             j["gain"]["heldout_nrmse_after"].get<double>(), 100.0 * std::abs(reduction), reduction >= 0 ? "lower" : "higher");
  for (const auto& [ch, g] : j["gain"]["channels"].items())
    fmt::print("          {:<8} {:.3f} → {:.3f}\n", ch, g["heldout_nrmse_before"].get<double>(), g["heldout_nrmse_after"].get<double>());
  fmt::print("candidates (best first, ΔAIC against the base model):\n");
  for (const auto& c : j["candidates"])
    fmt::print("          {:<20} ΔAIC {:>9.1f}  held-out G {:.4f}, J {:.4f}\n", c["name"].get<std::string>(), c["delta_aic"].get<double>(),
               c["heldout_G"].get<double>(), c["heldout_cost"].get<double>());
  fmt::print("report    {}\nwall      {:.1f} s\n", report, r.wall_s);
  return kOk;
}

// Diagnoses the log on the reduced model, then re-runs the coupled scene with the named cause
// (analysis/confirm.h) and reports the held-out NRMSE of the coupled model before and after.
int run_confirm(const Options& o) {
  const FolderLock lock(o.out);  // two confirmations never write one folder (taken before the diagnosis)
  const analysis::BenchLog log = analysis::read_bench_log(o.log);
  const json scene = read_json_file(o.scene, "scene file");
  analysis::DiagnoseOptions d;
  d.model = model_from(o.model);
  if (!o.quiet) d.progress = [](const std::string& s) { std::cerr << "  " << s << "\n"; };
  const json program = program_of(o);
  const analysis::Diagnosis r = analysis::diagnose(log, program, d);
  if (!o.quiet) std::cerr << "\n" << r.summary << "\n\n";
  if ((r.verdict != "cause" && r.verdict != "ambiguous") || r.chosen.empty()) {
    std::cerr << "bedtwin: nothing to confirm: the diagnosis named no cause (verdict " << r.verdict << ")\n";
    return 1;
  }
  analysis::ConfirmOptions co;
  co.out_dir = o.out;
  co.base_run = o.base_run;
  co.threads = o.threads;
  // SIGTERM, SIGINT and SIGUSR1 save the coupled run's state and stop with exit status 3; the
  // same command continues it.
  for (int sig : {SIGTERM, SIGINT, SIGUSR1}) std::signal(sig, on_confirm_stop);
  co.should_stop = [] { return dem::stop_requested(); };
  auto last = std::chrono::steady_clock::now() - std::chrono::hours(1);
  if (!o.quiet)
    co.on_progress = [&](const std::string& run, std::int64_t k, std::int64_t n, double t, const char* phase) {
      const auto now = std::chrono::steady_clock::now();
      if (k < n && now - last < std::chrono::seconds(10)) return;
      last = now;
      std::cerr << fmt::format("  {} run: {} {}/{} ({:.1f} %), t = {:.4g} s\n", run, phase, k, n, 100.0 * k / n, t);
    };
  analysis::ConfirmResult c;
  analysis::CandidatesConfirmation cc;
  try {
    if (r.verdict == "ambiguous") {  // the coupled model tries each candidate it carries
      std::vector<std::pair<std::string, analysis::Extensions>> candidates;
      for (const auto& f : r.chosen) candidates.emplace_back(f.name, r.extension_of(f));
      cc = analysis::confirm_candidates(log, program, candidates, scene, ".", co);
    } else {
      c = analysis::confirm_in_coupled_model(log, program, r.extensions, scene, ".", co);
    }
  } catch (const coupling::CoupledRunStopped& e) {
    std::cerr << "bedtwin: " << e.what() << "; run the same command again to continue\n";
    return dem::kExitCheckpointed;
  } catch (const coupling::CoupledSceneError& e) {
    throw std::invalid_argument(std::string("scene file '") + o.scene + "' with the named cause: " + e.what());
  }
  json j = r.verdict == "ambiguous" ? cc.to_json() : c.to_json();
  j["diagnosis"] = {{"verdict", r.verdict}, {"summary", r.summary}, {"extension", r.extensions.to_json()},
                    {"reduced_model_gain", {{"heldout_nrmse_before", std::sqrt(r.base_J_held)}, {"heldout_nrmse_after", std::sqrt(r.final_J_held)}}}};
  if (r.verdict == "ambiguous") {  // either candidate's extension, not only the first's
    j["diagnosis"].erase("extension");
    j["diagnosis"]["candidates"] = json::array();
    for (const auto& f : r.chosen) j["diagnosis"]["candidates"].push_back({{"name", f.name}, {"extension", r.extension_of(f).to_json()}});
    j["diagnosis"]["separating_measurement"] = r.separating_measurement;
  }
  int ran = 0;  // ambiguous: the candidates that ran in the coupled scene
  for (const auto& k : cc.candidates) ran += k.carried && k.error.empty() ? 1 : 0;
  const bool none_ran = r.verdict == "ambiguous" && ran == 0;
  if (o.json_out) {
    std::cout << j.dump(2) << "\n";
    return none_ran ? 1 : kOk;
  }
  if (r.verdict == "ambiguous") {
    fmt::print("verdict     ambiguous on the reduced model: {}\n", r.summary);
    for (const auto& k : cc.candidates) {
      if (!k.carried) {
        fmt::print("candidate   {}: not run ({})\n", k.name, k.why_not);
        continue;
      }
      if (!k.error.empty()) {
        fmt::print("candidate   {}: its coupled run failed: {}\n", k.name, k.error);
        continue;
      }
      const auto& x = k.result;
      for (const auto& [key, v] : x.scene_changes.items()) fmt::print("candidate   {}: scene {}: {} → {}\n", k.name, key, v["from"].dump(), v["to"].dump());
      for (const auto& [key, v] : x.sensor_effects.items()) fmt::print("candidate   {}: readings {} {}\n", k.name, key, v.dump());
      fmt::print("            coupled held-out NRMSE {:.3f} → {:.3f} ({:.1f} % {}), runs base {}, extended {}\n", std::sqrt(x.J_before),
                 std::sqrt(x.J_after), 100.0 * std::abs(x.reduction()), x.reduction() >= 0 ? "lower" : "higher", x.base_run, x.extended_run);
      const json xj = x.to_json();
      for (const auto& [ch, g] : xj["channels"].items())
        fmt::print("            {:<8} {:.3f} → {:.3f}\n", ch, g["heldout_nrmse_before"].get<double>(), g["heldout_nrmse_after"].get<double>());
      for (const auto& w : x.warnings) fmt::print("warning     {}\n", w);
    }
    fmt::print("supported   {}\n", ran == 0              ? std::string("none: no candidate could be run in the coupled scene")
                                    : cc.supported.empty() ? std::string("none: no candidate run lowers the coupled model's held-out NRMSE")
                                    : ran > 1              ? cc.supported + " (of the candidates run, the coupled model nearest the log)"
                                                           : cc.supported + " (the only candidate run; it lowers the coupled model's held-out NRMSE)");
    fmt::print("written     {}\n", (fs::path(o.out) / "confirm.json").string());
    if (none_ran) {
      std::cerr << "bedtwin: nothing was confirmed: no candidate of the ambiguous verdict could be run in the coupled scene\n";
      return 1;
    }
    return kOk;
  }
  fmt::print("verdict     {} ({})\n", r.verdict, r.extensions.to_json().dump());
  for (const auto& [k, v] : c.scene_changes.items()) fmt::print("scene       {}: {} → {}\n", k, v["from"].dump(), v["to"].dump());
  for (const auto& [k, v] : c.sensor_effects.items()) fmt::print("readings    {} {}\n", k, v.dump());
  fmt::print("runs        base {}, extended {}{}\n", c.base_run, c.extended_run, c.reran ? "" : " (the readings only)");
  fmt::print("coupled     held-out NRMSE {:.3f} → {:.3f} ({:.1f} % {})\n", std::sqrt(c.J_before), std::sqrt(c.J_after),
             100.0 * std::abs(c.reduction()), c.reduction() >= 0 ? "lower" : "higher");
  for (const auto& [ch, g] : j["channels"].items())
    fmt::print("            {:<8} {:.3f} → {:.3f}\n", ch, g["heldout_nrmse_before"].get<double>(), g["heldout_nrmse_after"].get<double>());
  fmt::print("reduced     held-out NRMSE {:.3f} → {:.3f}\n", std::sqrt(r.base_J_held), std::sqrt(r.final_J_held));
  for (const auto& w : c.warnings) fmt::print("warning     {}\n", w);
  fmt::print("written     {}\n", (fs::path(o.out) / "confirm.json").string());
  return kOk;
}

int run_blind(const Options& o) {
  const json r = analysis::blind_benchmark(o.cases, o.seed, o.work, [&](const analysis::BlindCase& c, int i) {
    if (!o.quiet)
      std::cerr << fmt::format("[{}/{}] {:<20} → {:<20} {} (parameter error {:.1f} %, gain {:.0f} %, {:.0f} s)\n", i + 1, o.cases, c.effect,
                               c.named, c.pass() ? "pass" : "FAIL", 100 * c.parameter_error, 100 * c.reduction, c.diagnosis.wall_s);
  });
  if (o.json_out) {
    std::cout << r.dump(2) << "\n";
    return kOk;
  }
  const auto& classes = r["classes"];
  fmt::print("confusion matrix (rows: hidden effect, columns: named cause or verdict)\n{:<20}", "");
  std::vector<std::string> cols;
  for (const auto& c : classes) cols.push_back(c);
  for (const char* extra : {"ambiguous", "unexplained"}) cols.push_back(extra);
  for (std::size_t k = 0; k < cols.size(); ++k) fmt::print(" {:>4}", "c" + std::to_string(k));
  fmt::print("\n");
  for (const auto& row : classes) {
    fmt::print("{:<20}", row.get<std::string>());
    for (const auto& col : cols) {
      const auto& m = r["per_class"][row.get<std::string>()]["confusion"];
      fmt::print(" {:>4}", m.contains(col) ? m[col].get<int>() : 0);
    }
    fmt::print("\n");
  }
  for (std::size_t k = 0; k < cols.size(); ++k) fmt::print("c{} = {}\n", k, cols[k]);
  fmt::print("\n{:<20} {:>12} {:>12} {:>12}\n", "effect", "mean error", "max error", "mean gain");
  for (const auto& row : classes) {
    const auto& p = r["per_class"][row.get<std::string>()];
    auto pct = [](const json& v) { return v.is_number() && std::isfinite(v.get<double>()) ? fmt::format("{:.1f} %", 100 * v.get<double>()) : std::string("–"); };
    fmt::print("{:<20} {:>12} {:>12} {:>12}\n", row.get<std::string>(), pct(p["mean_parameter_error"]), pct(p["max_parameter_error"]),
               pct(p["mean_reduction"]));
  }
  fmt::print("\n{} of {} cases pass; {:.1f} s per diagnosis\n", r["passed"].get<int>(), r["cases"].get<int>(), r["mean_wall_s"].get<double>());
  return r["passed"].get<int>() == r["cases"].get<int>() ? kOk : 1;
}

}  // namespace

std::function<int()> add_analysis_commands(CLI::App& app) {
  auto o = std::make_shared<Options>();
  auto* synth = app.add_subcommand("synth-bench", "Write a synthetic bench log from the model with a chosen effect (docs/diagnosis.md)");
  synth->add_option("--effect", o->effect, "none, or a cause NAME[=param:value,...] (parameters missing: drawn at random)")->capture_default_str();
  synth->add_option("--seed", o->seed, "Random seed (magnitude, sensor noise, offset)")->capture_default_str();
  synth->add_option("--out", o->out, "Log folder to write (log.json + data.csv)")->required();
  synth->add_option("--program", o->program, "Bench program file (default: 20 MPa, 2 Hz, --cycles cycles)");
  synth->add_option("--pressure", o->pressure, "Oil pressure of the default program, MPa")->check(CLI::Range(15.0, 25.0))->capture_default_str();
  synth->add_option("--cycles", o->cycles, "Cycles of the default program")->check(CLI::Range(4.0, 100000.0))->capture_default_str();
  synth->add_option("--configuration", o->config, "Bench configuration file (usp, usp_stiffness_kN_per_mm, ...)");
  synth->add_flag("--no-usp", o->no_usp, "The bench without under-sleeper pads");
  synth->add_option("--name", o->name, "The log's name");
  synth->add_option("--from-coupled", o->from_coupled, "Read a coupled run folder (bedtwin couple --out DIR) instead of the reduced model");
  synth->add_option("--truth", o->truth, "Also write the hidden truth (effect, parameters) to this file, outside the log");
  synth->add_flag("--json", o->json_out, "Print one JSON object");

  auto* compare = app.add_subcommand("compare", "Compare the model with a bench log: alignment, NRMSE, spectra, settlement law");
  compare->add_option("log", o->log, "Bench log folder")->required();
  compare->add_option("--program", o->program, "Bench program (default: the one in log.json)");
  compare->add_option("--model", o->model, "Reduced-model parameters (JSON; default: the built-in ones)");
  compare->add_option("--report", o->report, "Write a report (Markdown + PNG plots) into this folder");
  compare->add_flag("--json", o->json_out, "Print one JSON object");

  auto* diag = app.add_subcommand("diagnose", "Find what the model gets wrong, name the cause, fit it and measure the gain");
  diag->add_option("log", o->log, "Bench log folder")->required();
  diag->add_option("--program", o->program, "Bench program (default: the one in log.json)");
  diag->add_option("--model", o->model, "Reduced-model parameters (JSON; default: the built-in ones)");
  diag->add_option("--report", o->report, "Report folder (default: LOG/diagnosis)");
  diag->add_flag("--json", o->json_out, "Print one JSON object (verdict, causes, gain, report)");
  diag->add_flag("--quiet", o->quiet, "No progress lines");

  auto* confirm = app.add_subcommand("confirm", "Diagnose a log, then re-run the coupled scene with the named cause and measure the gain");
  confirm->add_option("log", o->log, "Bench log folder")->required();
  confirm->add_option("--scene", o->scene, "The coupled scene the model of the log is (bedtwin couple SCENE)")->required()->check(CLI::ExistingFile);
  confirm->add_option("--model", o->model, "Reduced-model parameters for the diagnosis (JSON; default: the built-in ones)");
  confirm->add_option("--program", o->program, "Bench program (default: the one in log.json)");
  confirm->add_option("--base-run", o->base_run, "A finished run of the scene as it is (default: run it in OUT/base)");
  confirm->add_option("--out", o->out, "Output folder (OUT/base, OUT/extended or, for an ambiguous verdict, OUT/NAME/extended; OUT/confirm.json)")->required();
  confirm->add_option("--threads", o->threads, "DEM threads (default: the scene's)")->check(CLI::Range(1, 1024));
  confirm->add_flag("--json", o->json_out, "Print one JSON object");
  confirm->add_flag("--quiet", o->quiet, "No progress lines");

  auto* reduce = app.add_subcommand("reduce", "Identify the reduced bench model from a log without discrepancy (a clean coupled run)");
  reduce->add_option("log", o->log, "Bench log folder")->required();
  reduce->add_option("--program", o->program, "Bench program (default: the one in log.json)");
  reduce->add_option("--model", o->model, "Starting parameters (JSON; default: the built-in ones)");
  reduce->add_option("--out", o->out, "Write the identified model here (JSON, for --model)");
  reduce->add_flag("--json", o->json_out, "Print one JSON object");
  reduce->add_flag("--quiet", o->quiet, "No progress lines");

  CLI::App* bench_diag = nullptr;
  if (auto* bench = app.get_subcommand("bench")) {
    bench_diag = bench->add_subcommand("diagnosis", "Blind diagnosis cases: confusion matrix, parameter errors, gains");
    bench_diag->add_option("--cases", o->cases, "Number of cases (cycling through none and every cause)")->check(CLI::Range(1, 10000))->capture_default_str();
    bench_diag->add_option("--seed", o->seed, "Seed of the first case")->capture_default_str();
    bench_diag->add_option("--work", o->work, "Folder for the synthetic logs")->capture_default_str();
    bench_diag->add_flag("--json", o->json_out, "Print one JSON object");
    bench_diag->add_flag("--quiet", o->quiet, "No line per case");
  }
  return [=]() -> int {
    try {
      if (bench_diag && *bench_diag) return run_blind(*o);
      if (*synth) return run_synth(*o);
      if (*compare) return run_compare(*o);
      if (*diag) return run_diagnose(*o);
      if (*confirm) return run_confirm(*o);
      if (*reduce) return run_reduce(*o);
    } catch (const analysis::BenchLogError& e) {
      std::cerr << "bedtwin: invalid bench log: " << e.what() << "\n";
      return kUsage;
    } catch (const loading::LoadingError& e) {
      std::cerr << "bedtwin: invalid loading program: " << e.what() << "\n";
      return kUsage;
    } catch (const std::invalid_argument& e) {
      std::cerr << "bedtwin: " << e.what() << "\n";
      return kUsage;
    }
    return -1;
  };
}

}  // namespace bedtwin::cli
