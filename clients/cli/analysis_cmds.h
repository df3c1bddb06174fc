#pragma once
// The CLI's analysis commands: synth-bench, compare, diagnose (docs/diagnosis.md).
#include <CLI/CLI.hpp>
#include <functional>

namespace bedtwin::cli {

// Adds the commands; returns a function that runs the chosen one (or -1 when none was chosen).
std::function<int()> add_analysis_commands(CLI::App& app);

}  // namespace bedtwin::cli
