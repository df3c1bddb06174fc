// Blind diagnosis: for the null case and every cause of the library, a synthetic bench log with
// the effect hidden at a random physical magnitude goes to diagnose() with only the log and the
// base model. Required: the right name (no false alarm on the null case), the right sleeper or
// channel, the primary parameter within its stated tolerance (analysis/blind.cpp), and a
// held-out NRMSE reduction of at least 30 %.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <omp.h>

#include "analysis/blind.h"
#include "analysis/causes.h"
#include "analysis/reduce.h"
#include "analysis/synth.h"
#include "solver/common/atomic_file.h"

using namespace bedtwin::analysis;

class BlindDiagnosis : public ::testing::TestWithParam<std::string> {};

TEST_P(BlindDiagnosis, FindsTheHiddenEffect) {
  const std::string effect = GetParam();
  const auto dir = std::filesystem::temp_directory_path() / ("bedtwin-blind-" + std::to_string(::getpid()));
  const BlindCase c = run_blind_case(effect, 2026, dir.string());
  std::filesystem::remove_all(dir);
  SCOPED_TRACE(c.to_json().dump());
  SCOPED_TRACE(c.diagnosis.summary);
  if (effect == "none") {
    EXPECT_EQ(c.diagnosis.verdict, "none");
    return;
  }
  EXPECT_EQ(c.diagnosis.verdict, "cause");
  EXPECT_EQ(c.named, effect);
  EXPECT_TRUE(c.variant_ok);
  const BlindTolerance* tol = blind_tolerance(effect);
  ASSERT_NE(tol, nullptr);
  EXPECT_LE(c.parameter_error, tol->relative) << tol->parameter;
  EXPECT_GE(c.reduction, 0.30);
}

INSTANTIATE_TEST_SUITE_P(EveryCause, BlindDiagnosis,
                         ::testing::Values("none", "subgrade", "breakage", "usp_viscoelastic", "actuator_dynamics",
                                           "accelerometer_mount", "transducer_drift", "hanging_sleeper", "load_calibration"),
                         [](const auto& info) { return info.param; });

TEST(BlindDiagnosis, LibraryHasEveryRequiredCause) {
  for (const char* name : {"subgrade", "breakage", "usp_viscoelastic", "actuator_dynamics", "accelerometer_mount", "transducer_drift",
                           "hanging_sleeper", "load_calibration"}) {
    const Cause* c = find_cause(name);
    ASSERT_NE(c, nullptr) << name;
    EXPECT_FALSE(c->signature.empty()) << name;
    EXPECT_NE(blind_tolerance(name), nullptr) << name;
  }
}

// The model that made the data and the model that screens differ, as with a real bench: the
// log comes from the coupled DEM–MFBD run (900 clumps under a flexible sleeper with its pad,
// eight load cycles of 40 kN at 2 Hz; examples/coupled/sleeper-on-clumps-8-cycles.json) read
// through the sensors, and the screening model is the reduced model identified from it
// (bedtwin reduce; examples/models/reduced-from-coupled.json).

// Identification: the fitted reduced model reproduces the coupled run better than the literature
// parameters, the settlement by more than half and the acceleration too, while the force and
// pressure channels stay at their sensor-noise level (0.15 kN and 0.02 MPa on a load of about
// 14 kN RMS: NRMSE ≈ 0.015; measured at 600 evaluations: F4 0.015 → 0.011, acc_s4 1.29 → 0.68,
// set_s4 0.89 → 0.18, cost 0.69 → 0.17; an earlier log of a chattering-prone interface traded
// a little of the force for the acceleration, 0.015 → 0.016).
TEST(ReducedModel, IdentifiedFromTheCleanCoupledRun) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const BenchLog log = read_bench_log(src + "/examples/bench-logs/coupled-clean");
  ReduceOptions ro;
  ro.max_evaluations = 600;  // as bedtwin reduce; at 300 the fit is not yet through the acceleration (J 0.51×)
  const ReduceResult r = identify_reduced_model(log, json(), {}, ro);
  EXPECT_TRUE(r.single_sleeper);
  EXPECT_LT(r.J_after, 0.5 * r.J_before);
  EXPECT_LT(r.nrmse_after.at("set_s4"), 0.5 * r.nrmse_before.at("set_s4"));
  EXPECT_LT(r.nrmse_after.at("acc_s4"), 0.9 * r.nrmse_before.at("acc_s4"));
  for (const char* ch : {"F4", "P4"}) EXPECT_LT(r.nrmse_after.at(ch), 0.03) << ch;
}

// What the linear reduced model cannot represent of the coupled bed (its load-dependent
// stiffness and the ringing when the sleeper re-engages the bed each cycle) is reported as
// unexplained, in the channels where it lies, and no cause of the library is named for it.
TEST(BlindDiagnosisCoupled, ReportsWhatTheReducedModelCannotRepresent) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  DiagnoseOptions o;
  o.model = read_model_file(json::parse(bedtwin::read_file(src + "/examples/models/reduced-from-coupled.json")));
  const Diagnosis d = diagnose(read_bench_log(src + "/examples/bench-logs/coupled-clean"), json(), o);
  EXPECT_EQ(d.verdict, "unexplained") << d.summary;
  EXPECT_TRUE(d.chosen.empty());
  EXPECT_NE(d.summary.find("acc_s4"), std::string::npos) << d.summary;
  EXPECT_NE(d.summary.find("set_s4"), std::string::npos) << d.summary;
  EXPECT_EQ(d.summary.find("F4 ("), std::string::npos) << d.summary;  // the force is reproduced
}

// The coupled run whose actuator delivered 0.85× the commanded force (tests/data/blind/
// coupled-run-b.truth.json), diagnosed with the reduced model identified from the clean coupled
// run. The reduced model's settlement law has the study's load exponent (2.5); the coupled bed
// settled far less than 0.85^2.5 = 0.67× under the smaller load (17.8 mm against its own clean
// run's 19.9 mm, 0.89×), so the exponent is fitted with the gain (measured 0.63 ± 0.18). Required: the
// verdict names load_calibration alone, the gain within the blind tolerance (3 %), the force
// channel's residual removed, and every channel the cause acts on closer to the log. The overall held-out NRMSE falls less than on the reduced
// model's own logs (measured 25.2 %, required 10 %): it is dominated by the acceleration, whose
// coupled-bed ringing fell by half at the smaller load (RMS 1.60 → 0.85 m/s² over the later
// cycles of the log's run and its clean one) where the linear reduced model's scales with the load (docs/diagnosis.md).
TEST(BlindDiagnosisCoupled, NamesTheLoadGainOfACoupledRun) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const double truth = json::parse(bedtwin::read_file(src + "/tests/data/blind/coupled-run-b.truth.json"))["parameters"]["gain"];
  DiagnoseOptions o;
  o.model = read_model_file(json::parse(bedtwin::read_file(src + "/examples/models/reduced-from-coupled.json")));
  const Diagnosis d = diagnose(read_bench_log(src + "/examples/bench-logs/coupled-run-b"), json(), o);
  ASSERT_EQ(d.verdict, "cause") << d.summary;
  ASSERT_EQ(d.chosen.size(), 1u) << d.summary;
  const CauseFit& gain = d.chosen.front();
  ASSERT_EQ(gain.name, "load_calibration") << d.summary;
  EXPECT_NEAR(gain.values.at(0), truth, blind_tolerance("load_calibration")->relative * truth) << d.summary;
  EXPECT_LT(gain.held_nrmse.at("F4"), 0.05) << d.summary;  // 0.30 with the base model
  for (const char* ch : {"acc_s4", "set_s4"}) EXPECT_LT(gain.held_nrmse.at(ch), 0.95 * d.base_held.at(ch)) << ch << "\n" << d.summary;
  EXPECT_LT(std::sqrt(d.final_J_held), 0.9 * std::sqrt(d.base_J_held)) << d.summary;
}

// The coupled run whose actuator lagged its command by 35 ms (tests/data/blind/coupled-run-c.truth.json,
// sixteen cycles), diagnosed with the reduced model identified from the clean coupled run. In
// cycle 5 that run's bed gave way under the sleeper (trough settlement 20.6 → 29.4 mm, contacts
// 8 → 14), which its clean run did not; no cause of the library is such a collapse, and the
// hanging sleeper at the top of its gap range (6 mm) stands in for the extra settlement. Measured:
// verdict ambiguous between that (at its bound, and flagged so) and actuator_dynamics, the lag
// 33.9 ± 2.4 ms. Required: the
// actuator named (alone or as one of the two), its lag within the blind tolerance (15 %), and
// the force and pressure residuals removed with it (0.093 → 0.013 and 0.094 → 0.020 measured).
TEST(BlindDiagnosisCoupled, FindsTheActuatorLagOfACoupledRunWhoseBedGaveWay) {
  const std::string src = BEDTWIN_SOURCE_DIR;
  const double truth = json::parse(bedtwin::read_file(src + "/tests/data/blind/coupled-run-c.truth.json"))["parameters"]["lag_ms"];
  DiagnoseOptions o;
  o.model = read_model_file(json::parse(bedtwin::read_file(src + "/examples/models/reduced-from-coupled.json")));
  const Diagnosis d = diagnose(read_bench_log(src + "/examples/bench-logs/coupled-run-c"), json(), o);
  ASSERT_TRUE(d.verdict == "cause" || d.verdict == "ambiguous") << d.summary;
  const CauseFit* lag = nullptr;
  for (const auto& c : d.chosen)
    if (c.name == "actuator_dynamics") lag = &c;
  ASSERT_NE(lag, nullptr) << d.summary;
  EXPECT_NEAR(lag->values.at(0), truth, blind_tolerance("actuator_dynamics")->relative * truth) << d.summary;
  EXPECT_GT(d.base_held.at("F4"), 0.06) << d.summary;
  EXPECT_LT(lag->held_nrmse.at("F4"), 0.03) << d.summary;
  EXPECT_LT(lag->held_nrmse.at("P4"), 0.04) << d.summary;
  // The lag is fitted inside its range; a rival that stands in for the collapse ends at the top
  // of its range and says so (measured: the gap at 6 mm), a sign it is not the mechanism.
  EXPECT_EQ(lag->at_bound.at(0), 0) << d.summary;
  const CauseFit* gap = nullptr;
  for (const auto& c : d.ranked)
    if (c.name == "hanging_sleeper") gap = &c;
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->at_bound.at(0), 1) << d.summary;
  for (const auto& c : d.chosen)
    if (c.name == "hanging_sleeper") EXPECT_NE(d.summary.find("mm at the top of its range"), std::string::npos) << d.summary;
  for (const auto& c : d.to_json()["candidates"])
    if (c["name"] == "hanging_sleeper") EXPECT_EQ(c["at_bound"]["gap_mm"], "upper");
    else if (c["name"] == "actuator_dynamics") EXPECT_TRUE(c["at_bound"].empty());
}

// A discrepancy no cause of the library makes — a 7.3 Hz disturbance of 60 µm on one settlement
// transducer — is reported as unexplained, naming the channel and the residual's frequency.
TEST(BlindDiagnosis, NamesAnUnexplainedResidual) {
  SynthSpec spec;
  spec.seed = 6;
  SynthResult s = synthesize(spec);
  for (auto& c : s.log.channels)
    if (c.name == "set_s4")
      for (std::size_t i = 0; i < c.values.size(); ++i)
        if (std::isfinite(c.values[i])) c.values[i] += 60e-6 * std::sin(2 * std::numbers::pi * 7.3 * s.log.time[i]);
  const Diagnosis d = diagnose(s.log, json(), {});
  EXPECT_EQ(d.verdict, "unexplained") << d.summary;
  EXPECT_NE(d.summary.find("set_s4"), std::string::npos) << d.summary;
  const auto at = d.summary.find("residual peak at ");
  ASSERT_NE(at, std::string::npos) << d.summary;
  EXPECT_NEAR(std::stod(d.summary.substr(at + 17)), 7.3, 0.6);  // Welch bins of 0.5 Hz
}

// Deterministic whatever the thread count: the candidates are fitted in parallel, the result is
// the same to the last bit with one thread and with two.
TEST(BlindDiagnosis, SameResultOnOneAndTwoThreads) {
  SynthSpec spec;
  spec.seed = 31;
  spec.effect.name = "hanging_sleeper";
  spec.program = default_bench_program(20.0, 12.0);
  const SynthResult s = synthesize(spec);
  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    json j = diagnose(s.log, json(), {}).to_json();
    j.erase("wall_s");
    return j.dump();
  };
  const std::string one = run(1), two = run(2);
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(one, two);
}
