#pragma once
// The study's six cases on a saved bed and their report against the study (docs/paper.md):
// oil pressures 15, 20, 25 MPa (the calibration table's axle loads as the actuator amplitude),
// each without and with the under-sleeper pad, as coupled runs of the flexible sleeper on the
// bed; Tables 3–4, settlement curves, ballast acceleration against depth, and the study's four
// qualitative findings, each with our figures beside the study's.
#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace bedtwin::paper {

struct PaperOptions {
  std::string bed_dir;  // a saved bed (bedtwin bed build --out)
  // Other packings of the same bed (built with the same options and another seed): every case
  // runs on each as well (OUT/replicas/K/cases/NAME), and the report's figures and findings are
  // the means over all the beds, with each bed's figures beside them (docs/paper.md "Several
  // packings"). One packing of a small bed scatters by more than the pad or the load moves it.
  std::vector<std::string> replicas;
  std::string out_dir;  // cases/NAME/ (scene.json, series.csv, summary.json), report.md, plots/, paper.json
  std::vector<double> pressures_MPa{15.0, 20.0, 25.0};
  double frequency_Hz = 2.0;  // [paper]
  double cycles = 10.0;       // [paper: 0–5 s at 2 Hz]
  std::string pad_model = "springs";  // the study's joint (vertical springs); or hex8
  double pad_stiffness = 80e6;        // N/m on the study's sleeper [paper: 80 kN/mm]
  double pad_thickness = 0.011;       // m [paper]
  int substeps = 1;                   // DEM steps per MFBD step
  int mesh_along = 8;                 // at least this many elements along the whole sleeper (see case_scene)
  // No element of the sleeper's base (and so of its pad) longer or wider than this fraction of
  // the bed's median stone size d50: a pad conforms to the stones under it only where its
  // nodes resolve them (docs/paper.md "The pad's mesh"). 0: the sleeper's own mesh rule alone.
  double element_d50 = 1.0;
  double sample_hz = 1000;            // series sampling
  // Point accelerations are low-passed here before their peaks are taken (0: not filtered): the
  // mean of a few stones still carries single knocks far above the load's harmonics.
  double accel_lowpass_Hz = 100;
  int threads = 0;
  bool fresh = false;  // run every case again (otherwise a finished case of the same scene is kept)
  std::function<void(const std::string& name, int index, int count, double t, double duration)> on_progress;
  std::function<bool()> should_stop;  // polled every step; a stopped case resumes on the next run
};

// The factor on the study's force and pad stiffness for this bed: the same mean stress under the
// sleeper relative to the ballast's Young's modulus as the slice preset (the study's sleeper,
// 0.5 GPa) at the study's loads, and no more than the study's load on stiffer stones:
// (sleeper base area / 2.6 × 0.30 m²) × min(1, E / 0.5 GPa). 1 on the slice preset.
double load_scale(const nlohmann::json& bed_options);

// The coupled scene of one case (docs/coupled-scene.md).
nlohmann::json case_scene(const PaperOptions& o, const nlohmann::json& bed_options, double pressure_MPa, bool usp);

// The sleeper's base mesh of a case on this bed: {elements along the whole sleeper, across}.
// Throws std::invalid_argument naming element_d50 beyond 400 either way.
std::array<int, 2> case_mesh(const PaperOptions& o, const nlohmann::json& bed_options);

// Why the cases cannot run on this bed with these options (empty when they can): a mesh of more
// than 400 elements either way, or the sprung pad on a base whose elements (the geometric mean of length and width) are smaller than
// coupling::kSprungPadLeastElementD50 of the bed's median stone chatters. run_paper refuses it,
// and a job at submission, both naming element_d50.
std::string element_d50_refusal(const PaperOptions& o, const nlohmann::json& bed_options);

// Refuses (std::invalid_argument, naming the folder) a replica that is not another packing of
// the bed in `bed_dir`: other build options, compaction, stiffening or step, a seed another of the
// beds has, or no saved bed at all. run_paper checks this first; a job checks it at submission.
void check_replicas(const std::string& bed_dir, const std::vector<std::string>& replicas);

// Runs the cases (those not yet finished), writes the report; returns paper.json's content.
// Throws std::invalid_argument on bad options, and what the coupled runs throw.
nlohmann::json run_paper(const PaperOptions& o);

// The report from the cases' summaries and series already in `out_dir` (run_paper ends with it).
nlohmann::json write_paper_report(const PaperOptions& o, const nlohmann::json& cases);

}  // namespace bedtwin::paper
