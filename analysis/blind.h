#pragma once
// Blind diagnosis cases: a synthetic bench log with a hidden effect goes to diagnose() with only
// the log and the base model; the result is scored against the hidden truth. The blind tests and
// the diagnosis benchmark (bedtwin bench diagnosis) both run these.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "analysis/diagnose.h"

namespace bedtwin::analysis {

// What a blind case must recover: the primary parameter within a relative tolerance (and the
// sleeper or channel where the cause has one).
struct BlindTolerance {
  std::string parameter;
  double relative;
};
const BlindTolerance* blind_tolerance(const std::string& cause);

struct BlindCase {
  std::string effect;  // the hidden one ("none" for the null case)
  std::uint64_t seed = 0;
  json truth;
  Diagnosis diagnosis;
  std::string named;        // the first named cause, or the verdict when none is named
  bool name_ok = false;     // the right cause (or "none" for the null case), verdict "cause"/"none"
  bool variant_ok = true;   // the right sleeper or channel
  double parameter_error = 0.0;  // relative error of the primary parameter
  bool parameter_ok = true;
  double reduction = 0.0;   // held-out NRMSE reduction
  bool pass() const;        // name, variant, parameter, and ≥ 30 % reduction (or none on none)
  json to_json() const;
};

// Writes the log under work_dir/<effect>-<seed>/, reads it back and diagnoses it.
BlindCase run_blind_case(const std::string& effect, std::uint64_t seed, const std::string& work_dir,
                         const DiagnoseOptions& o = {});

// `cases` blind cases cycling through none and every cause, seeds seed0, seed0 + 1, ...:
// confusion matrix, parameter errors, gains, pass rate.
json blind_benchmark(int cases, std::uint64_t seed0, const std::string& work_dir,
                     const std::function<void(const BlindCase&, int index)>& on_case = {});

}  // namespace bedtwin::analysis
