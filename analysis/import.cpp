#include "analysis/import.h"

#include <cmath>
#include <filesystem>

#include "db/run_file.h"
#include "solver/common/atomic_file.h"

namespace bedtwin::analysis {

namespace fs = std::filesystem;

Imported import_bench_log(db::Store& store, const std::string& data_dir, const std::string& log_json,
                          const std::string& data_csv, const std::string& source, const std::string& imported_by) {
  Imported out;
  out.log = parse_bench_log(log_json, data_csv, source == "inline" ? std::string() : source);
  const BenchLog& log = out.log;
  const std::string sha = db::sha256_hex(db::sha256_hex(log_json) + db::sha256_hex(data_csv));
  const fs::path dir = fs::path(data_dir) / "measurements" / sha.substr(0, 16);
  fs::create_directories(dir);
  // The originals first, then the converted file; the record last, so a crash in between
  // leaves files without a record (imported again next time), never a record without files.
  write_file_atomic((dir / "log.json").string(), log_json);
  write_file_atomic((dir / "data.csv").string(), data_csv);
  std::vector<db::Series> series;
  series.push_back({"time", "s", log.time, {}});
  json channels = json::array();
  for (const Channel& c : log.channels) {
    std::map<std::string, std::string> attrs{{"quantity", c.quantity}, {"logged_unit", c.unit}};
    if (c.sleeper > 0) attrs["sleeper"] = std::to_string(c.sleeper);
    series.push_back({c.name, c.si_unit, c.values, attrs});
    json cj{{"name", c.name}, {"quantity", c.quantity}, {"unit", c.si_unit}, {"logged_unit", c.unit}};
    if (c.sleeper > 0) cj["sleeper"] = c.sleeper;
    for (const auto& [k, v] : c.extra.items()) cj[k] = v;
    std::size_t present = 0;
    for (double v : c.values) present += std::isfinite(v) ? 1 : 0;
    cj["samples"] = present;
    channels.push_back(cj);
  }
  const fs::path h5 = dir / "measurement.h5";
  db::write_measurement_file(h5.string(), log.metadata.dump(), series);
  json meta{{"channels", channels},
            {"configuration", log.metadata.value("configuration", json::object())},
            {"has_program", log.metadata.contains("program")},
            {"time_start_s", log.time.front()},
            {"time_end_s", log.time.back()},
            {"missing_samples", log.missing_samples}};
  db::MeasurementRecord rec;
  rec.sha256 = sha;
  rec.name = log.name.empty() ? fs::path(source).filename().string() : log.name;
  if (rec.name.empty()) rec.name = "bench log " + sha.substr(0, 8);
  rec.recorded_at = log.recorded_at;
  rec.source = source;
  rec.h5_path = h5.string();
  rec.samples = static_cast<std::int64_t>(log.time.size());
  rec.duration_s = log.time.back() - log.time.front();
  rec.metadata_json = meta.dump();
  rec.imported_by = imported_by;
  auto r = store.add_measurement(rec);
  out.record = r.m;
  out.existing = r.existing;
  return out;
}

json measurement_json(const db::MeasurementRecord& m) {
  json meta = json::parse(m.metadata_json);
  return json{{"measurement_id", m.id},
              {"name", m.name},
              {"recorded_at", m.recorded_at},
              {"source", m.source},
              {"samples", m.samples},
              {"duration_s", m.duration_s},
              {"time_start_s", meta.value("time_start_s", 0.0)},
              {"time_end_s", meta.value("time_end_s", 0.0)},
              {"missing_samples", meta.value("missing_samples", 0)},
              {"channels", meta.value("channels", json::array())},
              {"configuration", meta.value("configuration", json::object())},
              {"has_program", meta.value("has_program", false)},
              {"imported_by", m.imported_by},
              {"created_at", m.created_at},
              {"sha256", m.sha256}};
}

}  // namespace bedtwin::analysis
