#pragma once
// Verification cases of the bench-scenario pieces (bedtwin verify, and the test suite).
#include <vector>

#include "solver/verify/report.h"

namespace bedtwin::bed {

std::vector<verify::Case> verification_cases();

}  // namespace bedtwin::bed
