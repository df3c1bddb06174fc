#pragma once
// Verification of the coupled solver's parts (run by the suite and `bedtwin verify`): the rails
// stepped apart from the sleepers against the track solved as one system.
#include <vector>

#include "solver/verify/report.h"

namespace bedtwin::coupling {

// Three type III sleepers (hex8, 16 × 2 × 2, guided) on a Winkler bed of 100 MN/m (60 kN·s/m)
// under their bottoms, two CHN60 rails on the default rail pads at 600 mm with free ends 0.3 m
// beyond, the middle sleeper loaded on its plates 0–100 kN at 10 Hz after a 20 ms ramp; Newmark.
// Stepped apart (TrackRails) and as one system over `duration`: the largest difference of the
// loaded sleeper's seat, of its neighbour's (which the rails lift and push) and of the rail over
// the load, each relative to that one's largest motion in the joined solution.
struct RailsDeviation {
  double loaded = 0, neighbour = 0, rail = 0;
  double loaded_peak = 0, neighbour_peak = 0;  // m, of the joined solution
};
RailsDeviation rails_against_joined(double dt, double duration);

std::vector<verify::Case> verification_cases();

}  // namespace bedtwin::coupling
