#pragma once
// Bench logs into the run store: the log's files are kept as they came, its channels are
// written in SI units to an HDF5 measurement file, and a record goes into SQLite.
#include <string>

#include "analysis/benchlog.h"
#include "db/store.h"

namespace bedtwin::analysis {

struct Imported {
  db::MeasurementRecord record;
  bool existing = false;  // the same content had been imported before
  BenchLog log;
};

// Parses and stores; throws BenchLogError (nothing stored) for a malformed log.
Imported import_bench_log(db::Store& store, const std::string& data_dir, const std::string& log_json,
                          const std::string& data_csv, const std::string& source, const std::string& imported_by);

// The measurement as JSON for clients: id, name, time span, channels with SI units.
json measurement_json(const db::MeasurementRecord& m);

}  // namespace bedtwin::analysis
