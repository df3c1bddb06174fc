// Bench logs per ../shared/bench-log-format.md: units to SI, missing cells, comments, the
// writer's round trip, and malformed logs refused naming the file, line or key.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "analysis/benchlog.h"
#include "solver/common/atomic_file.h"

namespace bedtwin::analysis {
namespace {

namespace fs = std::filesystem;
const std::string kDir = std::string(BEDTWIN_SOURCE_DIR) + "/tests/data/bench-logs/minimal";

TEST(BenchLog, ReadsAndConvertsToSI) {
  const BenchLog log = read_bench_log(kDir);
  EXPECT_EQ(log.name, "minimal test log, USP 20 MPa");
  ASSERT_EQ(log.time.size(), 9u);  // the comment line is not a sample
  EXPECT_DOUBLE_EQ(log.time[8], 0.008);
  const Channel* f = log.channel("F4");
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->si_unit, "N");
  EXPECT_DOUBLE_EQ(f->values[7], 61.0e3);
  EXPECT_DOUBLE_EQ(log.channel("P4")->values[7], 10.21e6);
  EXPECT_EQ(log.channel("acc_s4")->si_unit, "m/s^2");
  EXPECT_DOUBLE_EQ(log.channel("acc_s4")->values[4], 0.0150 * 9.80665);  // standard gravity, exactly
  EXPECT_DOUBLE_EQ(log.channel("set_s4")->values[8], 0.031e-3);
  EXPECT_DOUBLE_EQ(log.channel("disp_b4")->values[8], 24.0e-6);
  EXPECT_TRUE(std::isnan(log.channel("set_s4")->values[1]));  // an empty cell is a missing sample
  EXPECT_EQ(log.missing_samples, 12u);
  EXPECT_EQ(log.channel("F4")->sleeper, 4);
  EXPECT_EQ(log.channel("disp_b4")->extra["depth_below_sleeper_mm"], 15);
  EXPECT_EQ(log.metadata["operator"], "kept and ignored");
}

TEST(BenchLog, WriterRoundTrips) {
  const BenchLog a = read_bench_log(kDir);
  const fs::path out = fs::temp_directory_path() / ("bedtwin-benchlog-" + std::to_string(::getpid()));
  fs::remove_all(out);
  write_bench_log(out.string(), a, 12);
  const BenchLog b = read_bench_log(out.string());
  ASSERT_EQ(a.time, b.time);
  ASSERT_EQ(a.channels.size(), b.channels.size());
  for (std::size_t k = 0; k < a.channels.size(); ++k) {
    EXPECT_EQ(a.channels[k].unit, b.channels[k].unit);
    for (std::size_t r = 0; r < a.time.size(); ++r) {
      const double x = a.channels[k].values[r], y = b.channels[k].values[r];
      if (std::isnan(x)) {
        EXPECT_TRUE(std::isnan(y));
      } else {
        EXPECT_NEAR(x, y, 1e-11 * std::max(1.0, std::abs(x))) << a.channels[k].name << " row " << r;
      }
    }
  }
  EXPECT_EQ(b.metadata["operator"], "kept and ignored");
  fs::remove_all(out);
}

struct Bad {
  const char* what;
  std::string json_edit_from, json_edit_to;  // replace in log.json
  std::string csv_edit_from, csv_edit_to;    // replace in data.csv
  const char* expect;                        // in the message
};

std::string replace(std::string s, const std::string& a, const std::string& b) {
  if (a.empty()) return s;
  const auto p = s.find(a);
  EXPECT_NE(p, std::string::npos) << a;
  if (p != std::string::npos) s.replace(p, a.size(), b);
  return s;
}

TEST(BenchLog, MalformedLogsNameTheProblem) {
  const std::string lj = read_file(kDir + "/log.json"), csv = read_file(kDir + "/data.csv");
  const Bad cases[] = {
      {"format", "bedtwin-bench-log/1", "bedtwin-bench-log/2", "", "", "log.json: 'format'"},
      {"not JSON", "\"channels\": [", "\"channels\" [", "", "", "log.json: not valid JSON"},
      {"no time column key", "\"time_column\": \"time_s\",", "", "", "", "'time_column': missing"},
      {"quantity", "\"quantity\": \"oil_pressure\"", "\"quantity\": \"pressure\"", "", "", "channels[1].quantity"},
      {"unit", "\"unit\": \"kN\"", "\"unit\": \"kgf\"", "", "", "channels[0].unit': unit 'kgf' is not accepted for force"},
      {"unit for quantity", "\"unit\": \"g\"", "\"unit\": \"mm\"", "", "", "channels[2].unit"},
      {"sleeper", "\"sleeper\": 4}", "\"sleeper\": 9}", "", "", "channels[0].sleeper"},
      {"duplicate channel", "\"name\": \"P4\"", "\"name\": \"F4\"", "", "", "duplicate channel 'F4'"},
      {"channels empty", "\"channels\": [", "\"channels\": [], \"x\": [", "", "", "'channels'"},
      {"header time", "", "", "time_s,F4", "t,F4", "data.csv:2 't': the first column must be the time column"},
      {"header unknown column", "", "", ",disp_b4\n", ",disp_b5\n", "data.csv:2 'disp_b5': column not listed"},
      {"header missing channel", "", "", ",set_s4,disp_b4\n", ",set_s4\n", "'disp_b4': channel listed in log.json has no column"},
      {"NaN", "", "", "0.003,36.1", "0.003,NaN", "data.csv:6 'F4'"},
      {"inf", "", "", "6.05,-0.0101", "6.05,inf", "data.csv:6 'acc_s4'"},
      {"text", "", "", "0.012,9.5", "0.012,high", "data.csv:7 'disp_b4'"},
      {"too few cells", "", "", "0.006,59.1,9.90,0.0080,,", "0.006,59.1,9.90,0.0080,", "data.csv:9: 5 cells, expected 6"},
      {"too many cells", "", "", "0.007,61.0,10.21,-0.0030,,", "0.007,61.0,10.21,-0.0030,,,", "data.csv:10: 7 cells"},
      {"time repeats", "", "", "0.005,", "0.004,", "data.csv:8 'time_s': time 0.004 s does not increase"},
      {"time text", "", "", "0.005,", "soon,", "data.csv:8 'time_s': time must be a finite number"},
      {"empty line", "", "", "0.006,", "\n0.006,", "data.csv:9: empty line"},
  };
  for (const Bad& b : cases) {
    try {
      parse_bench_log(replace(lj, b.json_edit_from, b.json_edit_to), replace(csv, b.csv_edit_from, b.csv_edit_to), "");
      ADD_FAILURE() << b.what << ": accepted";
    } catch (const BenchLogError& e) {
      EXPECT_NE(std::string(e.what()).find(b.expect), std::string::npos) << b.what << ": " << e.what();
    }
  }
  EXPECT_THROW(parse_bench_log(lj, "", ""), BenchLogError);
  EXPECT_THROW(parse_bench_log(lj, "time_s,F4,P4,acc_s4,set_s4,disp_b4\n", ""), BenchLogError);  // no samples
  EXPECT_THROW(read_bench_log(kDir + "/nope"), BenchLogError);
}

}  // namespace
}  // namespace bedtwin::analysis
