#pragma once
// The synthetic bench (docs/diagnosis.md): a bench log made by a model with one chosen effect at
// a physical magnitude, read through realistic sensors — anti-alias filtering, noise,
// quantisation, the bench's sample rates — and started at an unknown offset before the program.
// The log carries no trace of the effect: not in its name, metadata or layout.
#include <cstdint>
#include <map>
#include <random>
#include <nlohmann/json.hpp>
#include <string>

#include "analysis/benchlog.h"
#include "analysis/track_model.h"

namespace bedtwin::analysis {

struct EffectChoice {
  std::string name = "none";
  std::map<std::string, double> parameters;  // in the cause's units; missing: drawn at random
  std::string variant;                       // sleeper or channel; empty: drawn at random
};

// "NAME" or "NAME=param:value,param:value,sleeper:4" (variant key: sleeper or channel).
EffectChoice parse_effect(const std::string& text);

struct SensorModel {
  double acc_rate = 2000.0, force_rate = 1000.0, disp_rate = 200.0;  // Hz
  double acc_noise = 0.03, acc_step = 0.005;            // m/s² rms, quantisation step
  double force_noise = 150.0, force_step = 10.0;        // N
  double pressure_noise = 0.02e6, pressure_step = 1e3;  // Pa
  double disp_noise = 1.5e-6, disp_step = 1e-6;         // m
};

struct SynthSpec {
  EffectChoice effect;
  std::uint64_t seed = 1;
  json program;        // {"type": "bench", "loading": {...}}; empty: the default 20 MPa, 2 Hz program
  json configuration;  // {"usp": true, "usp_stiffness_kN_per_mm": 80, ...}; empty: the study's
  ModelParameters model;
  SensorModel sensors;
  std::string name;  // the log's name; empty: "bench run <seed>"
};

struct SynthResult {
  BenchLog log;
  json truth;  // the effect, its parameters, the offset: never written into the log
};

json default_bench_program(double pressure_MPa = 20.0, double cycles = 30.0);
SynthResult synthesize(const SynthSpec& spec);

// A model's channels (F3–F5, P4, acc_s4, set_s3–5, disp_b4, whichever it has) read through the
// sensors into a bench log from program time t_prog0 (log time 0) to t_prog1.
BenchLog read_through_sensors(const SimResult& sim, const SensorModel& s, double t_prog0, double t_prog1, const std::string& name,
                              const json& configuration, const json& program, std::mt19937_64& rng);

// A coupled DEM–MFBD run (`bedtwin couple`, its series.csv) as a model result with the bench's
// channels of the middle sleeper: F4 (actuator load), P4 (the program's command through the
// calibration: the oil pressure the operator set), acc_s4, set_s4; disp_b4 from the scene's
// point b4; F3, F5, set_s3, set_s5 where sleepers 3 and 5 are flexible too (bed.sleepers). Sensor-side effects
// (accelerometer_mount, transducer_drift) may be applied to it.
SimResult coupled_run_channels(const std::string& series_csv, const loading::LoadingProgram& program);

// The bench log of a coupled run: its channels through the sensors, recording from t = 0 of the
// coupled run (the program's start) to its end. `effect` may name a sensor-side cause only (the
// physical ones belong in the coupled scene).
SynthResult synthesize_from_coupled(const std::string& run_dir, const json& program, const json& configuration,
                                    const EffectChoice& effect, std::uint64_t seed, const SensorModel& sensors,
                                    const std::string& name);

}  // namespace bedtwin::analysis
