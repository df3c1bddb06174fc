#include "server/server.h"

#include <unistd.h>

#include <utility>  // before Asio: Boost 1.74 uses std::exchange without including it
#include <boost/asio.hpp>
#include <chrono>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <spdlog/spdlog.h>

#include "analysis/import.h"
#include "bedtwin/version.h"
#include "db/run_file.h"
#include "db/store.h"
#include "server/http.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "solver/common/atomic_file.h"
#include "solver/coupling/scene.h"
#include "solver/program/program.h"

namespace bedtwin::server {

extern const char* const kDashboardHtml;

namespace asio = boost::asio;
namespace fs = std::filesystem;
using asio::ip::tcp;
using protocol::RpcError;
namespace code = protocol::code;

namespace {

// A stored run summary as clients get it: a coupled run's summary stored before summaries
// carried warnings gets them from its interface works (coupling::summary_warnings).
json client_summary(const std::string& text) {
  json j = json::parse(text);
  if (j.is_object() && !j.contains("warnings") && j.contains("interface_work_dem_J")) j["warnings"] = coupling::summary_warnings(j);
  return j;
}

using Clock = std::chrono::steady_clock;

class Server;

// One connection: reads lines, answers them in order, and carries notifications. Reading
// pauses while too many answers wait to be written (the client is not reading); progress
// notifications are dropped for a client that falls behind (the next one supersedes them).
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket s, Server& srv, std::size_t max_line)
      : sock_(std::move(s)), srv_(srv), buf_(max_line + 2), idle_(sock_.get_executor()) {}

  void start();
  void send(std::string line, bool droppable);
  void close();
  void fail_and_close(const std::string& line);  // sends one last line, then closes

  protocol::CallContext ctx;
  struct Sub {
    Clock::time_point last{};
  };
  std::map<std::int64_t, Sub> subs;
  bool sub_all = false;
  double sub_interval_s = 0.5;
  std::size_t dropped = 0;

 private:
  void do_read();
  void do_write();
  void arm_idle();

  tcp::socket sock_;
  Server& srv_;
  asio::streambuf buf_;
  asio::steady_timer idle_;
  std::deque<std::string> out_;
  std::size_t out_bytes_ = 0;
  bool writing_ = false, paused_ = false, closed_ = false, close_after_write_ = false;
};

class RateLimiter {  // a token bucket per caller
 public:
  bool allow(const std::string& who, int per_minute) {
    const auto now = Clock::now();
    auto& b = buckets_[who];
    if (b.last == Clock::time_point{}) b.tokens = per_minute;
    b.tokens = std::min<double>(per_minute, b.tokens + per_minute * std::chrono::duration<double>(now - b.last).count() / 60.0);
    b.last = now;
    if (b.tokens < 1.0) return false;
    b.tokens -= 1.0;
    return true;
  }

 private:
  struct Bucket {
    double tokens = 0;
    Clock::time_point last{};
  };
  std::map<std::string, Bucket> buckets_;
};

class Server {
 public:
  Server(asio::io_context& io, const Config& cfg);
  void start();
  void stop();
  void remove(const std::shared_ptr<Session>& s) { sessions_.erase(s); }
  const Config& cfg() const { return cfg_; }
  protocol::Dispatcher& dispatcher() { return disp_; }
  void log_call(const protocol::CallContext& ctx, const protocol::CallRecord& r);

 private:
  void accept();
  void register_methods();
  void broadcast(std::int64_t job, const std::string& kind, const json& params);
  json results(const json& p);
  json import_measurement(const json& p, const protocol::CallContext& ctx);
  json measurement_series(const json& p);
  HttpResponse route(const HttpRequest& r);
  Metrics::Gauges gauges();

  asio::io_context& io_;
  Config cfg_;
  db::Store store_;
  JobManager jobs_;
  tcp::acceptor acceptor_;
  asio::signal_set signals_;
  protocol::Dispatcher disp_;
  Metrics metrics_;
  std::unique_ptr<HttpServer> http_;
  std::set<std::shared_ptr<Session>> sessions_;
  RateLimiter submit_limiter_;
  bool tokens_configured_ = false;
  Clock::time_point started_ = Clock::now();
  std::uint64_t connection_counter_ = 0;
};

// ---- Session ---------------------------------------------------------------------------

void Session::start() {
  boost::system::error_code ec;
  const auto ep = sock_.remote_endpoint(ec);
  ctx.peer = ec ? "?" : ep.address().to_string() + ":" + std::to_string(ep.port());
  ctx.session = this;
  arm_idle();
  do_read();
}

void Session::arm_idle() {
  idle_.expires_after(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(srv_.cfg().idle_timeout_s)));
  idle_.async_wait([self = shared_from_this()](boost::system::error_code ec) {
    if (ec) return;
    spdlog::info("connection {} idle for {} s: closed", self->ctx.peer, self->srv_.cfg().idle_timeout_s);
    self->close();
  });
}

void Session::do_read() {
  if (closed_ || paused_) return;
  asio::async_read_until(sock_, buf_, '\n', [self = shared_from_this()](boost::system::error_code ec, std::size_t n) {
    if (self->closed_) return;
    if (ec == asio::error::not_found) {  // the line outgrew the buffer: answer, then close
      self->fail_and_close(protocol::Dispatcher::error_line(
          code::kTooLarge,
          "message larger than " + std::to_string(self->srv_.cfg().limits.max_message_bytes) + " bytes; closing",
          json{{"reason", "message_too_large"}, {"field", ""}, {"detail", "the connection is closed"}}));
      return;
    }
    if (ec) {
      self->close();
      return;
    }
    self->arm_idle();
    std::string line(asio::buffers_begin(self->buf_.data()), asio::buffers_begin(self->buf_.data()) + static_cast<std::ptrdiff_t>(n - 1));
    self->buf_.consume(n);
    std::optional<std::string> reply;
    try {
      reply = self->srv_.dispatcher().handle_line(
          line, self->ctx, [&](const protocol::CallRecord& r) { self->srv_.log_call(self->ctx, r); });
    } catch (const std::exception& e) {  // the dispatcher answers everything; this is the last net
      spdlog::error("connection {}: unexpected failure handling a message: {}", self->ctx.peer, e.what());
      reply = protocol::Dispatcher::error_line(code::kInternalError, "internal error",
                                               json{{"reason", "internal"}, {"field", ""}, {"detail", ""}});
    }
    if (reply) self->send(std::move(*reply), false);
    if (self->out_.size() >= self->srv_.cfg().max_inflight) self->paused_ = true;
    self->do_read();
  });
}

void Session::fail_and_close(const std::string& line) {
  close_after_write_ = true;
  send(line, false);
}

void Session::send(std::string line, bool droppable) {
  if (closed_) return;
  if (droppable && out_bytes_ > (256u << 10)) {
    ++dropped;
    return;
  }
  if (out_bytes_ + line.size() > srv_.cfg().max_queued_output) {
    spdlog::warn("connection {} does not read its answers ({} bytes queued): closed", ctx.peer, out_bytes_);
    close();
    return;
  }
  line += '\n';
  out_bytes_ += line.size();
  out_.push_back(std::move(line));
  if (!writing_) do_write();
}

void Session::do_write() {
  if (out_.empty() || closed_) return;
  writing_ = true;
  asio::async_write(sock_, asio::buffer(out_.front()), [self = shared_from_this()](boost::system::error_code ec, std::size_t) {
    self->writing_ = false;
    if (ec) {
      self->close();
      return;
    }
    self->out_bytes_ -= self->out_.front().size();
    self->out_.pop_front();
    if (self->out_.empty() && self->close_after_write_) {
      boost::system::error_code ignore;
      self->sock_.shutdown(tcp::socket::shutdown_both, ignore);
      self->close();
      return;
    }
    if (self->paused_ && self->out_.size() < std::max<std::size_t>(1, self->srv_.cfg().max_inflight / 2)) {
      self->paused_ = false;
      self->do_read();
    }
    self->do_write();
  });
}

void Session::close() {
  if (closed_) return;
  closed_ = true;
  boost::system::error_code ignore;
  idle_.cancel();
  sock_.close(ignore);
  srv_.remove(shared_from_this());
}

// ---- Server ----------------------------------------------------------------------------

tcp::endpoint parse_listen(const std::string& s) {
  const auto colon = s.rfind(':');
  if (colon == std::string::npos) throw std::invalid_argument("--listen '" + s + "' is not HOST:PORT");
  boost::system::error_code ec;
  const auto addr = asio::ip::make_address(s.substr(0, colon), ec);
  if (ec) throw std::invalid_argument("--listen '" + s + "': '" + s.substr(0, colon) + "' is not an IP address");
  const std::string port = s.substr(colon + 1);
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos || std::stoi(port) > 65535)
    throw std::invalid_argument("--listen '" + s + "': bad port");
  return {addr, static_cast<unsigned short>(std::stoi(port))};
}

std::string default_worker() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("bedtwin") : (self.parent_path() / "bedtwin").string();
}

Server::Server(asio::io_context& io, const Config& cfg)
    : io_(io), cfg_(cfg),
      store_((fs::create_directories(cfg.data_dir), (fs::path(cfg.data_dir) / "bedtwin.sqlite").string())),
      jobs_(io, store_,
            make_local_executor(io, {cfg.worker.empty() ? default_worker() : cfg.worker, cfg.threads,
                                     fs::absolute(cfg.files_root).string()}),
            cfg.data_dir, cfg.max_parallel),
      acceptor_(io), signals_(io, SIGINT, SIGTERM), disp_(cfg.limits) {
  register_methods();
  jobs_.on_notify = [this](std::int64_t id, const std::string& kind, const json& p) { broadcast(id, kind, p); };
}

void Server::start() {
  const tcp::endpoint ep = parse_listen(cfg_.listen);
  acceptor_.open(ep.protocol());
  acceptor_.set_option(tcp::acceptor::reuse_address(true));
  acceptor_.bind(ep);
  acceptor_.listen();
  const auto bound = acceptor_.local_endpoint();
  tokens_configured_ = store_.token_count() > 0;
  json info{{"host", bound.address().to_string()}, {"port", bound.port()}, {"pid", ::getpid()}, {"version", kVersion}};
  if (!cfg_.http_listen.empty() && cfg_.http_listen != "off") {
    const tcp::endpoint hep = parse_listen(cfg_.http_listen);
    http_ = std::make_unique<HttpServer>(io_, hep, [this](const HttpRequest& r) {
      const auto t0 = Clock::now();
      HttpResponse out = route(r);
      metrics_.http(out.route, out.status, std::chrono::duration<double>(Clock::now() - t0).count());
      return out;
    }, cfg_.idle_timeout_s);
    info["http_port"] = http_->port();
    spdlog::info("HTTP for dashboards and Prometheus on http://{}:{}/ (/metrics, /healthz, /api/v1/jobs)",
                 hep.address().to_string(), http_->port());
  }
  write_file_atomic((fs::path(cfg_.data_dir) / "server.json").string(), info.dump() + "\n");
  spdlog::info("bedtwin-server {} listening on {}:{} (data {}, {} job(s) at a time)", kVersion,
               bound.address().to_string(), bound.port(), cfg_.data_dir, cfg_.max_parallel);
  if (tokens_configured_)
    spdlog::info("auth: bearer tokens required (server.hello {{\"token\": ...}})");
  else
    spdlog::info("auth: no tokens configured: only loopback clients are served, with full access");
  if (!ep.address().is_loopback() && !tokens_configured_)
    spdlog::warn("listening beyond loopback without tokens: remote clients will be refused");
  signals_.async_wait([this](boost::system::error_code ec, int sig) {
    if (!ec) {
      spdlog::info("signal {}: stopping (running jobs write their checkpoints)", sig);
      stop();
    }
  });
  jobs_.recover();
  accept();
}

void Server::accept() {
  acceptor_.async_accept([this](boost::system::error_code ec, tcp::socket sock) {
    if (ec) {
      if (ec != asio::error::operation_aborted) {
        spdlog::warn("accept failed: {}", ec.message());
        accept();
      }
      return;
    }
    ++connection_counter_;
    auto s = std::make_shared<Session>(std::move(sock), *this, cfg_.limits.max_message_bytes);
    if (sessions_.size() >= cfg_.max_connections) {
      sessions_.insert(s);
      s->start();
      s->fail_and_close(protocol::Dispatcher::error_line(
          code::kOverloaded, "too many connections (" + std::to_string(cfg_.max_connections) + "); try later",
          json{{"reason", "too_many_connections"}, {"field", ""}, {"detail", ""}}));
    } else {
      sessions_.insert(s);
      s->start();
    }
    accept();
  });
}

void Server::stop() {
  boost::system::error_code ignore;
  acceptor_.close(ignore);
  if (http_) http_->stop();
  auto all = sessions_;
  for (auto& s : all) s->close();
  jobs_.shutdown([this] {
    spdlog::info("all workers stopped; bye");
    io_.stop();
  });
}

void Server::log_call(const protocol::CallContext& ctx, const protocol::CallRecord& r) {
  // Unknown names are counted together: a hostile client must not grow the label set.
  metrics_.rpc(disp_.has(r.method) ? r.method : std::string("unknown"), !r.error_code, r.duration_s);
  spdlog::info("request peer={} who={} method={} outcome={} ms={:.3f}", ctx.peer,
               ctx.identity.empty() ? "-" : ctx.identity, r.method.empty() ? "-" : r.method,
               r.error_code ? "error:" + std::to_string(*r.error_code) : std::string("ok"), 1e3 * r.duration_s);
}

void Server::broadcast(std::int64_t job, const std::string& kind, const json& params) {
  const bool progress = kind == "job.progress";
  const auto now = Clock::now();
  std::string line;
  const auto all = sessions_;  // a send may close (and remove) a session
  for (const auto& s : all) {
    auto it = s->subs.find(job);
    if (it == s->subs.end()) {
      if (!s->sub_all) continue;
      it = s->subs.emplace(job, Session::Sub{}).first;
    }
    if (progress) {
      if (now - it->second.last < std::chrono::duration<double>(s->sub_interval_s)) continue;
      it->second.last = now;
    }
    if (line.empty()) line = protocol::notification_line(kind, params);
    s->send(line, progress);
  }
}

std::int64_t job_id_param(const json& p) { return protocol::get_int(p, "job_id", std::nullopt, 1); }

// Indices of the points to keep: all inside [lo, hi], or per bucket its first, min and max
// and last sample (so peaks survive decimation), at most max_points in all.
std::vector<std::size_t> decimate(const std::vector<double>& t, const std::vector<double>& v, double lo, double hi,
                                  std::size_t max_points) {
  std::size_t a = 0, b = t.size();
  while (a < b && t[a] < lo) ++a;
  while (b > a && t[b - 1] > hi) --b;
  std::vector<std::size_t> idx;
  const std::size_t n = b - a;
  if (n <= max_points) {
    for (std::size_t k = a; k < b; ++k) idx.push_back(k);
    return idx;
  }
  const std::size_t buckets = std::max<std::size_t>(1, max_points / 2);
  for (std::size_t q = 0; q < buckets; ++q) {
    const std::size_t s = a + n * q / buckets, e = a + n * (q + 1) / buckets;
    if (s >= e) continue;
    std::size_t mn = s, mx = s;
    for (std::size_t k = s; k < e; ++k) {
      if (v[k] < v[mn]) mn = k;
      if (v[k] > v[mx]) mx = k;
    }
    idx.push_back(std::min(mn, mx));
    if (mn != mx) idx.push_back(std::max(mn, mx));
  }
  return idx;
}

struct SeriesSlice {
  std::string unit;
  std::vector<double> time, values;
  std::size_t length = 0;
};

SeriesSlice slice(const db::RunFileReader& rf, const std::vector<db::SeriesInfo>& available, const std::vector<double>& t,
                  const std::string& name, double lo, double hi, std::size_t max_points) {
  const std::vector<double> v = rf.read(name);
  SeriesSlice s;
  for (const auto& a : available)
    if (a.name == name) s.unit = a.unit;
  s.length = v.size();
  for (std::size_t k : decimate(t, v, lo, hi, max_points)) {
    s.time.push_back(t[k]);
    s.values.push_back(v[k]);
  }
  return s;
}

json Server::results(const json& p) {
  protocol::allow_only(p, {"job_id", "series", "from", "to", "max_points", "summary"});
  const std::int64_t id = job_id_param(p);
  const double lo = protocol::get_number(p, "from", -1e300), hi = protocol::get_number(p, "to", 1e300);
  const auto max_points = static_cast<std::size_t>(protocol::get_int(p, "max_points", 2000, 2, 1000000));
  const bool with_summary = protocol::get_bool(p, "summary", true);
  auto j = store_.job(id);
  if (!j) throw RpcError(code::kNotFound, "not_found", "no job " + std::to_string(id), "job_id");
  auto run = store_.run_of_job(id);
  if (j->state != "succeeded" || !run || !run->complete)
    throw RpcError(code::kBadState, "not_complete",
                   "job " + std::to_string(id) + " has no results (state " + j->state + ")", "job_id");
  std::vector<std::string> names;
  db::RunFileReader rf(run->h5_path);
  const auto available = rf.series();
  if (p.contains("series")) {
    const json& s = p["series"];
    if (s.is_string()) {
      names.push_back(s.get<std::string>());
    } else if (s.is_array()) {
      for (const json& e : s) {
        if (!e.is_string()) throw RpcError(code::kInvalidParams, "wrong_type", "'series' must hold names", "series");
        names.push_back(e.get<std::string>());
      }
    } else {
      throw RpcError(code::kInvalidParams, "wrong_type", "'series' must be a name or an array of names", "series");
    }
  } else {
    for (const auto& s : available)
      if (s.name != "time") names.push_back(s.name);
  }
  json avail = json::array();
  for (const auto& s : available) avail.push_back({{"name", s.name}, {"unit", s.unit}, {"length", s.length}});
  const std::vector<double> t = rf.read("time");
  json series = json::object();
  for (const std::string& n : names) {
    if (!rf.has_series(n))
      throw RpcError(code::kNotFound, "no_series", "run of job " + std::to_string(id) + " has no series '" + n + "'",
                     "series", "see 'available'");
    SeriesSlice sl = slice(rf, available, t, n, lo, hi, max_points);
    series[n] = {{"unit", sl.unit}, {"time", std::move(sl.time)}, {"values", std::move(sl.values)}, {"length", sl.length}};
  }
  json out{{"job_id", id}, {"available", avail}, {"series", series}, {"decimation", "min-max per bucket"}};
  if (with_summary) out["summary"] = client_summary(run->summary_json);
  json artifacts = json::array();
  const fs::path dir = j->run_dir;
  std::error_code ec;
  std::size_t count = 0;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator() && count < 2000; ++it, ++count)
    if (it->is_regular_file() && it->path().filename().string()[0] != '.')
      artifacts.push_back({{"path", fs::relative(it->path(), dir).string()}, {"bytes", it->file_size()}});
  out["artifacts"] = artifacts;
  out["run_dir"] = dir.string();
  return out;
}

Metrics::Gauges Server::gauges() {
  Metrics::Gauges g;
  g.jobs_by_state = store_.job_counts();
  g.queue_length = g.jobs_by_state["queued"];
  g.running = static_cast<std::int64_t>(jobs_.running_count());
  g.connections = static_cast<std::int64_t>(sessions_.size());
  g.steps_per_s = jobs_.total_steps_per_s();
  g.uptime_s = std::chrono::duration<double>(Clock::now() - started_).count();
  return g;
}

namespace {
HttpResponse json_response(int status, const json& body, const char* route) {
  return {status, "application/json", body.dump(-1, ' ', false, json::error_handler_t::replace), route};
}
HttpResponse http_error(int status, const std::string& msg, const char* route) {
  return json_response(status, json{{"error", msg}}, route);
}
// "12" -> 12; anything else -> nothing.
std::optional<std::int64_t> to_id(const std::string& s) {
  if (s.empty() || s.size() > 18 || s.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  const std::int64_t v = std::stoll(s);
  return v > 0 ? std::optional<std::int64_t>(v) : std::nullopt;
}
std::optional<double> to_number(const std::map<std::string, std::string>& q, const char* key) {
  auto it = q.find(key);
  if (it == q.end() || it->second.empty()) return std::nullopt;
  std::size_t used = 0;
  const double v = std::stod(it->second, &used);
  if (used != it->second.size() || !std::isfinite(v)) throw std::invalid_argument(key);
  return v;
}
}  // namespace

// Read-only HTTP: health, metrics, and JSON the Grafana Infinity data source reads.
HttpResponse Server::route(const HttpRequest& r) {
  if (r.path == "/healthz") return json_response(200, json{{"status", "ok"}, {"version", kVersion}}, "/healthz");
  // The page holds no data; what it shows comes from the API below, under the same auth rule.
  if (r.path == "/" || r.path == "/index.html") return {200, "text/html; charset=utf-8", kDashboardHtml, "/"};
  // The same rule as the protocol: tokens when configured, else loopback only.
  if (tokens_configured_) {
    const std::string prefix = "Bearer ";
    if (r.authorization.rfind(prefix, 0) != 0) return http_error(401, "a bearer token is required", "unauthorized");
    if (!store_.token_scope(db::sha256_hex(r.authorization.substr(prefix.size()))))
      return http_error(401, "unknown or revoked token", "unauthorized");
  } else if (!r.loopback) {
    return http_error(403, "no tokens are configured: only loopback clients are served", "forbidden");
  }
  if (r.path == "/metrics") return {200, "text/plain; version=0.0.4; charset=utf-8", metrics_.render(gauges()), "/metrics"};
  if (r.path == "/api/v1/health") {
    const Metrics::Gauges g = gauges();
    return json_response(200, json{{"status", "ok"}, {"version", kVersion}, {"uptime_s", g.uptime_s}, {"jobs", g.jobs_by_state},
                                   {"running", g.running}, {"steps_per_s", g.steps_per_s}, {"connections", g.connections}},
                         "/api/v1/health");
  }
  std::vector<std::string> parts;
  for (std::size_t a = 1; a <= r.path.size();) {
    const std::size_t b = std::min(r.path.find('/', a), r.path.size());
    parts.push_back(r.path.substr(a, b - a));
    a = b + 1;
  }
  try {
    if (parts.size() >= 3 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "jobs") {
      if (parts.size() == 3) {
        db::JobFilter f;
        if (auto it = r.query.find("state"); it != r.query.end() && !it->second.empty()) f.state = it->second;
        f.limit = static_cast<int>(std::clamp(to_number(r.query, "limit").value_or(100.0), 1.0, 500.0));
        f.after_id = static_cast<std::int64_t>(std::max(0.0, to_number(r.query, "after").value_or(0.0)));
        json arr = json::array();
        for (const auto& j : store_.jobs(f)) arr.push_back(jobs_.job_json(j));
        return json_response(200, arr, "/api/v1/jobs");
      }
      if (parts.size() == 4) {
        const auto id = to_id(parts[3]);
        auto j = id ? store_.job(*id) : std::nullopt;
        if (!j) return http_error(404, "no job " + parts[3], "/api/v1/jobs/{id}");
        return json_response(200, jobs_.job_json(*j), "/api/v1/jobs/{id}");
      }
    }
    if (parts.size() == 3 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "measurements") {
      json arr = json::array();
      for (const auto& m : store_.measurements(0, 500)) arr.push_back(analysis::measurement_json(m));
      return json_response(200, arr, "/api/v1/measurements");
    }
    if (parts.size() == 6 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "measurements" && parts[4] == "series") {
      const char* route = "/api/v1/measurements/{id}/series/{name}";
      const auto id = to_id(parts[3]);
      if (!id || !store_.measurement(*id)) return http_error(404, "no measurement " + parts[3], route);
      const double mp = to_number(r.query, "max_points").value_or(2000);
      if (!(mp >= 2 && mp <= 1e6)) return http_error(400, "max_points must be in [2, 1000000]", route);
      json q{{"measurement_id", *id}, {"series", parts[5]}, {"max_points", static_cast<std::int64_t>(mp)}};
      if (auto v = to_number(r.query, "from")) q["from"] = *v;
      if (auto v = to_number(r.query, "to")) q["to"] = *v;
      try {
        const json m = measurement_series(q);
        const json& s = m["series"][parts[5]];
        json rows = json::array();
        for (std::size_t k = 0; k < s["time"].size(); ++k) rows.push_back({{"time", s["time"][k]}, {"value", s["values"][k]}});
        return json_response(200, json{{"measurement_id", *id}, {"name", parts[5]}, {"unit", s["unit"]}, {"rows", rows}}, route);
      } catch (const RpcError& e) {
        return http_error(404, e.what(), route);
      }
    }
    if (parts.size() == 5 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "runs" && parts[4] == "summary") {
      const auto id = to_id(parts[3]);
      auto run = id ? store_.run_of_job(*id) : std::nullopt;
      if (!run || !run->complete) return http_error(404, "no complete run for job " + parts[3], "/api/v1/runs/{id}/summary");
      return json_response(200, client_summary(run->summary_json), "/api/v1/runs/{id}/summary");
    }
    // The report of a comparison, diagnosis or paper run: report.md and its plots, nothing else.
    if (parts.size() >= 6 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "runs" && parts[4] == "report") {
      const char* route = "/api/v1/runs/{id}/report/{file}";
      const auto id = to_id(parts[3]);
      auto run = id ? store_.run_of_job(*id) : std::nullopt;
      if (!run || !run->complete) return http_error(404, "no complete run for job " + parts[3], route);
      fs::path rel;
      for (std::size_t k = 5; k < parts.size(); ++k) {
        const std::string& c = parts[k];
        const bool ok = !c.empty() && c != "." && c != ".." &&
                        std::all_of(c.begin(), c.end(), [](char ch) { return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.'; });
        if (!ok) return http_error(400, "bad file name in the report path", route);
        rel /= c;
      }
      const std::string ext = rel.extension().string();
      if (ext != ".md" && ext != ".png" && ext != ".json") return http_error(404, "reports hold .md, .png and .json files", route);
      const fs::path file = fs::path(run->h5_path).parent_path() / "report" / rel;
      if (!fs::is_regular_file(file)) return http_error(404, "no report file '" + rel.string() + "'", route);
      return {200, ext == ".png" ? "image/png" : ext == ".md" ? "text/markdown; charset=utf-8" : "application/json",
              read_file(file.string()), route};
    }
    if (parts.size() >= 5 && parts[0] == "api" && parts[1] == "v1" && parts[2] == "runs" && parts[4] == "series") {
      const char* route = parts.size() == 5 ? "/api/v1/runs/{id}/series" : "/api/v1/runs/{id}/series/{name}";
      const auto id = to_id(parts[3]);
      auto run = id ? store_.run_of_job(*id) : std::nullopt;
      if (!run || !run->complete) return http_error(404, "no complete run for job " + parts[3], route);
      db::RunFileReader rf(run->h5_path);
      const auto available = rf.series();
      if (parts.size() == 5) {
        json arr = json::array();
        for (const auto& a : available) arr.push_back({{"name", a.name}, {"unit", a.unit}, {"length", a.length}});
        return json_response(200, arr, route);
      }
      if (parts.size() != 6 || !rf.has_series(parts[5])) return http_error(404, "no series '" + parts[5] + "'", route);
      const double mp = to_number(r.query, "max_points").value_or(2000);
      if (!(mp >= 2 && mp <= 1e6)) return http_error(400, "max_points must be in [2, 1000000]", route);
      const SeriesSlice sl = slice(rf, available, rf.read("time"), parts[5], to_number(r.query, "from").value_or(-1e300),
                                   to_number(r.query, "to").value_or(1e300), static_cast<std::size_t>(mp));
      json rows = json::array();
      for (std::size_t k = 0; k < sl.time.size(); ++k) rows.push_back({{"time", sl.time[k]}, {"value", sl.values[k]}});
      return json_response(200, json{{"job_id", *id}, {"name", parts[5]}, {"unit", sl.unit}, {"length", sl.length}, {"rows", rows}},
                           route);
    }
  } catch (const std::invalid_argument& e) {
    return http_error(400, std::string("bad query parameter '") + e.what() + "'", "bad_request");
  } catch (const db::RunFileError& e) {
    return http_error(500, e.what(), "run_file");
  }
  return http_error(404, "no such resource; try /healthz, /metrics, /api/v1/jobs, /api/v1/jobs/{id}, "
                    "/api/v1/runs/{id}/series, /api/v1/runs/{id}/series/{name}?from=&to=&max_points=, /api/v1/runs/{id}/summary, "
                    "/api/v1/runs/{id}/report/{file}", "not_found");
}

// True when `p` lies inside `root` (both canonical).
bool inside(const fs::path& root, const fs::path& p) {
  auto r = root.begin(), q = p.begin();
  for (; r != root.end(); ++r, ++q)
    if (q == p.end() || *r != *q) return false;
  return true;
}

json Server::import_measurement(const json& p, const protocol::CallContext& ctx) {
  protocol::allow_only(p, {"path", "log_json", "data_csv"});
  std::string log_json, data_csv, source;
  if (p.contains("path")) {
    if (p.contains("log_json") || p.contains("data_csv"))
      throw RpcError(code::kInvalidParams, "ambiguous", "give either 'path' or 'log_json' with 'data_csv'", "path");
    if (cfg_.import_root.empty())
      throw RpcError(code::kForbidden, "no_import_root",
                     "this server reads no files for clients (start it with --import-root DIR, or send the log inline)", "path");
    const fs::path root = fs::weakly_canonical(fs::absolute(cfg_.import_root));
    const std::string given = protocol::get_string(p, "path");
    const fs::path dir = fs::weakly_canonical(fs::path(given).is_absolute() ? fs::path(given) : root / given);
    if (!inside(root, dir))
      throw RpcError(code::kForbidden, "outside_import_root", "'" + given + "' is outside the import root", "path");
    if (!fs::is_directory(dir)) throw RpcError(code::kNotFound, "no_such_log", "no bench-log folder '" + given + "'", "path");
    for (const char* f : {"log.json", "data.csv"})
      if (!fs::is_regular_file(dir / f))
        throw RpcError(code::kInvalidLog, "invalid_log", given + "/" + f + ": missing", "path");
    log_json = read_file((dir / "log.json").string());
    data_csv = read_file((dir / "data.csv").string());
    source = dir.string();
  } else {
    const json& lj = protocol::require(p, "log_json");
    log_json = lj.is_string() ? lj.get<std::string>() : lj.dump();
    data_csv = protocol::get_string(p, "data_csv");
    source = "inline";
  }
  try {
    const analysis::Imported imp =
        analysis::import_bench_log(store_, cfg_.data_dir, log_json, data_csv, source, ctx.identity);
    json out = analysis::measurement_json(imp.record);
    out["existing"] = imp.existing;
    return out;
  } catch (const analysis::BenchLogError& e) {
    const bool in_json = e.file().size() >= 8 && e.file().compare(e.file().size() - 8, 8, "log.json") == 0;
    std::string field = in_json ? "log_json" : "data_csv";
    if (in_json && !e.key().empty()) field += "." + e.key();
    std::string detail = e.line() ? "line " + std::to_string(e.line()) : std::string();
    if (!in_json && !e.key().empty()) detail += (detail.empty() ? "" : ", ") + std::string("column ") + e.key();
    throw RpcError(code::kInvalidLog, "invalid_log", e.what(), field, detail);
  }
}

json Server::measurement_series(const json& p) {
  protocol::allow_only(p, {"measurement_id", "series", "from", "to", "max_points"});
  const auto id = protocol::get_int(p, "measurement_id", std::nullopt, 1);
  const double lo = protocol::get_number(p, "from", -1e300), hi = protocol::get_number(p, "to", 1e300);
  const auto max_points = static_cast<std::size_t>(protocol::get_int(p, "max_points", 2000, 2, 1000000));
  auto m = store_.measurement(id);
  if (!m) throw RpcError(code::kNotFound, "not_found", "no measurement " + std::to_string(id), "measurement_id");
  json out = analysis::measurement_json(*m);
  db::RunFileReader rf(m->h5_path);
  const auto available = rf.series();
  const std::vector<double> t = rf.read("time");
  std::vector<std::string> names;
  if (p.contains("series")) {
    const json& s = p["series"];
    if (s.is_string()) names.push_back(s.get<std::string>());
    else if (s.is_array()) for (const json& e : s) names.push_back(e.is_string() ? e.get<std::string>() : std::string());
    else throw RpcError(code::kInvalidParams, "wrong_type", "'series' must be a name or an array of names", "series");
  }
  json series = json::object();
  for (const std::string& n : names) {
    if (!rf.has_series(n) || n == "time")
      throw RpcError(code::kNotFound, "no_series", "measurement " + std::to_string(id) + " has no channel '" + n + "'", "series");
    // Missing samples (NaN) are left out before decimating: JSON has no NaN.
    const std::vector<double> v = rf.read(n);
    std::vector<double> ft, fv;
    for (std::size_t k = 0; k < v.size(); ++k)
      if (std::isfinite(v[k])) {
        ft.push_back(t[k]);
        fv.push_back(v[k]);
      }
    json tt = json::array(), vv = json::array();
    for (std::size_t k : decimate(ft, fv, lo, hi, max_points)) {
      tt.push_back(ft[k]);
      vv.push_back(fv[k]);
    }
    SeriesSlice sl;
    sl.length = v.size();
    for (const auto& a : available)
      if (a.name == n) sl.unit = a.unit;
    series[n] = {{"unit", sl.unit}, {"time", tt}, {"values", vv}, {"length", sl.length}};
  }
  out["series"] = series;
  return out;
}

void Server::register_methods() {
  using protocol::Method;
  using protocol::Scope;
  disp_.add("server.hello", Method{Scope::kNone, [this](const json& p, protocol::CallContext& ctx) {
    protocol::allow_only(p, {"client", "token", "protocol", "version"});
    const std::string client = protocol::get_string(p, "client", "unknown");
    if (p.contains("protocol") && protocol::get_string(p, "protocol") != protocol::kProtocolName)
      throw RpcError(code::kInvalidParams, "bad_protocol", "this server speaks '" + std::string(protocol::kProtocolName) + "'", "protocol");
    if (p.contains("version") && protocol::get_int(p, "version") > protocol::kProtocolVersion)
      throw RpcError(code::kInvalidParams, "bad_version",
                     "protocol version " + std::to_string(protocol::get_int(p, "version")) + " is newer than the server's " +
                         std::to_string(protocol::kProtocolVersion), "version");
    const std::string token = protocol::get_string(p, "token", "");
    std::string mode;
    if (!token.empty() || tokens_configured_) {
      if (token.empty()) throw RpcError(code::kUnauthorized, "token_required", "this server requires a bearer token", "token");
      auto scope = store_.token_scope(db::sha256_hex(token));
      if (!scope) throw RpcError(code::kUnauthorized, "bad_token", "unknown or revoked token", "token");
      ctx.granted = *protocol::scope_from_name(*scope);
      ctx.identity = "token:" + db::sha256_hex(token).substr(0, 12);
      mode = "token";
    } else {
      const bool loopback = ctx.peer.rfind("127.", 0) == 0 || ctx.peer.rfind("::1", 0) == 0;
      if (!loopback)
        throw RpcError(code::kUnauthorized, "loopback_only", "no tokens are configured: only loopback clients are served", "token");
      ctx.granted = Scope::kAdmin;
      ctx.identity = "local";
      mode = "loopback";
    }
    ctx.hello_done = true;
    const json methods = disp_.names();
    return json{{"protocol", protocol::kProtocolName}, {"version", protocol::kProtocolVersion},
                {"server", std::string("bedtwin-server ") + kVersion}, {"client", client},
                {"auth", {{"mode", mode}, {"scope", protocol::scope_name(ctx.granted)}}},
                {"methods", methods},
                {"limits", {{"max_message_bytes", cfg_.limits.max_message_bytes}, {"max_depth", cfg_.limits.max_depth},
                            {"max_batch", cfg_.limits.max_batch}, {"submits_per_minute", cfg_.submits_per_minute}}}};
  }, true});

  disp_.add("server.health", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {});
    return json{{"status", "ok"}, {"version", kVersion},
                {"uptime_s", std::chrono::duration<double>(Clock::now() - started_).count()},
                {"jobs", store_.job_counts()}, {"running", jobs_.running_count()},
                {"steps_per_s", jobs_.total_steps_per_s()}, {"connections", sessions_.size()},
                {"schema_version", store_.schema_version()}};
  }});

  // Comparison and diagnosis programs name a stored bench log by measurement_id; the server
  // gives the worker its folder. Clients never name files for them.
  // The folder of a finished bed job, for programs that name a bed by its job.
  auto bed_folder = [this](std::int64_t id, const std::string& field) {
    const auto j = store_.job(id);
    if (!j) throw RpcError(code::kNotFound, "not_found", "no job " + std::to_string(id), field);
    if (j->type != "bed" || j->state != "succeeded")
      throw RpcError(code::kInvalidProgram, "invalid_program",
                     field + ": job " + std::to_string(id) + " is a " + j->type + " job in state " + j->state + "; a finished bed job is needed",
                     field);
    return fs::absolute(fs::path(j->run_dir)).string();
  };
  auto resolve = [this, bed_folder](const json& prog) {
    if (!prog.is_object() || !prog.contains("type") || !prog["type"].is_string()) return prog;
    const std::string type = prog["type"].get<std::string>();
    if (type == "bed_run" || type == "paper") {
      // A loading program (or the study's cases) on a built bed names the bed by the job that built it.
      if (prog.contains("bed_dir"))
        throw RpcError(code::kInvalidProgram, "invalid_program", "program.bed_dir: set by the server; name the bed by bed_job",
                       "program.bed_dir");
      if (!prog.contains("bed_job") || !prog["bed_job"].is_number_integer())
        throw RpcError(code::kInvalidProgram, "invalid_program", "program.bed_job: the id of the job that built the bed is required",
                       "program.bed_job");
      json out = prog;
      out["bed_dir"] = bed_folder(prog["bed_job"].get<std::int64_t>(), "program.bed_job");
      // The study's cases may also run on other packings of the bed, named by their jobs.
      if (type == "paper" && prog.contains("replica_dirs"))
        throw RpcError(code::kInvalidProgram, "invalid_program", "program.replica_dirs: set by the server; name the beds by replica_bed_jobs",
                       "program.replica_dirs");
      if (type == "paper" && prog.contains("replica_bed_jobs")) {
        const json& r = prog["replica_bed_jobs"];
        if (!r.is_array() || r.empty() || r.size() > 5)
          throw RpcError(code::kInvalidProgram, "invalid_program", "program.replica_bed_jobs: a list of one to five bed jobs",
                         "program.replica_bed_jobs");
        out["replica_dirs"] = json::array();
        for (std::size_t i = 0; i < r.size(); ++i) {
          const std::string field = "program.replica_bed_jobs[" + std::to_string(i) + "]";
          if (!r[i].is_number_integer())
            throw RpcError(code::kInvalidProgram, "invalid_program", field + ": expected the id of a job that built a bed", field);
          out["replica_dirs"].push_back(bed_folder(r[i].get<std::int64_t>(), field));
        }
      }
      return out;
    }
    if (type == "coupled" && prog.contains("scene") && prog["scene"].is_object() && prog["scene"].contains("bed") &&
        prog["scene"]["bed"].is_object()) {
      // A coupled run on a built bed names it by the job that built it, like a bed_run.
      const json& bed = prog["scene"]["bed"];
      if (bed.contains("saved"))
        throw RpcError(code::kInvalidProgram, "invalid_program", "program.scene.bed.saved: set by the server; name the bed by bed_job",
                       "program.scene.bed.saved");
      if (!bed.contains("bed_job")) return prog;
      if (!bed["bed_job"].is_number_integer())
        throw RpcError(code::kInvalidProgram, "invalid_program", "program.scene.bed.bed_job: expected the id of the job that built the bed",
                       "program.scene.bed.bed_job");
      json out = prog;
      out["scene"]["bed"]["saved"] = bed_folder(bed["bed_job"].get<std::int64_t>(), "program.scene.bed.bed_job");
      return out;
    }
    if (type != "comparison" && type != "diagnosis") return prog;
    if (prog.contains("log"))
      throw RpcError(code::kInvalidProgram, "invalid_program", "program.log: set by the server; name the log by measurement_id",
                     "program.log");
    if (!prog.contains("measurement_id") || !prog["measurement_id"].is_number_integer())
      throw RpcError(code::kInvalidProgram, "invalid_program", "program.measurement_id: an imported bench log's id is required",
                     "program.measurement_id");
    const auto id = prog["measurement_id"].get<std::int64_t>();
    const auto m = store_.measurement(id);
    if (!m) throw RpcError(code::kNotFound, "not_found", "no measurement " + std::to_string(id), "program.measurement_id");
    json out = prog;
    out["log"] = fs::absolute(fs::path(m->h5_path).parent_path()).string();
    return out;
  };
  auto validate = [this](const json& prog) {
    try {
      return program::validate_program(prog, fs::absolute(cfg_.files_root).string());
    } catch (const program::ProgramError& e) {
      throw RpcError(code::kInvalidProgram, "invalid_program", e.what(), "program" + (e.field().empty() ? "" : "." + e.field()));
    }
  };
  auto info_json = [](const program::ProgramInfo& i) {
    return json{{"type", i.type}, {"name", i.name}, {"total_steps", i.total_steps}, {"spheres", i.spheres},
                {"bodies", i.bodies}, {"dt_s", i.dt}, {"rayleigh_dt_s", i.rayleigh_dt}, {"warnings", i.warnings}};
  };

  disp_.add("program.validate", Method{Scope::kRead, [=](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {"program"});
    json out = info_json(validate(resolve(protocol::require(p, "program"))));
    out["valid"] = true;
    return out;
  }});

  auto submit = [=, this](const json& program, const json& p, protocol::CallContext& ctx) {
    std::optional<std::string> key;
    if (p.contains("idempotency_key")) {
      key = protocol::get_string(p, "idempotency_key");
      if (key->empty() || key->size() > 200)
        throw RpcError(code::kInvalidParams, "out_of_range", "'idempotency_key' must have 1 to 200 characters", "idempotency_key");
    }
    if (!submit_limiter_.allow(ctx.identity, cfg_.submits_per_minute))
      throw RpcError(code::kRateLimited, "rate_limited",
                     "more than " + std::to_string(cfg_.submits_per_minute) + " submits per minute", "", "wait and retry");
    const json resolved = resolve(program);
    const program::ProgramInfo info = validate(resolved);
    const std::string name = protocol::get_string(p, "name", info.name);
    try {
      auto r = store_.submit(program::canonical_text(resolved), name, info.type, info.total_steps, key, ctx.identity);
      if (!r.existing) jobs_.kick();
      json out = jobs_.job_json(r.job);
      out["existing"] = r.existing;
      out["warnings"] = info.warnings;  // the check's, as program.validate gives them
      return out;
    } catch (const db::ConflictError& e) {
      throw RpcError(code::kConflict, "idempotency_conflict", e.what(), "idempotency_key");
    }
  };

  disp_.add("job.submit", Method{Scope::kSubmit, [=](const json& p, protocol::CallContext& ctx) {
    protocol::allow_only(p, {"program", "idempotency_key", "name"});
    return submit(protocol::require(p, "program"), p, ctx);
  }});

  // compare.run and diagnose.run: a comparison or diagnosis job of an imported bench log (the
  // work runs in a worker, with progress; the answer is the job, its result comes by run.results).
  for (const char* kind : {"comparison", "diagnosis"}) {
    const std::string method = std::string(kind) == "comparison" ? "compare.run" : "diagnose.run";
    disp_.add(method, Method{Scope::kSubmit, [=](const json& p, protocol::CallContext& ctx) {
      protocol::allow_only(p, {"measurement_id", "program", "model", "name", "idempotency_key"});
      json prog{{"type", kind}, {"measurement_id", protocol::get_int(p, "measurement_id", std::nullopt, 1)}};
      if (p.contains("program")) prog["program"] = p["program"];
      if (p.contains("model")) prog["model"] = p["model"];
      return submit(prog, p, ctx);
    }});
  }

  disp_.add("job.get", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {"job_id"});
    const auto id = job_id_param(p);
    auto j = store_.job(id);
    if (!j) throw RpcError(code::kNotFound, "not_found", "no job " + std::to_string(id), "job_id");
    return jobs_.job_json(*j);
  }});

  disp_.add("job.list", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {"state", "name", "after", "limit"});
    db::JobFilter f;
    if (p.contains("state")) {
      f.state = protocol::get_string(p, "state");
      static const std::set<std::string> states{"queued", "running", "succeeded", "failed", "cancelled", "interrupted"};
      if (!states.count(*f.state))
        throw RpcError(code::kInvalidParams, "bad_state_name", "unknown state '" + *f.state + "'", "state",
                       "queued, running, succeeded, failed, cancelled or interrupted");
    }
    if (p.contains("name")) f.name_contains = protocol::get_string(p, "name");
    f.after_id = protocol::get_int(p, "after", 0, 0);
    f.limit = static_cast<int>(protocol::get_int(p, "limit", 50, 1, 500));
    json arr = json::array();
    const auto list = store_.jobs(f);
    for (const auto& j : list) arr.push_back(jobs_.job_json(j));
    json next = static_cast<int>(list.size()) == f.limit ? json(list.back().id) : json(nullptr);
    return json{{"jobs", arr}, {"next_after", next}};
  }});

  disp_.add("job.cancel", Method{Scope::kSubmit, [this](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {"job_id"});
    const auto id = job_id_param(p);
    try {
      return jobs_.job_json(jobs_.cancel(id));
    } catch (const std::out_of_range& e) {
      throw RpcError(code::kNotFound, "not_found", e.what(), "job_id");
    } catch (const std::logic_error& e) {
      throw RpcError(code::kBadState, "already_ended", e.what(), "job_id");
    }
  }});

  disp_.add("job.subscribe", Method{Scope::kRead, [this](const json& p, protocol::CallContext& ctx) {
    protocol::allow_only(p, {"job_id", "interval_s"});
    auto* s = static_cast<Session*>(ctx.session);
    const double iv = protocol::get_number(p, "interval_s", 0.5);
    if (!(iv >= 0.05 && iv <= 3600))
      throw RpcError(code::kInvalidParams, "out_of_range", "'interval_s' must be in [0.05, 3600]", "interval_s");
    s->sub_interval_s = iv;
    if (!p.contains("job_id")) {
      s->sub_all = true;
      return json{{"subscribed", "all"}, {"interval_s", iv}};
    }
    const auto id = job_id_param(p);
    auto j = store_.job(id);
    if (!j) throw RpcError(code::kNotFound, "not_found", "no job " + std::to_string(id), "job_id");
    s->subs[id] = {};
    return json{{"subscribed", id}, {"interval_s", iv}, {"job", jobs_.job_json(*j)}};
  }});

  disp_.add("job.unsubscribe", Method{Scope::kRead, [](const json& p, protocol::CallContext& ctx) {
    protocol::allow_only(p, {"job_id"});
    auto* s = static_cast<Session*>(ctx.session);
    if (!p.contains("job_id")) {
      s->sub_all = false;
      s->subs.clear();
      return json{{"unsubscribed", "all"}};
    }
    s->subs.erase(job_id_param(p));
    return json{{"unsubscribed", job_id_param(p)}};
  }});

  disp_.add("measurement.import", Method{Scope::kSubmit, [this](const json& p, protocol::CallContext& ctx) {
    return import_measurement(p, ctx);
  }});

  disp_.add("measurement.list", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    protocol::allow_only(p, {"after", "limit"});
    const auto after = protocol::get_int(p, "after", 0, 0);
    const int limit = static_cast<int>(protocol::get_int(p, "limit", 50, 1, 500));
    json arr = json::array();
    const auto list = store_.measurements(after, limit);
    for (const auto& m : list) arr.push_back(analysis::measurement_json(m));
    return json{{"measurements", arr},
                {"next_after", static_cast<int>(list.size()) == limit ? json(list.back().id) : json(nullptr)}};
  }});

  disp_.add("measurement.get", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    try {
      return measurement_series(p);
    } catch (const db::RunFileError& e) {
      throw RpcError(code::kStorage, "measurement_file", e.what(), "measurement_id");
    }
  }});

  disp_.add("run.results", Method{Scope::kRead, [this](const json& p, protocol::CallContext&) {
    try {
      return results(p);
    } catch (const db::RunFileError& e) {
      throw RpcError(code::kStorage, "run_file", e.what(), "job_id");
    }
  }});
}

}  // namespace

int run(const Config& cfg) {
  asio::io_context io(1);
  Server srv(io, cfg);
  srv.start();
  // A handler that throws must not take the service down with its stored runs: log and go on.
  for (;;) {
    try {
      io.run();
      return 0;
    } catch (const std::exception& e) {
      spdlog::error("unexpected failure in an event handler (the server keeps running): {}", e.what());
    }
  }
}

}  // namespace bedtwin::server
