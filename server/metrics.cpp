#include "server/metrics.h"

#include <fmt/core.h>

namespace bedtwin::server {

std::string prometheus_label(const std::string& v) {
  std::string o;
  for (char c : v) {
    if (c == '\\' || c == '"') o += '\\';
    if (c == '\n') {
      o += "\\n";
      continue;
    }
    o += c;
  }
  return o;
}

void Metrics::Histogram::observe(double s) {
  for (std::size_t k = 0; k < kBuckets.size(); ++k)
    if (s <= kBuckets[k]) ++counts[k];
  ++count;
  sum += s;
}

void Metrics::rpc(const std::string& method, bool ok, double seconds) {
  ++rpc_total_[{method, ok ? "ok" : "error"}];
  rpc_latency_[method].observe(seconds);
}

void Metrics::http(const std::string& route, int status, double seconds) {
  ++http_total_[{route, std::to_string(status)}];
  http_latency_[route].observe(seconds);
}

namespace {
void histogram(std::string& out, const char* name, const char* label, const std::string& value,
               const std::array<std::uint64_t, Metrics::kBuckets.size()>& counts, std::uint64_t count, double sum) {
  const std::string l = prometheus_label(value);
  for (std::size_t k = 0; k < Metrics::kBuckets.size(); ++k)
    out += fmt::format("{}_bucket{{{}=\"{}\",le=\"{}\"}} {}\n", name, label, l, Metrics::kBuckets[k], counts[k]);
  out += fmt::format("{}_bucket{{{}=\"{}\",le=\"+Inf\"}} {}\n", name, label, l, count);
  out += fmt::format("{}_sum{{{}=\"{}\"}} {:.9g}\n", name, label, l, sum);
  out += fmt::format("{}_count{{{}=\"{}\"}} {}\n", name, label, l, count);
}
}  // namespace

std::string Metrics::render(const Gauges& g) const {
  std::string o;
  o += "# HELP bedtwin_jobs Jobs in the store by state.\n# TYPE bedtwin_jobs gauge\n";
  for (const auto& [s, n] : g.jobs_by_state) o += fmt::format("bedtwin_jobs{{state=\"{}\"}} {}\n", prometheus_label(s), n);
  o += "# HELP bedtwin_queue_length Jobs waiting to run.\n# TYPE bedtwin_queue_length gauge\n";
  o += fmt::format("bedtwin_queue_length {}\n", g.queue_length);
  o += "# HELP bedtwin_jobs_running Jobs whose worker is running.\n# TYPE bedtwin_jobs_running gauge\n";
  o += fmt::format("bedtwin_jobs_running {}\n", g.running);
  o += "# HELP bedtwin_solver_steps_per_second Time steps per second of all running jobs together.\n"
       "# TYPE bedtwin_solver_steps_per_second gauge\n";
  o += fmt::format("bedtwin_solver_steps_per_second {:.6g}\n", g.steps_per_s);
  o += "# HELP bedtwin_rpc_connections Open JSON-RPC connections.\n# TYPE bedtwin_rpc_connections gauge\n";
  o += fmt::format("bedtwin_rpc_connections {}\n", g.connections);
  o += "# HELP bedtwin_uptime_seconds Seconds since the server started.\n# TYPE bedtwin_uptime_seconds gauge\n";
  o += fmt::format("bedtwin_uptime_seconds {:.3f}\n", g.uptime_s);
  o += "# HELP bedtwin_rpc_requests_total JSON-RPC calls by method and outcome.\n"
       "# TYPE bedtwin_rpc_requests_total counter\n";
  for (const auto& [k, n] : rpc_total_)
    o += fmt::format("bedtwin_rpc_requests_total{{method=\"{}\",outcome=\"{}\"}} {}\n", prometheus_label(k.first), k.second, n);
  o += "# HELP bedtwin_rpc_request_duration_seconds JSON-RPC call latency.\n"
       "# TYPE bedtwin_rpc_request_duration_seconds histogram\n";
  for (const auto& [m, h] : rpc_latency_) histogram(o, "bedtwin_rpc_request_duration_seconds", "method", m, h.counts, h.count, h.sum);
  o += "# HELP bedtwin_http_requests_total HTTP requests by route and status.\n"
       "# TYPE bedtwin_http_requests_total counter\n";
  for (const auto& [k, n] : http_total_)
    o += fmt::format("bedtwin_http_requests_total{{route=\"{}\",code=\"{}\"}} {}\n", prometheus_label(k.first), k.second, n);
  o += "# HELP bedtwin_http_request_duration_seconds HTTP request latency.\n"
       "# TYPE bedtwin_http_request_duration_seconds histogram\n";
  for (const auto& [r, h] : http_latency_) histogram(o, "bedtwin_http_request_duration_seconds", "route", r, h.counts, h.count, h.sum);
  return o;
}

}  // namespace bedtwin::server
