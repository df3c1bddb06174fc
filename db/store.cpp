#include "db/store.h"

#include <openssl/evp.h>

#include <array>
#include <map>
#include <set>

namespace bedtwin::db {

namespace {

// Schema migrations: entry k brings user_version k to k + 1. Append only; never edit one
// that has shipped.
const std::array<const char*, kSchemaVersion> kMigrations = {
    R"sql(
CREATE TABLE programs (
  id INTEGER PRIMARY KEY,
  sha256 TEXT NOT NULL UNIQUE,
  body TEXT NOT NULL,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE TABLE jobs (
  id INTEGER PRIMARY KEY,
  program_id INTEGER NOT NULL REFERENCES programs(id),
  name TEXT NOT NULL,
  type TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('queued','running','succeeded','failed','cancelled','interrupted')),
  idempotency_key TEXT UNIQUE,
  submitted_by TEXT NOT NULL,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')),
  started_at TEXT,
  finished_at TEXT,
  step INTEGER NOT NULL DEFAULT 0,
  total_steps INTEGER NOT NULL DEFAULT 0,
  sim_time REAL NOT NULL DEFAULT 0,
  attempts INTEGER NOT NULL DEFAULT 0,
  error TEXT NOT NULL DEFAULT '',
  run_dir TEXT NOT NULL DEFAULT '',
  cancel_requested INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX jobs_state ON jobs(state, id);
CREATE TABLE runs (
  id INTEGER PRIMARY KEY,
  job_id INTEGER NOT NULL UNIQUE REFERENCES jobs(id),
  h5_path TEXT NOT NULL,
  complete INTEGER NOT NULL DEFAULT 0,
  summary TEXT NOT NULL DEFAULT '{}',
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE TABLE measurements (
  id INTEGER PRIMARY KEY,
  sha256 TEXT NOT NULL UNIQUE,
  name TEXT NOT NULL,
  recorded_at TEXT NOT NULL DEFAULT '',
  source TEXT NOT NULL,
  h5_path TEXT NOT NULL,
  samples INTEGER NOT NULL,
  duration_s REAL NOT NULL,
  metadata TEXT NOT NULL DEFAULT '{}',
  imported_by TEXT NOT NULL DEFAULT '',
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE TABLE comparisons (
  id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  measurement_id INTEGER NOT NULL REFERENCES measurements(id),
  result TEXT NOT NULL,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE TABLE diagnoses (
  id INTEGER PRIMARY KEY,
  comparison_id INTEGER NOT NULL REFERENCES comparisons(id),
  result TEXT NOT NULL,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
CREATE TABLE tokens (
  id INTEGER PRIMARY KEY,
  sha256 TEXT NOT NULL UNIQUE,
  scope TEXT NOT NULL CHECK (scope IN ('read','submit','admin')),
  label TEXT NOT NULL DEFAULT '',
  revoked INTEGER NOT NULL DEFAULT 0,
  created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now'))
);
)sql",
};

constexpr const char* kJobColumns =
    "j.id, j.program_id, p.sha256, j.name, j.type, j.state, j.idempotency_key, j.submitted_by, "
    "j.created_at, j.started_at, j.finished_at, j.step, j.total_steps, j.sim_time, j.attempts, "
    "j.error, j.run_dir, j.cancel_requested FROM jobs j JOIN programs p ON p.id = j.program_id ";

JobRecord read_job(const Statement& s) {
  JobRecord j;
  j.id = s.i64(0);
  j.program_id = s.i64(1);
  j.program_sha256 = s.text(2);
  j.name = s.text(3);
  j.type = s.text(4);
  j.state = s.text(5);
  j.idempotency_key = s.opt_text(6);
  j.submitted_by = s.text(7);
  j.created_at = s.text(8);
  j.started_at = s.opt_text(9);
  j.finished_at = s.opt_text(10);
  j.step = s.i64(11);
  j.total_steps = s.i64(12);
  j.sim_time = s.f64(13);
  j.attempts = static_cast<int>(s.i64(14));
  j.error = s.text(15);
  j.run_dir = s.text(16);
  j.cancel_requested = s.i64(17) != 0;
  return j;
}

}  // namespace

std::string sha256_hex(const std::string& data) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(data.data(), data.size(), md, &n, EVP_sha256(), nullptr) != 1)
    throw DbError("SHA-256 failed");
  static const char* hex = "0123456789abcdef";
  std::string out;
  out.reserve(2 * n);
  for (unsigned int i = 0; i < n; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 15];
  }
  return out;
}

bool is_final_state(const std::string& s) { return s == "succeeded" || s == "failed" || s == "cancelled"; }

Store::Store(const std::string& path) : c_(path) {
  sqlite3_busy_timeout(c_.raw(), 5000);
  c_.exec("PRAGMA journal_mode=WAL");
  c_.exec("PRAGMA synchronous=NORMAL");
  c_.exec("PRAGMA foreign_keys=ON");
  migrate();
  check_shape(path);
}

namespace {
// Table → column names of a connection's schema (PRAGMA table_info of every table).
std::map<std::string, std::set<std::string>> table_columns(Connection& c) {
  std::map<std::string, std::set<std::string>> out;
  Statement t(c, "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'");
  while (t.step()) out[t.text(0)];
  for (auto& [table, cols] : out) {
    Statement q(c, "SELECT name FROM pragma_table_info(?1)");
    q.bind(1, table);
    while (q.step()) cols.insert(q.text(0));
  }
  return out;
}
}  // namespace

void Store::check_shape(const std::string& path) {
  // The schema this build expects, made by the same migrations in memory, against the file's:
  // a file whose user_version matches but whose tables do not (written by a development build
  // between two migrations) is refused here, naming what is missing, instead of failing later
  // with "no such column" in the middle of a request. Nothing is changed in the file.
  Connection mem(":memory:");
  for (const char* m : kMigrations) mem.exec(m);
  const auto want = table_columns(mem);
  const auto have = table_columns(c_);
  for (const auto& [table, cols] : want) {
    const auto it = have.find(table);
    if (it == have.end())
      throw DbError("the database " + path + " (schema version " + std::to_string(schema_version()) + ") has no table '" + table +
                    "' that this build's schema has: it was written by another build; move it aside or use a fresh --data folder");
    for (const auto& col : cols)
      if (!it->second.count(col))
        throw DbError("the database " + path + " (schema version " + std::to_string(schema_version()) + "): table '" + table +
                      "' has no column '" + col + "' that this build's schema has: it was written by another build; move it aside or use a fresh --data folder");
  }
}

int Store::schema_version() {
  Statement s(c_, "PRAGMA user_version");
  s.step();
  return static_cast<int>(s.i64(0));
}

std::string Store::integrity_check() {
  Statement s(c_, "PRAGMA integrity_check");
  std::string out;
  while (s.step()) out += (out.empty() ? "" : "; ") + s.text(0);
  return out;
}

void Store::migrate() {
  const int v = schema_version();
  if (v > kSchemaVersion)
    throw DbError("the database has schema version " + std::to_string(v) + ", newer than this build's " +
                  std::to_string(kSchemaVersion) + "; use the bedtwin-server that wrote it (or a newer one)");
  for (int k = v; k < kSchemaVersion; ++k) {
    Transaction t(c_);
    c_.exec(kMigrations[static_cast<std::size_t>(k)]);
    // PRAGMA takes no bound parameters; the value is our own integer.
    c_.exec(("PRAGMA user_version=" + std::to_string(k + 1)).c_str());
    t.commit();
  }
}

Store::Submitted Store::submit(const std::string& program, const std::string& name, const std::string& type,
                               std::int64_t total_steps, const std::optional<std::string>& key,
                               const std::string& submitted_by) {
  const std::string sha = sha256_hex(program);
  Transaction t(c_);
  if (key) {
    Statement q(c_, std::string("SELECT ") + kJobColumns + "WHERE j.idempotency_key = ?1");
    q.bind(1, *key);
    if (q.step()) {
      JobRecord j = read_job(q);
      if (j.program_sha256 != sha)
        throw ConflictError("idempotency key '" + *key + "' was used for job " + std::to_string(j.id) +
                            " with a different program");
      return {j, true};
    }
  }
  Statement ins_p(c_, "INSERT INTO programs(sha256, body) VALUES (?1, ?2) ON CONFLICT(sha256) DO NOTHING");
  ins_p.bind(1, sha).bind(2, program).run();
  Statement pid(c_, "SELECT id FROM programs WHERE sha256 = ?1");
  pid.bind(1, sha);
  pid.step();
  const std::int64_t program_id = pid.i64(0);
  Statement ins(c_,
                "INSERT INTO jobs(program_id, name, type, state, idempotency_key, submitted_by, total_steps) "
                "VALUES (?1, ?2, ?3, 'queued', ?4, ?5, ?6)");
  ins.bind(1, program_id).bind(2, name).bind(3, type).bind(4, key).bind(5, submitted_by).bind(6, total_steps).run();
  const std::int64_t id = c_.last_insert_id();
  t.commit();
  return {*job(id), false};
}

std::optional<JobRecord> Store::job(std::int64_t id) {
  Statement q(c_, std::string("SELECT ") + kJobColumns + "WHERE j.id = ?1");
  q.bind(1, id);
  if (!q.step()) return std::nullopt;
  return read_job(q);
}

std::vector<JobRecord> Store::jobs(const JobFilter& f) {
  Statement q(c_, std::string("SELECT ") + kJobColumns +
                      "WHERE j.id > ?1 AND (?2 IS NULL OR j.state = ?2) "
                      "AND (?3 IS NULL OR instr(j.name, ?3) > 0) ORDER BY j.id LIMIT ?4");
  q.bind(1, f.after_id).bind(2, f.state).bind(3, f.name_contains).bind(4, static_cast<std::int64_t>(f.limit));
  std::vector<JobRecord> out;
  while (q.step()) out.push_back(read_job(q));
  return out;
}

std::string Store::program_text(std::int64_t job_id) {
  Statement q(c_, "SELECT p.body FROM jobs j JOIN programs p ON p.id = j.program_id WHERE j.id = ?1");
  q.bind(1, job_id);
  if (!q.step()) throw DbError("no job " + std::to_string(job_id));
  return q.text(0);
}

std::optional<JobRecord> Store::next_queued() {
  Statement q(c_, std::string("SELECT ") + kJobColumns + "WHERE j.state = 'queued' ORDER BY j.id LIMIT 1");
  if (!q.step()) return std::nullopt;
  return read_job(q);
}

void Store::mark_running(std::int64_t id, const std::string& run_dir) {
  Statement q(c_,
              "UPDATE jobs SET state = 'running', run_dir = ?2, attempts = attempts + 1, "
              "started_at = coalesce(started_at, strftime('%Y-%m-%dT%H:%M:%fZ','now')) WHERE id = ?1");
  q.bind(1, id).bind(2, run_dir).run();
}

void Store::update_progress(std::int64_t id, std::int64_t step, double sim_time) {
  Statement q(c_, "UPDATE jobs SET step = ?2, sim_time = ?3 WHERE id = ?1");
  q.bind(1, id).bind(2, step).bind(3, sim_time).run();
}

void Store::set_cancel_requested(std::int64_t id) {
  Statement q(c_, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?1");
  q.bind(1, id).run();
}

void Store::set_state(std::int64_t id, const std::string& state, const std::string& error) {
  Statement q(c_,
              "UPDATE jobs SET state = ?2, error = ?3, finished_at = CASE WHEN ?2 IN "
              "('succeeded','failed','cancelled') THEN strftime('%Y-%m-%dT%H:%M:%fZ','now') ELSE NULL END "
              "WHERE id = ?1");
  q.bind(1, id).bind(2, state).bind(3, error).run();
}

std::vector<JobRecord> Store::recover_interrupted() {
  c_.exec("UPDATE jobs SET state = 'interrupted' WHERE state = 'running'");
  Statement q(c_, std::string("SELECT ") + kJobColumns + "WHERE j.state = 'interrupted' ORDER BY j.id");
  std::vector<JobRecord> out;
  while (q.step()) out.push_back(read_job(q));
  return out;
}

std::map<std::string, std::int64_t> Store::job_counts() {
  std::map<std::string, std::int64_t> m;
  for (const char* s : {"queued", "running", "succeeded", "failed", "cancelled", "interrupted"}) m[s] = 0;
  Statement q(c_, "SELECT state, count(*) FROM jobs GROUP BY state");
  while (q.step()) m[q.text(0)] = q.i64(1);
  return m;
}

void Store::add_run(std::int64_t job_id, const std::string& h5_path, const std::string& summary_json) {
  Transaction t(c_);
  Statement q(c_,
              "INSERT INTO runs(job_id, h5_path, complete, summary) VALUES (?1, ?2, 1, ?3) "
              "ON CONFLICT(job_id) DO UPDATE SET h5_path = excluded.h5_path, complete = 1, summary = excluded.summary");
  q.bind(1, job_id).bind(2, h5_path).bind(3, summary_json).run();
  Statement u(c_,
              "UPDATE jobs SET state = 'succeeded', error = '', step = total_steps, "
              "finished_at = strftime('%Y-%m-%dT%H:%M:%fZ','now') WHERE id = ?1");
  u.bind(1, job_id).run();
  t.commit();
}

std::optional<RunRecord> Store::run_of_job(std::int64_t job_id) {
  Statement q(c_, "SELECT id, job_id, h5_path, complete, summary, created_at FROM runs WHERE job_id = ?1");
  q.bind(1, job_id);
  if (!q.step()) return std::nullopt;
  RunRecord r;
  r.id = q.i64(0);
  r.job_id = q.i64(1);
  r.h5_path = q.text(2);
  r.complete = q.i64(3) != 0;
  r.summary_json = q.text(4);
  r.created_at = q.text(5);
  return r;
}

Store::ImportedMeasurement Store::add_measurement(const MeasurementRecord& m) {
  Transaction t(c_);
  Statement q(c_, "SELECT id FROM measurements WHERE sha256 = ?1");
  q.bind(1, m.sha256);
  if (q.step()) return {*measurement(q.i64(0)), true};
  Statement ins(c_,
                "INSERT INTO measurements(sha256, name, recorded_at, source, h5_path, samples, duration_s, metadata, imported_by) "
                "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)");
  ins.bind(1, m.sha256).bind(2, m.name).bind(3, m.recorded_at).bind(4, m.source).bind(5, m.h5_path);
  ins.bind(6, m.samples).bind(7, m.duration_s).bind(8, m.metadata_json).bind(9, m.imported_by).run();
  const std::int64_t id = c_.last_insert_id();
  t.commit();
  return {*measurement(id), false};
}

namespace {
constexpr const char* kMeasurementColumns =
    "id, sha256, name, recorded_at, source, h5_path, samples, duration_s, metadata, imported_by, created_at FROM measurements ";
MeasurementRecord read_measurement(const Statement& q) {
  MeasurementRecord m;
  m.id = q.i64(0);
  m.sha256 = q.text(1);
  m.name = q.text(2);
  m.recorded_at = q.text(3);
  m.source = q.text(4);
  m.h5_path = q.text(5);
  m.samples = q.i64(6);
  m.duration_s = q.f64(7);
  m.metadata_json = q.text(8);
  m.imported_by = q.text(9);
  m.created_at = q.text(10);
  return m;
}
}  // namespace

std::optional<MeasurementRecord> Store::measurement(std::int64_t id) {
  Statement q(c_, std::string("SELECT ") + kMeasurementColumns + "WHERE id = ?1");
  q.bind(1, id);
  if (!q.step()) return std::nullopt;
  return read_measurement(q);
}

std::vector<MeasurementRecord> Store::measurements(std::int64_t after_id, int limit) {
  Statement q(c_, std::string("SELECT ") + kMeasurementColumns + "WHERE id > ?1 ORDER BY id LIMIT ?2");
  q.bind(1, after_id).bind(2, static_cast<std::int64_t>(limit));
  std::vector<MeasurementRecord> out;
  while (q.step()) out.push_back(read_measurement(q));
  return out;
}

void Store::add_token(const std::string& sha, const std::string& scope, const std::string& label) {
  Statement q(c_, "INSERT INTO tokens(sha256, scope, label) VALUES (?1, ?2, ?3)");
  q.bind(1, sha).bind(2, scope).bind(3, label).run();
}

std::optional<std::string> Store::token_scope(const std::string& sha) {
  Statement q(c_, "SELECT scope FROM tokens WHERE sha256 = ?1 AND revoked = 0");
  q.bind(1, sha);
  if (!q.step()) return std::nullopt;
  return q.text(0);
}

std::int64_t Store::token_count() {
  Statement q(c_, "SELECT count(*) FROM tokens WHERE revoked = 0");
  q.step();
  return q.i64(0);
}

}  // namespace bedtwin::db
