#pragma once
// Verification cases of the flexible-body solver (run by the suite and `bedtwin verify`).
#include <vector>

#include "solver/verify/report.h"

namespace bedtwin::mfbd {

std::vector<verify::Case> verification_cases();

}  // namespace bedtwin::mfbd
