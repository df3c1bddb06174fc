#pragma once
// The job queue: jobs wait in the store as 'queued', a worker pool runs them through an
// executor, and their events (progress, state) reach the server's subscribers.
#include <sys/types.h>

#include <utility>  // before Asio: Boost 1.74 uses std::exchange without including it
#include <boost/asio.hpp>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "db/store.h"

namespace bedtwin::server {

using nlohmann::json;

// Runs one job's worker somewhere; reports its events and its end. The local executor forks
// `bedtwin run`; a cluster executor would submit the same command to a scheduler.
class Executor {
 public:
  virtual ~Executor() = default;
  struct Callbacks {
    std::function<void(const json& event)> on_event;
    std::function<void(int exit_code, int signal)> on_exit;  // signal > 0: killed by it
  };
  virtual void start(std::int64_t job_id, const std::string& program_file, const std::string& run_dir,
                     Callbacks cb) = 0;
  // Asks the worker to checkpoint and stop (SIGTERM); it ends through on_exit.
  virtual void stop(std::int64_t job_id) = 0;
  virtual void kill(std::int64_t job_id) = 0;
};

struct LocalExecutorOptions {
  std::string worker;  // the `bedtwin` executable
  int threads = 0;     // per job; 0: all cores
  std::string files_root = ".";  // relative file names in programs resolve here
};

std::unique_ptr<Executor> make_local_executor(boost::asio::io_context& io, LocalExecutorOptions o);

struct LiveProgress {
  std::int64_t step = 0, total = 0;
  double sim_time = 0.0, percent = 0.0, steps_per_s = 0.0;
  std::optional<double> eta_s;
};

class JobManager {
 public:
  JobManager(boost::asio::io_context& io, db::Store& store, std::unique_ptr<Executor> exec,
             std::string data_dir, int max_parallel);

  // Requeues jobs a dead server left running or interrupted; starts what can start.
  void recover();
  // Starts queued jobs while workers are free.
  void kick();
  // Cancels a job (queued: at once; running: the worker is stopped and the job ends cancelled).
  db::JobRecord cancel(std::int64_t id);
  // Stops every worker (they checkpoint), marks their jobs interrupted, then calls done.
  void shutdown(std::function<void()> done);

  json job_json(const db::JobRecord& j) const;
  std::size_t running_count() const { return running_.size(); }
  double total_steps_per_s() const;
  std::int64_t queue_length();

  // Every event of every job: ("job.progress" | "job.state", params).
  std::function<void(std::int64_t job_id, const std::string& kind, const json& params)> on_notify;

 private:
  struct Running {
    LiveProgress progress;
    std::chrono::steady_clock::time_point last_db_write{};
    std::string last_error;
  };
  void start(const db::JobRecord& j);
  void finished(std::int64_t id, int exit_code, int signal);
  void notify_state(std::int64_t id);

  boost::asio::io_context& io_;
  db::Store& store_;
  std::unique_ptr<Executor> exec_;
  std::string data_dir_;
  int max_parallel_;
  bool stopping_ = false;
  std::function<void()> on_stopped_;
  std::map<std::int64_t, Running> running_;
};

}  // namespace bedtwin::server
