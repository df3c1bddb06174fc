#include "analysis/benchlog.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "solver/common/atomic_file.h"

namespace bedtwin::analysis {

namespace fs = std::filesystem;

namespace {

std::string where(const std::string& file, std::size_t line, const std::string& key) {
  std::string w = file;
  if (line > 0) w += ":" + std::to_string(line);
  if (!key.empty()) w += (line > 0 ? " " : ": ") + std::string("'") + key + "'";
  return w;
}

const std::set<std::string> kQuantities = {"force",        "oil_pressure", "acceleration", "settlement",
                                           "ballast_displacement", "displacement", "temperature", "other"};

// Per quantity: accepted units with their factor to SI, and the SI unit.
struct UnitTable {
  std::string si;
  std::map<std::string, double> units;
};
const std::map<std::string, UnitTable>& unit_tables() {
  static const UnitTable length{"m", {{"m", 1.0}, {"mm", 1e-3}, {"um", 1e-6}}};
  static const std::map<std::string, UnitTable> t = {
      {"force", {"N", {{"N", 1.0}, {"kN", 1e3}}}},
      {"oil_pressure", {"Pa", {{"Pa", 1.0}, {"kPa", 1e3}, {"MPa", 1e6}, {"bar", 1e5}}}},
      {"acceleration", {"m/s^2", {{"m/s^2", 1.0}, {"g", 9.80665}}}},
      {"settlement", length},
      {"ballast_displacement", length},
      {"displacement", length},
      {"temperature", {"degC", {{"degC", 1.0}}}},
  };
  return t;
}

std::string accepted_units(const UnitTable& t) {
  std::string s;
  for (const auto& [u, f] : t.units) s += (s.empty() ? "" : ", ") + u;
  return s;
}

// A strict decimal number: the whole cell, finite.
bool parse_number(std::string_view cell, double& out) {
  while (!cell.empty() && (cell.front() == ' ' || cell.front() == '\t')) cell.remove_prefix(1);
  while (!cell.empty() && (cell.back() == ' ' || cell.back() == '\t')) cell.remove_suffix(1);
  if (cell.empty()) return false;
  if (cell.front() == '+') cell.remove_prefix(1);
  const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), out);
  return r.ec == std::errc() && r.ptr == cell.data() + cell.size() && std::isfinite(out);
}

}  // namespace

BenchLogError::BenchLogError(std::string file, std::size_t line, std::string key, const std::string& what)
    : std::runtime_error(where(file, line, key) + ": " + what), file_(std::move(file)), line_(line), key_(std::move(key)) {}

const Channel* BenchLog::channel(const std::string& n) const {
  for (const Channel& c : channels)
    if (c.name == n) return &c;
  return nullptr;
}

double unit_scale(const std::string& quantity, const std::string& unit, const std::string& file, const std::string& key,
                  std::string* si_unit) {
  if (quantity == "other") {
    if (si_unit) *si_unit = unit;
    return 1.0;
  }
  const auto& tables = unit_tables();
  const auto it = tables.find(quantity);
  if (it == tables.end()) throw BenchLogError(file, 0, key, "unknown quantity '" + quantity + "'");
  const auto u = it->second.units.find(unit);
  if (u == it->second.units.end())
    throw BenchLogError(file, 0, key, "unit '" + unit + "' is not accepted for " + quantity + " (accepted: " +
                                          accepted_units(it->second) + ")");
  if (si_unit) *si_unit = it->second.si;
  return u->second;
}

BenchLog parse_bench_log(const std::string& log_json, const std::string& data_csv, const std::string& origin) {
  const std::string jf = origin.empty() ? "log.json" : (fs::path(origin) / "log.json").string();
  const std::string cf = origin.empty() ? "data.csv" : (fs::path(origin) / "data.csv").string();
  BenchLog log;
  try {
    log.metadata = json::parse(log_json);
  } catch (const json::parse_error& e) {
    throw BenchLogError(jf, 0, "", std::string("not valid JSON: ") + e.what());
  }
  const json& m = log.metadata;
  if (!m.is_object()) throw BenchLogError(jf, 0, "", "expected a JSON object");
  if (!m.contains("format") || m["format"] != kBenchLogFormat)
    throw BenchLogError(jf, 0, "format", std::string("must be \"") + kBenchLogFormat + "\"");
  auto str = [&](const json& o, const char* key, const std::string& path, bool required) -> std::string {
    if (!o.contains(key)) {
      if (required) throw BenchLogError(jf, 0, path, "missing");
      return {};
    }
    if (!o[key].is_string()) throw BenchLogError(jf, 0, path, "expected a string");
    return o[key].get<std::string>();
  };
  log.name = str(m, "name", "name", false);
  log.recorded_at = str(m, "recorded_at", "recorded_at", false);
  log.time_column = str(m, "time_column", "time_column", true);
  if (log.time_column.empty()) throw BenchLogError(jf, 0, "time_column", "must not be empty");
  if (m.contains("configuration") && !m["configuration"].is_object())
    throw BenchLogError(jf, 0, "configuration", "expected an object");
  if (m.contains("program") && !m["program"].is_object()) throw BenchLogError(jf, 0, "program", "expected an object");
  if (!m.contains("channels") || !m["channels"].is_array() || m["channels"].empty())
    throw BenchLogError(jf, 0, "channels", "expected a non-empty array");
  std::map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < m["channels"].size(); ++k) {
    const json& c = m["channels"][k];
    const std::string p = "channels[" + std::to_string(k) + "]";
    if (!c.is_object()) throw BenchLogError(jf, 0, p, "expected an object");
    Channel ch;
    ch.name = str(c, "name", p + ".name", true);
    if (ch.name.empty() || ch.name.find_first_of(",\"\r\n") != std::string::npos)
      throw BenchLogError(jf, 0, p + ".name", "must be non-empty without commas, quotes or line breaks");
    if (ch.name == log.time_column) throw BenchLogError(jf, 0, p + ".name", "is the time column's name");
    if (index.count(ch.name)) throw BenchLogError(jf, 0, p + ".name", "duplicate channel '" + ch.name + "'");
    ch.quantity = str(c, "quantity", p + ".quantity", true);
    if (!kQuantities.count(ch.quantity))
      throw BenchLogError(jf, 0, p + ".quantity",
                          "unknown quantity '" + ch.quantity +
                              "' (accepted: force, oil_pressure, acceleration, settlement, ballast_displacement, "
                              "displacement, temperature, other)");
    ch.unit = str(c, "unit", p + ".unit", true);
    ch.scale = unit_scale(ch.quantity, ch.unit, jf, p + ".unit", &ch.si_unit);
    if (c.contains("sleeper")) {
      if (!c["sleeper"].is_number_integer() || c["sleeper"].get<int>() < 1 || c["sleeper"].get<int>() > 7)
        throw BenchLogError(jf, 0, p + ".sleeper", "expected an integer from 1 to 7");
      ch.sleeper = c["sleeper"].get<int>();
    }
    if (c.contains("depth_below_sleeper_mm") && !c["depth_below_sleeper_mm"].is_number())
      throw BenchLogError(jf, 0, p + ".depth_below_sleeper_mm", "expected a number");
    if (c.contains("axis") && (!c["axis"].is_string() || (c["axis"] != "x" && c["axis"] != "y" && c["axis"] != "z")))
      throw BenchLogError(jf, 0, p + ".axis", "expected \"x\", \"y\" or \"z\"");
    // Optional keys (sensor, calibration, position, depth_below_sleeper_mm, axis) and any
    // unknown ones are kept, as at the top level.
    ch.extra = json::object();
    for (const auto& [key, v] : c.items())
      if (key != "name" && key != "quantity" && key != "unit" && key != "sleeper") ch.extra[key] = v;
    index[ch.name] = log.channels.size();
    log.channels.push_back(std::move(ch));
  }

  // data.csv
  std::istringstream in(data_csv);
  std::string line;
  std::size_t lineno = 0;
  std::vector<std::size_t> column_to_channel;  // header column k (k >= 1) -> channel index
  bool header = false;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (lineno == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 BOM
    if (!line.empty() && line[0] == '#') continue;
    if (line.empty()) {
      if (!header) continue;
      throw BenchLogError(cf, lineno, "", "empty line (expected " + std::to_string(log.channels.size() + 1) + " cells)");
    }
    std::vector<std::string_view> cells;
    std::string_view rest(line);
    for (;;) {
      const auto comma = rest.find(',');
      cells.push_back(rest.substr(0, comma));
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
    if (!header) {
      header = true;
      if (cells[0] != log.time_column)
        throw BenchLogError(cf, lineno, std::string(cells[0]),
                            "the first column must be the time column '" + log.time_column + "'");
      std::set<std::string> seen;
      for (std::size_t k = 1; k < cells.size(); ++k) {
        const std::string n(cells[k]);
        const auto it = index.find(n);
        if (it == index.end()) throw BenchLogError(cf, lineno, n, "column not listed in log.json channels");
        if (!seen.insert(n).second) throw BenchLogError(cf, lineno, n, "duplicate column");
        column_to_channel.push_back(it->second);
      }
      for (const Channel& c : log.channels)
        if (!seen.count(c.name)) throw BenchLogError(cf, lineno, c.name, "channel listed in log.json has no column");
      continue;
    }
    if (cells.size() != column_to_channel.size() + 1)
      throw BenchLogError(cf, lineno, "", std::to_string(cells.size()) + " cells, expected " +
                                              std::to_string(column_to_channel.size() + 1));
    double t = 0;
    if (!parse_number(cells[0], t))
      throw BenchLogError(cf, lineno, log.time_column, "time must be a finite number, not '" + std::string(cells[0]) + "'");
    if (!log.time.empty() && !(t > log.time.back()))
      throw BenchLogError(cf, lineno, log.time_column,
                          "time " + std::string(cells[0]) + " s does not increase (previous row: " +
                              std::to_string(log.time.back()) + " s)");
    log.time.push_back(t);
    for (std::size_t k = 1; k < cells.size(); ++k) {
      Channel& ch = log.channels[column_to_channel[k - 1]];
      std::string_view cell = cells[k];
      bool blank = true;
      for (char c : cell) blank = blank && (c == ' ' || c == '\t');
      if (blank) {
        ch.values.push_back(nan);
        ++log.missing_samples;
        continue;
      }
      double v = 0;
      if (!parse_number(cell, v))
        throw BenchLogError(cf, lineno, ch.name, "expected a finite number or an empty cell, not '" + std::string(cell) + "'");
      ch.values.push_back(v * ch.scale);
    }
  }
  if (!header) throw BenchLogError(cf, 0, "", "no header line");
  if (log.time.empty()) throw BenchLogError(cf, 0, "", "no samples");
  return log;
}

BenchLog read_bench_log(const std::string& dir) {
  const fs::path d(dir);
  if (!fs::is_directory(d)) throw BenchLogError(dir, 0, "", "not a folder (a bench log is a folder with log.json and data.csv)");
  for (const char* f : {"log.json", "data.csv"})
    if (!fs::exists(d / f)) throw BenchLogError((d / f).string(), 0, "", "missing");
  return parse_bench_log(read_file((d / "log.json").string()), read_file((d / "data.csv").string()), dir);
}

void write_bench_log(const std::string& dir, const BenchLog& log, int precision) {
  fs::create_directories(dir);
  json m = log.metadata.is_object() ? log.metadata : json::object();
  m["format"] = kBenchLogFormat;
  if (!log.name.empty()) m["name"] = log.name;
  if (!log.recorded_at.empty()) m["recorded_at"] = log.recorded_at;
  m["time_column"] = log.time_column.empty() ? "time_s" : log.time_column;
  json chans = json::array();
  for (const Channel& c : log.channels) {
    if (c.values.size() != log.time.size())
      throw std::invalid_argument("channel '" + c.name + "' has " + std::to_string(c.values.size()) + " samples, time has " +
                                  std::to_string(log.time.size()));
    json o = c.extra.is_object() ? c.extra : json::object();
    o["name"] = c.name;
    o["quantity"] = c.quantity;
    o["unit"] = c.unit;
    if (c.sleeper > 0) o["sleeper"] = c.sleeper;
    chans.push_back(o);
  }
  m["channels"] = chans;
  std::ostringstream csv;
  csv.precision(precision);
  csv << m["time_column"].get<std::string>();
  for (const Channel& c : log.channels) csv << "," << c.name;
  csv << "\n";
  for (std::size_t r = 0; r < log.time.size(); ++r) {
    csv << log.time[r];
    for (const Channel& c : log.channels) {
      csv << ",";
      if (std::isfinite(c.values[r])) csv << c.values[r] / c.scale;
    }
    csv << "\n";
  }
  write_file_atomic((fs::path(dir) / "data.csv").string(), csv.str());
  write_file_atomic((fs::path(dir) / "log.json").string(), m.dump(2) + "\n");
}

}  // namespace bedtwin::analysis
