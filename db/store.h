#pragma once
// The run store's records (SQLite): programs, jobs, runs, measurements, comparisons, diagnoses
// and tokens. One writer (the server); WAL so readers never block it; every change is one
// transaction, so a kill at any moment leaves the database consistent.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "db/sqlite.h"

namespace bedtwin::db {

inline constexpr int kSchemaVersion = 1;

// The idempotency key was used before with a different program.
class ConflictError : public DbError {
 public:
  using DbError::DbError;
};

struct JobRecord {
  std::int64_t id = 0;
  std::int64_t program_id = 0;
  std::string program_sha256;
  std::string name, type, state;
  std::optional<std::string> idempotency_key;
  std::string submitted_by;
  std::string created_at;
  std::optional<std::string> started_at, finished_at;
  std::int64_t step = 0, total_steps = 0;
  double sim_time = 0.0;
  int attempts = 0;
  std::string error;
  std::string run_dir;
  bool cancel_requested = false;
};

struct RunRecord {
  std::int64_t id = 0, job_id = 0;
  std::string h5_path, summary_json, created_at;
  bool complete = false;
};

struct MeasurementRecord {
  std::int64_t id = 0;
  std::string sha256, name, recorded_at, source, h5_path, metadata_json, imported_by, created_at;
  std::int64_t samples = 0;
  double duration_s = 0.0;
};

struct JobFilter {
  std::optional<std::string> state;
  std::optional<std::string> name_contains;
  std::int64_t after_id = 0;  // paging cursor: jobs with id > after_id
  int limit = 50;
};

class Store {
 public:
  // Opens (creating) the database and brings its schema to kSchemaVersion; refuses a
  // database written by a newer schema.
  explicit Store(const std::string& path);

  int schema_version();
  std::string integrity_check();  // "ok" when the file is sound

  // Jobs.
  struct Submitted {
    JobRecord job;
    bool existing = false;  // the idempotency key returned an earlier job
  };
  // `program` is the canonical JSON text; its SHA-256 identifies it.
  Submitted submit(const std::string& program, const std::string& name, const std::string& type,
                   std::int64_t total_steps, const std::optional<std::string>& idempotency_key,
                   const std::string& submitted_by);
  std::optional<JobRecord> job(std::int64_t id);
  std::vector<JobRecord> jobs(const JobFilter& f);
  std::string program_text(std::int64_t job_id);
  std::optional<JobRecord> next_queued();
  void mark_running(std::int64_t id, const std::string& run_dir);
  void update_progress(std::int64_t id, std::int64_t step, double sim_time);
  void set_cancel_requested(std::int64_t id);
  // Final or interrupted state with an optional error message.
  void set_state(std::int64_t id, const std::string& state, const std::string& error = {});
  // At start: jobs left 'running' by a dead server become 'interrupted'; returns them with the
  // ones already interrupted, oldest first.
  std::vector<JobRecord> recover_interrupted();
  std::map<std::string, std::int64_t> job_counts();

  // Runs.
  void add_run(std::int64_t job_id, const std::string& h5_path, const std::string& summary_json);
  std::optional<RunRecord> run_of_job(std::int64_t job_id);

  // Measurements (imported bench logs). The same content imported again returns the first.
  struct ImportedMeasurement {
    MeasurementRecord m;
    bool existing = false;
  };
  ImportedMeasurement add_measurement(const MeasurementRecord& m);
  std::optional<MeasurementRecord> measurement(std::int64_t id);
  std::vector<MeasurementRecord> measurements(std::int64_t after_id, int limit);

  // Tokens (only SHA-256 hashes are stored).
  void add_token(const std::string& sha256_hex, const std::string& scope, const std::string& label);
  std::optional<std::string> token_scope(const std::string& sha256_hex);
  std::int64_t token_count();

  Connection& connection() { return c_; }

 private:
  void migrate();
  void check_shape(const std::string& path);
  Connection c_;
};

std::string sha256_hex(const std::string& data);
bool is_final_state(const std::string& state);

}  // namespace bedtwin::db
