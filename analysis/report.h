#pragma once
// Reports of a comparison or a diagnosis: Markdown with PNG plots (overlay and residual per
// channel, the acceleration band spectrum) and the JSON result beside it.
#include <string>

#include "analysis/diagnose.h"

namespace bedtwin::analysis {

// Writes DIR/report.md, DIR/comparison.json and DIR/plots/*.png; returns the report's path.
std::string write_comparison_report(const std::string& dir, const BenchLog& log, const json& program, const ModelParameters& model);

// Writes DIR/report.md, DIR/diagnosis.json and DIR/plots/*.png; returns the report's path.
std::string write_diagnosis_report(const std::string& dir, const BenchLog& log, const json& program, const DiagnoseOptions& o,
                                   const Diagnosis& d);

}  // namespace bedtwin::analysis
