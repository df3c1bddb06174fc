#pragma once
// The reduced bench model (docs/diagnosis.md): a multi-layer lumped track model of the bench's
// seven sleepers, fast enough to screen model extensions in the loop of a fit.
//
// Per sleeper position i = 1..7, vertical motion only (the study: rails and sleepers move
// vertically), displacement positive downward:
//   rail node (both rails over one bay) —rail pad— sleeper —USP or ballast contact— ballast mass
//   —ballast stiffness— base (rigid in the study's model), ballast masses coupled by shear springs,
//   rail nodes coupled by the rails' bending stiffness (Euler–Bernoulli, finite differences).
// Actuators F3–F5 press on sleepers 3–5 through a hydraulic stage (command → delivered force)
// with broadband servo ripple. Permanent settlement follows a densification law driven by the
// peak sleeper–ballast force and is added to the transducer readings (it does not feed back
// into the dynamics). Every number is a parameter with its source in ModelParameters.
//
// The eight model extensions the diagnosis screens (Extensions) change this model physically:
// a compliant damped subgrade under the ballast, breakage settlement, a viscoelastic (Zener) pad,
// first-order actuator lag, accelerometer mounting resonance, transducer drift, an initial gap
// under a sleeper, and a pressure→force calibration gain.
#include <array>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "solver/loading/loading.h"

namespace bedtwin::analysis {

using nlohmann::json;

struct ModelParameters {
  // Geometry and masses.
  double sleeper_spacing = 0.6;    // m [paper]
  double sleeper_mass = 340.0;     // kg, type III [literature: 340–360]
  double rail_mass_per_m = 60.64;  // kg/m per rail, CHN60 [literature]
  double rail_EI = 2.059e11 * 3.217e-5;  // N·m² per rail, CHN60 [literature]
  // Per sleeper (both rail seats): Zhai et al. 2004 values per rail seat × 2 [literature].
  double rail_pad_k = 2 * 65e6, rail_pad_c = 2 * 75e3;       // N/m, N·s/m
  double ballast_mass = 2 * 531.4;                           // kg (vibrating ballast mass)
  double ballast_k = 2 * 137.75e6, ballast_c = 2 * 58.8e3;   // to the base
  double ballast_shear_k = 2 * 78.4e6, ballast_shear_c = 2 * 80e3;  // between neighbours
  // Sleeper–ballast link: the USP when fitted (static stiffness, [paper] 80 kN/mm), otherwise the
  // sleeper–ballast contact stiffness (chosen stiff against the ballast spring).
  bool usp = true;
  double usp_k = 80e6, usp_c = 20e3;         // N/m, N·s/m (the base pad is a linear spring-dashpot)
  double contact_k = 1.0e9, contact_c = 60e3;
  double gravity = 9.80665;
  // Hydraulic ripple of the servo actuators: white force noise through a one-pole low-pass, rms as
  // a fraction of the stage amplitude (a broadband excitation the bench always has).
  double ripple_fraction = 0.004, ripple_cutoff_Hz = 400.0;
  // Densification settlement of sleeper i (the study's fast initial and slow later stage, no
  // crushing): S = (P/P_ref)^n · [s1·(1 − e^(−N/N1)) + s2·ln(1 + N/N2)], P the sleeper–ballast
  // force amplitude (per-cycle peak of the low-passed link force, averaged over the cycles so far),
  // N the load cycles. Defaults put sleeper 4 at ≈ 4.7 mm after 10
  // cycles at 20 MPa (the study: 4.55–5.05 mm) with the study's F^2.5 load sensitivity [derived].
  double settle_s1 = 3.5e-3, settle_N1 = 2.0, settle_s2 = 0.5e-3, settle_N2 = 1.0;
  double settle_P_ref = 190e3, settle_n = 2.5;  // P_ref: sleeper 4's peak at 20 MPa with USP
  double settle_envelope_Hz = 10.0;  // the link force is low-passed at this frequency for P
  double ballast_point_fraction = 0.9;  // the stone 15 mm below the sleeper follows 90 % of it
  double dt = 2e-4;                      // s, integration step (Newmark, average acceleration)

  json to_json() const;
  static ModelParameters from_json(const json& j, const std::string& path = "model");  // missing keys: defaults
};

// Applies a log's "configuration" object (usp, usp_stiffness_kN_per_mm, sleeper_spacing_mm).
void apply_configuration(ModelParameters& p, const json& configuration);

// The model extensions (each off unless set).
struct Extensions {
  bool subgrade = false;
  double subgrade_k = 155e6, subgrade_c = 62.3e3, subgrade_mass = 620.0;  // per sleeper
  bool breakage = false;
  double breakage_rate = 0.0;  // m per cycle at P_ref, ∝ (P/P_ref)^settle_n (and gain^n of a calibration)
  bool usp_viscoelastic = false;
  double usp_dynamic_ratio = 1.5, usp_loss_factor = 0.15;  // at the main loading frequency
  bool actuator = false;
  double actuator_tau = 0.0;  // s, first-order lag command → force
  bool mount = false;
  double mount_f = 400.0, mount_zeta = 0.05;  // accelerometer mounting resonance
  bool drift = false;
  std::string drift_channel = "set_s4";
  double drift_rate = 0.0;  // m/s, added to that transducer's reading
  double drift_t0 = -1e300;  // program time the transducer was zeroed (default: the simulation's start)
  bool hanging = false;
  int hanging_sleeper = 4;
  double hanging_gap = 0.0;  // m
  bool calibration = false;
  double calibration_gain = 1.0;  // delivered force / table force
  // The settlement law's load exponent n under the recalibrated load (< 0: the model's
  // settle_n), in place of the model's: the gain scales the settlement by gain^n. One load level
  // cannot identify n, so a gain that changes the load fits it alongside.
  double calibration_load_exponent = -1.0;

  json to_json() const;  // only the extensions that are on
};

struct SimOptions {
  double t_start = 0.0;  // program time of the first output sample (may be negative: at rest)
  double t_end = -1.0;   // < 0: the program's end
  std::uint64_t ripple_seed = 1;
};

// Model outputs at each integration step, in SI and the bench log's sign conventions.
struct SimResult {
  std::vector<double> time;  // program time
  std::map<std::string, std::vector<double>> channels;  // F3 F4 F5 P4 acc_s4 set_s3..5 disp_b4, plus acc_b4
  std::map<std::string, std::string> quantity;           // channel → bench-log quantity
  std::array<double, 7> peak_link_force{};               // N, per sleeper (low-passed)
  double dt = 0.0;
};

SimResult simulate(const ModelParameters& p, const Extensions& e, const loading::LoadingProgram& program,
                   const SimOptions& o = {});

// The sensor-side extensions (accelerometer mount, transducer drift) on an existing result: they
// change readings, not the track, so screening them needs no new simulation. simulate() applies
// them itself; call this on a result simulated without them.
void apply_sensor_effects(SimResult& r, const Extensions& e);

// The lowest natural frequencies of the undamped model with its extensions (Hz, ascending).
std::vector<double> natural_frequencies(const ModelParameters& p, const Extensions& e);

}  // namespace bedtwin::analysis
