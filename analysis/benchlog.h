#pragma once
// Bench logs, format version 1 (../shared/bench-log-format.md, docs/bench-logs.md): a folder
// with log.json (metadata, channels, units) and data.csv (samples). Reading converts every
// channel to SI units; anything malformed is refused naming the file, line or key.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin::analysis {

using nlohmann::json;

inline constexpr const char* kBenchLogFormat = "bedtwin-bench-log/1";

class BenchLogError : public std::runtime_error {
 public:
  BenchLogError(std::string file, std::size_t line, std::string key, const std::string& what);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }  // 0: not about a line
  const std::string& key() const { return key_; }

 private:
  std::string file_;
  std::size_t line_;
  std::string key_;
};

struct Channel {
  std::string name, quantity;
  std::string unit;      // as logged
  std::string si_unit;   // after conversion: N, Pa, m/s^2, m, degC, or the logged unit for 'other'
  double scale = 1.0;    // SI value = logged value * scale
  int sleeper = 0;       // 0: not given
  json extra;            // sensor, calibration, position, depth_below_sleeper_mm, axis
  std::vector<double> values;  // SI; NaN marks a missing sample (empty cell)
};

struct BenchLog {
  json metadata;  // log.json as read (unknown top-level keys kept)
  std::string name, recorded_at, time_column;
  std::vector<double> time;  // s, strictly increasing
  std::vector<Channel> channels;
  std::size_t missing_samples = 0;

  const Channel* channel(const std::string& name) const;
};

// Reads log.json and data.csv from a folder.
BenchLog read_bench_log(const std::string& dir);
// The same from the two files' contents (for logs sent inline); `origin` names them in errors.
BenchLog parse_bench_log(const std::string& log_json, const std::string& data_csv, const std::string& origin = "");

// Writes a log in exactly the format: channels in their logged units (values are SI and are
// converted back), missing samples as empty cells. `precision`: significant digits.
void write_bench_log(const std::string& dir, const BenchLog& log, int precision = 9);

// The factor from a logged unit to SI for a quantity, or throws BenchLogError naming `key`.
double unit_scale(const std::string& quantity, const std::string& unit, const std::string& file,
                  const std::string& key, std::string* si_unit);

}  // namespace bedtwin::analysis
