#pragma once
// Verification report: each case compares a computed value with a reference (analytic
// solution, published benchmark or measured value) under a stated tolerance. The same cases
// run in the test suite and in `bedtwin verify`.
#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace bedtwin::verify {

struct Result {
  std::string name;       // e.g. "dem/hertz_sphere_sphere/max_force"
  std::string reference;  // what the value is compared with, and its source
  double reference_value = 0.0;
  double value = 0.0;
  double tolerance = 0.0;  // relative unless `absolute`
  bool absolute = false;
  std::string unit;
  bool pass = false;
};

// Relative comparison |value − ref| <= tol·|ref|.
inline Result relative(std::string name, std::string reference, double ref, double value, double tol,
                       std::string unit = "") {
  Result r{std::move(name), std::move(reference), ref, value, tol, false, std::move(unit), false};
  r.pass = std::isfinite(value) && std::abs(value - ref) <= tol * std::abs(ref);
  return r;
}
// Absolute comparison |value − ref| <= tol.
inline Result absolute(std::string name, std::string reference, double ref, double value, double tol,
                       std::string unit = "") {
  Result r{std::move(name), std::move(reference), ref, value, tol, true, std::move(unit), false};
  r.pass = std::isfinite(value) && std::abs(value - ref) <= tol;
  return r;
}

struct Case {
  std::string name;
  std::function<std::vector<Result>()> run;
};

// All registered cases: DEM, MFBD, bed and coupling (bedtwin_verify).
const std::vector<Case>& all_cases();
std::vector<Result> run(const std::string& filter = "");

}  // namespace bedtwin::verify
