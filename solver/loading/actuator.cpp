#include "solver/loading/actuator.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace bedtwin::loading {

FirstOrderLag::FirstOrderLag(std::function<double(double)> command, double tau, double h)
    : u_(std::move(command)), tau_(tau), h_(h) {
  if (!(tau >= 0.0) || !std::isfinite(tau)) throw std::invalid_argument("actuator lag: τ must be finite and ≥ 0, not " + std::to_string(tau));
  if (!(h > 0.0) || !std::isfinite(h)) throw std::invalid_argument("actuator lag: the grid step must be finite and > 0");
  if (tau_ > 0) gain_ = -std::expm1(-h_ / tau_), decay_ = 1.0 - gain_;
  restart();
}

void FirstOrderLag::restart() {
  k_ = 0;
  uk_ = u_(0.0);
  yk_ = uk_;
}

// Over one interval the command is u(s) = u_k + m·s (s the time since t_k); the exact solution
// from y_k is y(s) = u(s) − m·τ·(1 − e^{−s/τ}) + (y_k − u_k)·e^{−s/τ}: the particular solution
// u − m·τ plus the decaying free part that meets y_k at s = 0.
void FirstOrderLag::advance() {
  const double u1 = u_(static_cast<double>(k_ + 1) * h_);
  const double m = (u1 - uk_) / h_;
  yk_ = u1 - m * tau_ * gain_ + (yk_ - uk_) * decay_;
  uk_ = u1;
  ++k_;
}

double FirstOrderLag::operator()(double t) {
  if (tau_ == 0.0) return u_(t);
  if (!(t >= 0.0) || !std::isfinite(t) || t / h_ > 1e15)
    throw std::invalid_argument("actuator lag: asked at t = " + std::to_string(t) + " s, outside [0, 1e15 steps]");
  // A time within a millionth of a step of a grid point is that grid point, so a step time
  // summed by the integrator and one computed as k·h give the same force.
  const double x = t / h_;
  std::int64_t k = static_cast<std::int64_t>(std::floor(x));
  const double nearest = std::round(x);
  const bool on_grid = std::abs(x - nearest) <= 1e-6;
  if (on_grid) k = static_cast<std::int64_t>(nearest);
  if (k < k_) restart();
  while (k_ < k) advance();
  if (on_grid) return yk_;
  const double s = t - static_cast<double>(k_) * h_;
  const double u1 = u_(static_cast<double>(k_ + 1) * h_);
  const double m = (u1 - uk_) / h_, g = -std::expm1(-s / tau_);
  return uk_ + m * s - m * tau_ * g + (yk_ - uk_) * (1.0 - g);
}

}  // namespace bedtwin::loading
