#include "server/jobs.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <spdlog/spdlog.h>

#include "solver/common/atomic_file.h"

namespace bedtwin::server {

namespace asio = boost::asio;
namespace fs = std::filesystem;

namespace {

class LocalExecutor final : public Executor {
 public:
  LocalExecutor(asio::io_context& io, LocalExecutorOptions o) : io_(io), o_(std::move(o)) {}

  ~LocalExecutor() override {
    for (auto& [id, c] : children_) ::kill(c->pid, SIGTERM);
  }

  void start(std::int64_t job_id, const std::string& program_file, const std::string& run_dir,
             Callbacks cb) override {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
    const std::string log = (fs::path(run_dir) / "worker.log").string();
    const std::string threads = std::to_string(o_.threads);
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) {
      ::close(fds[0]);
      ::close(fds[1]);
      throw std::runtime_error("fork failed");
    }
    if (pid == 0) {
      // The worker stops (checkpointing) when the server dies, however it dies.
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (::getppid() != parent) ::_exit(127);
      ::setpgid(0, 0);  // a Ctrl-C on the server's terminal is the server's to handle
      ::dup2(fds[1], STDOUT_FILENO);
      const int lf = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (lf >= 0) ::dup2(lf, STDERR_FILENO);
      ::close_range(3, ~0U, 0);
      std::vector<std::string> args = {o_.worker, "run", program_file, "--out", run_dir, "--events", "--files-root", o_.files_root};
      if (o_.threads > 0) {
        args.push_back("--threads");
        args.push_back(threads);
      }
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(o_.worker.c_str(), argv.data());
      ::_exit(127);
    }
    ::close(fds[1]);
    auto c = std::make_shared<Child>(io_);
    c->pid = pid;
    c->cb = std::move(cb);
    c->out.assign(fds[0]);
    children_[job_id] = c;
    read(job_id, c);
  }

  void stop(std::int64_t job_id) override {
    if (auto it = children_.find(job_id); it != children_.end()) ::kill(it->second->pid, SIGTERM);
  }
  void kill(std::int64_t job_id) override {
    if (auto it = children_.find(job_id); it != children_.end()) ::kill(it->second->pid, SIGKILL);
  }

 private:
  struct Child {
    explicit Child(asio::io_context& io) : out(io), timer(io) {}
    pid_t pid = -1;
    Callbacks cb;
    asio::posix::stream_descriptor out;
    asio::streambuf buf{1 << 20};
    asio::steady_timer timer;
  };

  void read(std::int64_t id, std::shared_ptr<Child> c) {
    asio::async_read_until(c->out, c->buf, '\n', [this, id, c](boost::system::error_code ec, std::size_t n) {
      if (ec) {  // EOF: the worker is exiting
        c->out.close();
        reap(id, c);
        return;
      }
      std::string line(asio::buffers_begin(c->buf.data()), asio::buffers_begin(c->buf.data()) + static_cast<std::ptrdiff_t>(n));
      c->buf.consume(n);
      try {
        const json ev = json::parse(line);
        if (ev.is_object() && c->cb.on_event) c->cb.on_event(ev);
      } catch (const json::exception&) {
        spdlog::warn("job {}: worker wrote a line that is not JSON", id);
      }
      read(id, c);
    });
  }

  void reap(std::int64_t id, std::shared_ptr<Child> c) {
    int status = 0;
    const pid_t r = ::waitpid(c->pid, &status, WNOHANG);
    if (r == 0) {
      c->timer.expires_after(std::chrono::milliseconds(20));
      c->timer.async_wait([this, id, c](boost::system::error_code) { reap(id, c); });
      return;
    }
    children_.erase(id);
    const int code = r > 0 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    const int sig = r > 0 && WIFSIGNALED(status) ? WTERMSIG(status) : 0;
    if (c->cb.on_exit) c->cb.on_exit(code, sig);
  }

  asio::io_context& io_;
  LocalExecutorOptions o_;
  std::map<std::int64_t, std::shared_ptr<Child>> children_;
};

constexpr int kMaxAttempts = 5;

}  // namespace

std::unique_ptr<Executor> make_local_executor(asio::io_context& io, LocalExecutorOptions o) {
  return std::make_unique<LocalExecutor>(io, std::move(o));
}

JobManager::JobManager(asio::io_context& io, db::Store& store, std::unique_ptr<Executor> exec,
                       std::string data_dir, int max_parallel)
    : io_(io), store_(store), exec_(std::move(exec)), data_dir_(std::move(data_dir)),
      max_parallel_(std::max(1, max_parallel)) {}

void JobManager::recover() {
  for (const db::JobRecord& j : store_.recover_interrupted()) {
    if (j.cancel_requested) {
      store_.set_state(j.id, "cancelled");
      continue;
    }
    if (j.attempts >= kMaxAttempts) {
      store_.set_state(j.id, "failed", "gave up after " + std::to_string(j.attempts) + " attempts");
      continue;
    }
    spdlog::info("job {} was interrupted at step {}; it resumes from its last checkpoint", j.id, j.step);
    store_.set_state(j.id, "queued", j.error);
  }
  kick();
}

void JobManager::kick() {
  while (!stopping_ && static_cast<int>(running_.size()) < max_parallel_) {
    auto j = store_.next_queued();
    if (!j) return;
    start(*j);
  }
}

void JobManager::start(const db::JobRecord& j) {
  const fs::path dir = fs::path(data_dir_) / "runs" / std::to_string(j.id);
  fs::create_directories(dir);
  const fs::path program = dir / "program.json";
  const std::string text = store_.program_text(j.id);
  // The worker compares it with what the folder holds: same text, so an unfinished run resumes.
  if (!fs::exists(program) || read_file(program.string()) != text) write_file_atomic(program.string(), text);
  store_.mark_running(j.id, dir.string());
  Running& r = running_[j.id];
  r.progress.step = j.step;
  r.progress.total = j.total_steps;
  r.progress.sim_time = j.sim_time;
  spdlog::info("job {} started (attempt {}, {} steps) in {}", j.id, j.attempts + 1, j.total_steps, dir.string());
  notify_state(j.id);
  const std::int64_t id = j.id;
  try {
    exec_->start(id, program.string(), dir.string(),
                 {[this, id](const json& ev) {
                    auto it = running_.find(id);
                    if (it == running_.end()) return;
                    Running& r = it->second;
                    const std::string kind = ev.value("event", "");
                    if (kind == "progress") {
                      r.progress.step = ev.value("step", r.progress.step);
                      r.progress.total = ev.value("total", r.progress.total);
                      r.progress.sim_time = ev.value("sim_time", r.progress.sim_time);
                      r.progress.percent = ev.value("percent", 0.0);
                      r.progress.steps_per_s = ev.value("steps_per_s", 0.0);
                      r.progress.eta_s = ev.contains("eta_s") && ev["eta_s"].is_number()
                                             ? std::optional<double>(ev["eta_s"].get<double>())
                                             : std::nullopt;
                      const auto now = std::chrono::steady_clock::now();
                      if (now - r.last_db_write > std::chrono::seconds(1)) {
                        store_.update_progress(id, r.progress.step, r.progress.sim_time);
                        r.last_db_write = now;
                      }
                      if (on_notify) {
                        json p{{"job_id", id}, {"step", r.progress.step}, {"total", r.progress.total},
                               {"sim_time", r.progress.sim_time}, {"percent", r.progress.percent},
                               {"steps_per_s", r.progress.steps_per_s}};
                        p["eta_s"] = r.progress.eta_s ? json(*r.progress.eta_s) : json(nullptr);
                        on_notify(id, "job.progress", p);
                      }
                    } else if (kind == "error") {
                      r.last_error = ev.value("message", "");
                    }
                  },
                  [this, id](int code, int sig) { finished(id, code, sig); }});
  } catch (const std::exception& e) {
    running_.erase(id);
    store_.set_state(id, "failed", std::string("cannot start the worker: ") + e.what());
    notify_state(id);
  }
}

void JobManager::finished(std::int64_t id, int code, int sig) {
  auto it = running_.find(id);
  const std::string err = it != running_.end() ? it->second.last_error : std::string();
  running_.erase(id);
  auto j = store_.job(id);
  if (!j) return;
  const fs::path dir = j->run_dir;
  try {
    if (code == 0 && fs::exists(dir / "summary.json")) {
      const std::string summary = read_file((dir / "summary.json").string());
      const json sj = json::parse(summary);
      store_.update_progress(id, sj.value("steps", j->total_steps), sj.value("sim_time_s", j->sim_time));
      store_.add_run(id, (dir / "results.h5").string(), summary);
      spdlog::info("job {} succeeded", id);
    } else if (j->cancel_requested) {
      store_.set_state(id, "cancelled", "cancelled while running at step " + std::to_string(j->step));
    } else if (code == 3 || (sig == SIGTERM && stopping_)) {
      store_.set_state(id, "interrupted", "stopped with a checkpoint; resumes when the server starts");
    } else if (code == 4) {
      store_.set_state(id, "interrupted", "stopped before its first resume point; runs again from the start");
    } else if (sig == SIGKILL && stopping_) {
      store_.set_state(id, "interrupted", "killed at shutdown; resumes from its last periodic checkpoint");
    } else {
      std::string why = !err.empty() ? err
                        : sig > 0    ? "the worker was killed by signal " + std::to_string(sig)
                                     : "the worker exited with status " + std::to_string(code);
      store_.set_state(id, "failed", why);
      spdlog::warn("job {} failed: {}", id, why);
    }
  } catch (const std::exception& e) {
    store_.set_state(id, "failed", std::string("cannot record the run: ") + e.what());
  }
  notify_state(id);
  if (stopping_) {
    if (running_.empty() && on_stopped_) {
      auto f = std::move(on_stopped_);
      on_stopped_ = nullptr;
      f();
    }
    return;
  }
  kick();
}

void JobManager::notify_state(std::int64_t id) {
  if (!on_notify) return;
  if (auto j = store_.job(id)) on_notify(id, "job.state", job_json(*j));
}

db::JobRecord JobManager::cancel(std::int64_t id) {
  auto j = store_.job(id);
  if (!j) throw std::out_of_range("no job " + std::to_string(id));
  if (j->state == "queued" || j->state == "interrupted") {
    store_.set_state(id, "cancelled");
    notify_state(id);
  } else if (j->state == "running") {
    store_.set_cancel_requested(id);
    exec_->stop(id);
  } else {
    throw std::logic_error("job " + std::to_string(id) + " has already ended (" + j->state + ")");
  }
  return *store_.job(id);
}

void JobManager::shutdown(std::function<void()> done) {
  stopping_ = true;
  if (running_.empty()) {
    done();
    return;
  }
  on_stopped_ = std::move(done);
  for (auto& [id, r] : running_) exec_->stop(id);
  // A worker that does not checkpoint within 60 s is killed; its last periodic checkpoint stays.
  auto timer = std::make_shared<asio::steady_timer>(io_, std::chrono::seconds(60));
  timer->async_wait([this, timer](boost::system::error_code ec) {
    if (ec) return;
    for (auto& [id, r] : running_) exec_->kill(id);
  });
}

json JobManager::job_json(const db::JobRecord& j) const {
  json o{{"job_id", j.id},
         {"name", j.name},
         {"type", j.type},
         {"state", j.state},
         {"submitted_by", j.submitted_by},
         {"created_at", j.created_at},
         {"started_at", j.started_at ? json(*j.started_at) : json(nullptr)},
         {"finished_at", j.finished_at ? json(*j.finished_at) : json(nullptr)},
         {"step", j.step},
         {"total_steps", j.total_steps},
         {"sim_time", j.sim_time},
         {"attempts", j.attempts},
         {"error", j.error},
         {"program_sha256", j.program_sha256},
         {"idempotency_key", j.idempotency_key ? json(*j.idempotency_key) : json(nullptr)}};
  double pct = j.total_steps > 0 ? 100.0 * static_cast<double>(j.step) / static_cast<double>(j.total_steps) : 0.0;
  if (j.state == "succeeded") pct = 100.0;
  o["percent"] = pct;
  if (auto it = running_.find(j.id); it != running_.end()) {
    const LiveProgress& p = it->second.progress;
    o["step"] = p.step;
    o["sim_time"] = p.sim_time;
    o["percent"] = p.percent;
    o["steps_per_s"] = p.steps_per_s;
    o["eta_s"] = p.eta_s ? json(*p.eta_s) : json(nullptr);
  }
  return o;
}

double JobManager::total_steps_per_s() const {
  double s = 0;
  for (const auto& [id, r] : running_) s += r.progress.steps_per_s;
  return s;
}

std::int64_t JobManager::queue_length() { return store_.job_counts()["queued"]; }

}  // namespace bedtwin::server
