#include "solver/verify/report.h"

#include <cmath>

#include "solver/dem/verification.h"

namespace bedtwin::verify {

Result relative(std::string name, std::string reference, double ref, double value, double tol,
                std::string unit) {
  Result r{std::move(name), std::move(reference), ref, value, tol, false, std::move(unit), false};
  r.pass = std::isfinite(value) && std::abs(value - ref) <= tol * std::abs(ref);
  return r;
}

Result absolute(std::string name, std::string reference, double ref, double value, double tol,
                std::string unit) {
  Result r{std::move(name), std::move(reference), ref, value, tol, true, std::move(unit), false};
  r.pass = std::isfinite(value) && std::abs(value - ref) <= tol;
  return r;
}

const std::vector<Case>& all_cases() {
  static const std::vector<Case> cases = [] {
    std::vector<Case> c;
    for (auto& k : dem::verification_cases()) c.push_back(k);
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
