#pragma once
// Discrepancy diagnosis (docs/diagnosis.md): which physical extension of the model explains
// what the bench shows and the model does not.
//
// Procedure: align the log with its program; simulate the base reduced model; for every
// applicable cause of the library, fit its parameters on the training window (the first part of
// the main loading, NLopt BOBYQA from the best points of a coarse grid) and score it on the
// held-out window (the later cycles). Candidates are ranked by an information criterion on the
// held-out cost, AIC = n_eff·ln G + 2p (G: geometric mean over channels of NRMSE² plus the
// channel's noise level squared — the likelihood with one residual variance per channel; n_eff:
// independent samples — one per channel per half load cycle), against the base model. The
// held-out NRMSE reported is √J, J the arithmetic mean of NRMSE² over channels. The verdict is the
// best cause when it beats the base by ΔAIC > 10; "ambiguous" when a different cause is within
// ΔAIC < 3 of it (with the measurement that would separate them); "none" when nothing beats the
// base and every channel is within its noise; "unexplained" when nothing beats the base but
// the residual is above noise (naming the channels and the residual's frequency). A second cause
// is added on top of the first when it again beats the combination by ΔAIC > 10.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "analysis/benchlog.h"
#include "analysis/compare.h"
#include "analysis/track_model.h"
#include "solver/loading/loading.h"

namespace bedtwin::analysis {

struct DiagnoseOptions {
  ModelParameters model;        // the base reduced model (the log's configuration is applied)
  CompareOptions compare;
  int grid_points = 5;          // per parameter, coarse scan
  int local_evaluations = 40;   // BOBYQA evaluations per start
  int local_starts = 2;
  double significance = 10.0;   // ΔAIC to accept a cause
  double ambiguity = 3.0;       // ΔAIC within which two causes are not told apart
  int max_causes = 2;
  std::uint64_t ripple_seed = 7;  // the model's own servo-ripple realisation
  std::function<void(const std::string&)> progress;  // one line per stage
  std::function<void(int done, int total)> on_fit;   // after each candidate fit (total: an upper bound)
};

struct CauseFit {
  std::string name, variant;
  std::vector<std::string> parameter_names, units;
  std::vector<double> values, uncertainty;  // in the cause's units; uncertainty: 1σ
  // Per parameter: −1 or +1 where the fit ended at the bottom or top of the cause's range (the
  // data ask for more than the cause allows: doubtful as an identification), else 0.
  std::vector<int> at_bound;
  double J_train = 0, J_held = 0, aic = 0, delta_aic = 0;  // delta: base AIC − this AIC
  double G_train = 0, G_held = 0;  // the fit's cost and its held-out score (per-channel likelihood)
  std::map<std::string, double> held_nrmse;
  int evaluations = 0;
  json parameters_json() const;
};

struct Diagnosis {
  std::string verdict;                // cause | none | ambiguous | unexplained
  std::string summary;                // one paragraph, plain words
  std::vector<CauseFit> ranked;       // every candidate, best first
  std::vector<CauseFit> chosen;       // the named cause(s)
  std::map<std::string, double> base_held, final_held, noise_floor;
  double base_J_held = 0, final_J_held = 0, base_G_held = 0, n_eff = 0, shift = 0, wall_s = 0;
  std::string separating_measurement;  // ambiguous: what would tell the causes apart
  json comparison_before, comparison_after;  // held-out metrics
  Extensions extensions;               // the fitted extension(s)
  Extensions extension_of(const CauseFit& fit) const;  // one fitted cause alone (an ambiguous verdict's either)
  json to_json() const;
};

// `program` is the bench program ({"type":"bench","loading":{...}}); missing: the log's own.
Diagnosis diagnose(const BenchLog& log, const json& program, const DiagnoseOptions& o = {});

// The held-out comparison only (bedtwin compare): metrics of the base model against the log.
json compare_log(const BenchLog& log, const json& program, const ModelParameters& model, const CompareOptions& o = {});

// The number of candidate fits a diagnosis makes at most (for progress).
int max_fits(const ModelParameters& model_with_configuration, const DiagnoseOptions& o);

// The program a log was recorded with (its "program" key) unless one is given; throws naming
// what is missing.
json resolve_program(const BenchLog& log, const json& program);

// What every analysis of a log starts from: its loading program (given, or the log's own) and
// the reduced model with the log's configuration applied.
struct LogSetup {
  loading::LoadingProgram program;
  ModelParameters model;
};
LogSetup setup_for_log(const BenchLog& log, const json& program, const ModelParameters& model);

}  // namespace bedtwin::analysis
