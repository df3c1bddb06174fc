#pragma once
// bedtwin-server: the JSON-RPC service (docs/protocol.md, docs/server.md).
#include <cstddef>
#include <string>

#include "protocol/jsonrpc.h"

namespace bedtwin::server {

struct Config {
  std::string data_dir = "bedtwin-data";
  std::string listen = "127.0.0.1:7878";  // port 0: any free port (written to DATA/server.json)
  std::string http_listen = "127.0.0.1:7879";  // HTTP for dashboards and Prometheus; "off": none
  std::string worker;                      // the `bedtwin` executable (default: next to the server)
  std::string files_root = ".";            // relative file names in programs resolve here
  std::string import_root;                 // measurement.import by path: only below this folder
  int max_parallel = 1;                    // jobs at once
  int threads = 0;                         // solver threads per job (0: all cores)
  protocol::Limits limits;
  std::size_t max_connections = 64;
  std::size_t max_inflight = 16;        // responses queued per connection before reading pauses
  double idle_timeout_s = 300.0;        // a connection silent this long is closed
  int submits_per_minute = 60;          // per caller
  std::size_t max_queued_output = 8 << 20;  // bytes; a client that never reads is dropped
};

// Runs until SIGINT/SIGTERM; returns the process exit status.
int run(const Config& cfg);

}  // namespace bedtwin::server
