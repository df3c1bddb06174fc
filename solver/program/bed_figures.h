#pragma once
// Pictures of beds and of runs on them (PNG, cairo): the bed's cross-section, and a run's load,
// settlement and monitoring-point accelerations. Written by `bedtwin bed ...` and the bed jobs.
#include <string>

#include "solver/bed/builder.h"
#include "solver/probes/probes.h"

namespace bedtwin::program {

// The bed cut across the track through the middle sleeper's centre: each sphere the plane cuts
// drawn as its section (radius √(r² − d²)), coloured by stone; the sleeper, the profile and the
// control volume drawn over it.
void write_section_png(const bed::Bed& bed, const std::string& path);

// Load and reaction, settlement, and the monitoring points' acceleration against time.
void write_run_png(const probes::BedRun& run, const std::string& path);

}  // namespace bedtwin::program
