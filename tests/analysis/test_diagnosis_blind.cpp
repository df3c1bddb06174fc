// Blind diagnosis: for the null case and every cause of the library, a synthetic bench log with
// the effect hidden at a random physical magnitude goes to diagnose() with only the log and the
// base model. Required: the right name (no false alarm on the null case), the right sleeper or
// channel, the primary parameter within its stated tolerance (analysis/blind.cpp), and a
// held-out NRMSE reduction of at least 30 %.
#include <gtest/gtest.h>

#include <filesystem>

#include "analysis/blind.h"
#include "analysis/causes.h"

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
