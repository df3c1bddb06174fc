#pragma once
// Verification report: each case compares a computed value with a reference (analytic
// solution, published benchmark or measured value) under a stated tolerance. The same cases
// run in the test suite and in `bedtwin verify`.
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
Result relative(std::string name, std::string reference, double ref, double value, double tol,
                std::string unit = "");
// Absolute comparison |value − ref| <= tol.
Result absolute(std::string name, std::string reference, double ref, double value, double tol,
                std::string unit = "");

struct Case {
  std::string name;
  std::function<std::vector<Result>()> run;
};

// All registered cases (DEM now; other modules add theirs here).
const std::vector<Case>& all_cases();
std::vector<Result> run(const std::string& filter = "");

}  // namespace bedtwin::verify
