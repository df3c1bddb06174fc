#pragma once
// Closed-form beam references for the FE verification.
#include <vector>

namespace bedtwin::mfbd {

struct BeamSection {
  double E, G, density, area, inertia;  // Pa, Pa, kg/m³, m², m⁴ (bending about the loaded axis)
  double shear_coefficient;             // κ (Cowper: 10(1 + ν)/(12 + 11ν) for a rectangle)
};

double cowper_rectangle(double poisson_ratio);

// Free–free bending frequencies (Hz) of a Timoshenko beam (shear deformation and rotary
// inertia), the first `count` non-zero roots of the frequency determinant of
// EIψ'' + κGA(w' − ψ) + ρIω²ψ = 0, κGA(w'' − ψ') + ρAω²w = 0 with M = V = 0 at both ends.
std::vector<double> timoshenko_free_free_hz(const BeamSection& s, double length, int count);
// Euler–Bernoulli free–free frequencies (β_n L = 4.7300, 7.8532, 10.9956, ...).
std::vector<double> euler_bernoulli_free_free_hz(const BeamSection& s, double length, int count);

// A free–free Euler–Bernoulli beam on a Winkler foundation (modulus k, N/m², i.e. bedding
// modulus × width) under point loads P_i at x_i (Hetényi 1946): deflection w(x), positive in
// the load's direction. Exact piecewise solution of EI w'''' + k w = Σ P_i δ(x − x_i).
class WinklerBeam {
 public:
  WinklerBeam(double EI, double k, double length, std::vector<double> load_x, std::vector<double> loads);
  double deflection(double x) const;
  double lambda() const { return lambda_; }

 private:
  double EI_, k_, L_, lambda_;
  std::vector<double> cuts_;     // segment boundaries, ascending
  std::vector<double> coef_;     // 4 per segment
};

}  // namespace bedtwin::mfbd
