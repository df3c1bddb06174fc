#pragma once
// The CLI's bench-scenario commands: stones (templates), gradation (docs/bed.md).
#include <CLI/CLI.hpp>
#include <functional>

namespace bedtwin::cli {

// Adds the commands; returns a function that runs the chosen one (or -1 when none was chosen).
std::function<int()> add_bed_commands(CLI::App& app);

}  // namespace bedtwin::cli
