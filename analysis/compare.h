#pragma once
// Simulation against measurement (docs/diagnosis.md): align in time, resample, and score each
// channel. Deterministic channels (forces, pressure, displacements) are compared sample by
// sample: NRMSE = RMS(sim − meas) / std(meas) over a window. Acceleration is broadband and
// stochastic (servo ripple, contact rattle), so it is compared by its spectrum: the third-octave
// band RMS between acc_band_lo and acc_band_hi, NRMSE = ‖A_sim − A_meas‖ / ‖A_meas‖ over bands.
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "analysis/benchlog.h"
#include "analysis/track_model.h"
#include "solver/loading/loading.h"

namespace bedtwin::analysis {

struct CompareOptions {
  double train_fraction = 0.6;  // of the main cyclic stage; the rest is held out
  double acc_band_lo = 20.0, acc_band_hi = 500.0;  // Hz
  double welch_segment_s = 0.5;
  double shift_search_s = 0.08;  // refinement of the alignment around the cross-correlation
};

struct MeasuredChannel {
  std::string name, quantity, unit;  // unit: SI
  int sleeper = 0;
  std::vector<double> t, v;  // log time, SI value: the channel's samples (missing ones left out)
  double rate = 0.0;         // Hz (median)
  bool spectral = false;     // acceleration
};

struct Aligned {
  std::vector<double> t, meas, sim;  // program time
};

class Comparator {
 public:
  Comparator(const BenchLog& log, const loading::LoadingProgram& program, const CompareOptions& o = {});

  // Program time = log time + shift. The coarse shift comes from cross-correlating the measured
  // actuator force (or oil pressure) with the commanded one.
  double coarse_shift() const { return coarse_shift_; }
  std::string aligned_on() const { return align_channel_; }
  // The program-time span a simulation must cover.
  double log_start() const { return t_log0_ + coarse_shift_; }  // program time of the first sample
  double sim_start() const { return t_log0_ + coarse_shift_ - 2 * o_.shift_search_s; }
  double sim_end() const { return t_log1_ + coarse_shift_ + 2 * o_.shift_search_s; }
  struct Window {
    double t0, t1;  // program time
  };
  Window train() const { return train_; }
  Window held_out() const { return held_; }
  double cycles(double t_prog) const { return program_.cycles_at(t_prog); }

  struct Score {
    double shift = 0.0;
    std::map<std::string, double> train, held;  // NRMSE per channel
    double J_train = 0.0, J_held = 0.0;         // mean of NRMSE² over channels
  };
  // Refines the shift on the alignment channel for this simulation, then scores both windows.
  Score score(const SimResult& sim) const;
  double refine_shift(const SimResult& sim) const;
  std::map<std::string, double> nrmse(const SimResult& sim, double shift, Window w) const;

  // Every metric of every channel over a window (JSON: docs/diagnosis.md).
  json metrics(const SimResult& sim, double shift, Window w) const;
  Aligned aligned(const SimResult& sim, double shift, const std::string& channel, Window w) const;
  // Third-octave band RMS of measurement and simulation (acceleration channels).
  json bands(const SimResult& sim, double shift, const std::string& channel, Window w) const;
  // NRMSE floor of each deterministic channel from its sensor noise (first differences).
  std::map<std::string, double> noise_floor(Window w) const;

  const std::vector<MeasuredChannel>& channels() const { return channels_; }
  const loading::LoadingProgram& program() const { return program_; }
  double main_frequency() const;

 private:
  const MeasuredChannel* find(const std::string& name) const;
  double channel_nrmse(const MeasuredChannel& m, const SimResult& sim, double shift, Window w) const;
  std::vector<double> sim_bands(const MeasuredChannel& m, const SimResult& sim, double shift, Window w) const;
  std::vector<double> meas_bands(const MeasuredChannel& m, double shift, Window w) const;

  loading::LoadingProgram program_;
  CompareOptions o_;
  std::vector<MeasuredChannel> channels_;
  std::string align_channel_;
  double coarse_shift_ = 0.0, t_log0_ = 0.0, t_log1_ = 0.0;
  Window train_{}, held_{};
  std::map<std::string, std::vector<double>> train_bands_, held_bands_;  // measured, per spectral channel
};

}  // namespace bedtwin::analysis
