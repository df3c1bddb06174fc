#pragma once
// Counters and latency histograms, rendered in the Prometheus text exposition format
// (https://prometheus.io/docs/instrumenting/exposition_formats/). Single-threaded (the
// server's event loop), so no locks.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>

namespace bedtwin::server {

class Metrics {
 public:
  // Histogram bucket upper bounds in seconds.
  static constexpr std::array<double, 12> kBuckets = {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005,
                                                      0.01,   0.025,   0.05,   0.1,   0.5,    2.5};
  void rpc(const std::string& method, bool ok, double seconds);
  void http(const std::string& route, int status, double seconds);

  struct Gauges {
    std::map<std::string, std::int64_t> jobs_by_state;
    std::int64_t queue_length = 0, running = 0, connections = 0;
    double steps_per_s = 0.0, uptime_s = 0.0;
  };
  std::string render(const Gauges& g) const;

 private:
  struct Histogram {
    std::array<std::uint64_t, kBuckets.size()> counts{};
    std::uint64_t count = 0;
    double sum = 0.0;
    void observe(double s);
  };
  std::map<std::pair<std::string, std::string>, std::uint64_t> rpc_total_, http_total_;
  std::map<std::string, Histogram> rpc_latency_, http_latency_;
};

// Escapes a label value (backslash, quote, newline).
std::string prometheus_label(const std::string& v);

}  // namespace bedtwin::server
