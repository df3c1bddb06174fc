#pragma once
// The library of candidate causes of a discrepancy between the model and the bench
// (docs/diagnosis.md). Each is a physical extension of the reduced model (track_model.h) with
// parameters in stated units and ranges, a documented signature in the data, and, where the
// data cannot tell it from another cause, the measurement that would.
#include <functional>
#include <string>
#include <vector>

#include "analysis/track_model.h"

namespace bedtwin::analysis {

struct CauseParameter {
  std::string name, unit;
  double lo, hi;          // fit bounds, in `unit`
  double synth_lo, synth_hi;  // the range the synthetic bench draws from (clearly present)
  bool log_scale;
  bool symmetric = false;  // the synthetic bench also draws the negative of the range
};

struct Cause {
  std::string name, title, signature;
  std::vector<CauseParameter> parameters;
  std::vector<std::string> variants;  // discrete choices (a sleeper, a channel); empty: none
  bool sensor_only = false;           // changes readings only: no new simulation needed
  // Sets the extension on `e` from parameter values in their units.
  std::function<void(Extensions& e, const std::vector<double>& x, const std::string& variant)> apply;
  // Whether the cause can act in this model (a viscoelastic pad needs a pad).
  std::function<bool(const ModelParameters&)> applicable = [](const ModelParameters&) { return true; };
};

const std::vector<Cause>& cause_library();
const Cause* find_cause(const std::string& name);  // nullptr: unknown

// The measurement that separates two causes the data could not tell apart.
std::string separating_measurement(const std::string& a, const std::string& b);

}  // namespace bedtwin::analysis
