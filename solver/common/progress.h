#pragma once
// Terminal progress for long runs: steps, simulated time, rate and ETA, redrawn at most a few
// times per second on a terminal; silent when stderr is not a terminal or when quiet.
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace bedtwin {

class Progress {
 public:
  Progress(std::string label, std::int64_t total, bool quiet)
      : label_(std::move(label)), total_(total), enabled_(!quiet && ::isatty(STDERR_FILENO)),
        start_(Clock::now()), last_(start_) {}
  ~Progress() { finish(); }

  void update(std::int64_t done, double sim_time) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (done < total_ && now - last_ < std::chrono::milliseconds(250)) return;
    last_ = now;
    const double el = std::chrono::duration<double>(now - start_).count();
    const double rate = el > 0 ? done / el : 0.0;
    const double eta = rate > 0 ? (total_ - done) / rate : 0.0;
    std::fprintf(stderr, "\r[%s] step %lld/%lld  t=%.4g s  %.0f steps/s  ETA %.0f s   ", label_.c_str(),
                 static_cast<long long>(done), static_cast<long long>(total_), sim_time, rate, eta);
    std::fflush(stderr);
    drawn_ = true;
  }
  void finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  std::int64_t total_;
  bool enabled_;
  bool drawn_ = false;
  Clock::time_point start_, last_;
};

}  // namespace bedtwin
