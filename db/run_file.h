#pragma once
// One HDF5 file per run (docs/run-file.md):
//   /            attributes: format ("bedtwin-run"), format_version, program (JSON text),
//                code_version, summary (JSON text)
//   /series/<n>  1-D float64, extendible, chunked, deflate; attribute `unit`; /series/time first
//   /snapshot    the last particle state: positions (N x 3), velocities (N x 3), radius (N),
//                body (N); attribute `time` (s)
// The file is written under a temporary name and renamed, so a reader only ever sees a whole
// file. An XDMF sidecar (results.xmf) lets ParaView open the snapshot directly.
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin::db {

class RunFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Series {
  std::string name, unit;
  std::vector<double> values;
  std::map<std::string, std::string> attrs;  // more string attributes (quantity, logged_unit, ...)
};

struct Snapshot {
  double time = 0.0;
  std::vector<double> positions, velocities;  // 3 per sphere
  std::vector<double> radius;
  std::vector<std::int64_t> body;
};

struct RunFileContents {
  std::string program_json, code_version, summary_json;
  std::vector<Series> series;  // series[0] is "time"
  Snapshot snapshot;
};

void write_run_file(const std::string& path, const RunFileContents& c);
// An imported bench log: format "bedtwin-measurement", attribute `metadata` (log.json as JSON
// text), /series as in a run file (time first, SI units, NaN for a missing sample).
void write_measurement_file(const std::string& path, const std::string& metadata_json, const std::vector<Series>& series);
// Writes an XDMF 3 file next to the run file describing its snapshot as points.
void write_xdmf_sidecar(const std::string& h5_path, const std::string& xmf_path, std::size_t spheres);

struct SeriesInfo {
  std::string name, unit;
  std::size_t length = 0;
};

// Reads run files and measurement files (both have /series).
class RunFileReader {
 public:
  explicit RunFileReader(const std::string& path);
  ~RunFileReader();
  RunFileReader(const RunFileReader&) = delete;
  RunFileReader& operator=(const RunFileReader&) = delete;

  std::vector<SeriesInfo> series() const;
  bool has_series(const std::string& name) const;
  std::vector<double> read(const std::string& name) const;
  std::string attribute(const std::string& name) const;  // a string attribute of /
  std::string series_attribute(const std::string& series, const std::string& name) const;

 private:
  std::string path_;
  std::int64_t file_ = -1;
};

}  // namespace bedtwin::db
