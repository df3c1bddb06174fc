#pragma once
#include <vector>

#include "solver/verify/report.h"

namespace bedtwin::dem {
// DEM verification cases: Hertz impacts, restitution, oblique impact, incline, rolling
// friction, clump mass properties, rigid-body rotation, energy conservation and balance.
std::vector<verify::Case> verification_cases();
}  // namespace bedtwin::dem
