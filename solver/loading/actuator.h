#pragma once
// A servo-hydraulic actuator that lags its command: the delivered force y follows the commanded
// force u as a first-order system, τ·dy/dt + y = u(t), starting settled on the command,
// y(0) = u(0) (the reduced track model's hydraulics start the same way, analysis/track_model.cpp).
// At a loading frequency f the cyclic part is attenuated to 1/√(1 + (2πfτ)²) and delayed by
// atan(2πfτ)/(2πf) while the mean passes unchanged: the diagnosis's actuator_dynamics
// (docs/diagnosis.md). Servo-hydraulic actuators at full load have τ ≈ 10–50 ms.
//
// The equation is solved exactly for a command taken linear between the points of a fixed grid
// t_k = k·h. The value at t depends on t alone, not on which times were asked before: a run
// resumed at any step gets the same force, bit for bit, as the run that went through. A time
// within 1e-6 of a step of a grid point is taken as that point (a step time summed by an
// integrator drifts off k·h by rounding); further off, the force between grid points is exact
// too and continuous.
#include <cstdint>
#include <functional>

namespace bedtwin::loading {

class FirstOrderLag {
 public:
  // `tau` ≥ 0 in seconds (0: the command itself), `h` > 0 the grid step in seconds.
  FirstOrderLag(std::function<double(double)> command, double tau, double h);

  // The delivered force at t ≥ 0. Times are best asked in increasing order (each grid step is
  // taken once); an earlier time starts the integration again from 0.
  double operator()(double t);

  double tau() const { return tau_; }

 private:
  void restart();
  void advance();  // from grid point k_ to k_ + 1

  std::function<double(double)> u_;
  double tau_, h_, decay_ = 0, gain_ = 0;  // decay_ = e^{−h/τ}, gain_ = 1 − decay_
  std::int64_t k_ = 0;
  double uk_ = 0, yk_ = 0;  // command and delivered force at t_k
};

}  // namespace bedtwin::loading
