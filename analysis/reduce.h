#pragma once
// Identification of the reduced bench model (track_model.h) from a run without discrepancy —
// a clean coupled DEM–MFBD run read as a bench log — so that screening with the reduced model
// starts from what the full model does (docs/diagnosis.md).
//
// When the log holds only the middle sleeper's channels (the single-sleeper coupled scene), the
// model's structure is reduced to match: no rail bending, no ballast shear coupling, a massless
// and rigid rail seat, the load on sleeper 4 only. Fitted (NLopt BOBYQA on log-scaled bounds,
// from an initial guess read off the data): ballast stiffness, damping and vibrating mass,
// sleeper mass, the broadband excitation level, and the densification law (s1, N1, s2; P_ref
// is the link force amplitude of the run).
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "analysis/benchlog.h"
#include "analysis/track_model.h"

namespace bedtwin::analysis {

struct ReduceOptions {
  int max_evaluations = 600;
  std::uint64_t ripple_seed = 7;
  std::function<void(const std::string&)> progress;
};

struct ReduceResult {
  ModelParameters model;
  bool single_sleeper = false;
  std::map<std::string, double> nrmse_before, nrmse_after;  // per channel, over the whole log
  double J_before = 0, J_after = 0;
  int evaluations = 0;
  json to_json() const;  // {"model": {...}, "fit": {...}}
};

ReduceResult identify_reduced_model(const BenchLog& log, const json& program, const ModelParameters& start = {},
                                    const ReduceOptions& o = {});

// A model file: {"model": {...}} as written by identify (or the bare parameter object).
ModelParameters read_model_file(const json& j);

}  // namespace bedtwin::analysis
