#include "solver/verify/report.h"

#include <cmath>

#include "solver/bed/verification.h"
#include "solver/coupling/verification.h"
#include "solver/dem/verification.h"
#include "solver/mfbd/verification.h"

namespace bedtwin::verify {

const std::vector<Case>& all_cases() {
  static const std::vector<Case> cases = [] {
    std::vector<Case> c;
    for (auto& k : dem::verification_cases()) c.push_back(k);
    for (auto& k : mfbd::verification_cases()) c.push_back(k);
    for (auto& k : bed::verification_cases()) c.push_back(k);
    for (auto& k : coupling::verification_cases()) c.push_back(k);
    return c;
  }();
  return cases;
}

std::vector<Result> run(const std::string& filter) {
  std::vector<Result> out;
  for (const Case& c : all_cases()) {
    if (!filter.empty() && c.name.find(filter) == std::string::npos) continue;
    for (Result& r : c.run()) out.push_back(std::move(r));
  }
  return out;
}

}  // namespace bedtwin::verify
