// bedtwin-server: the long-running service (JSON-RPC 2.0 over TCP, newline-delimited).
#include <CLI/CLI.hpp>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <spdlog/spdlog.h>

#include "bedtwin/version.h"
#include "db/store.h"
#include "server/server.h"
#include "solver/dem/resume_journal.h"

namespace {

// 32 random bytes from the kernel, as hex.
std::string random_token() {
  std::ifstream in("/dev/urandom", std::ios::binary);
  unsigned char b[32];
  if (!in.read(reinterpret_cast<char*>(b), sizeof b)) throw std::runtime_error("cannot read /dev/urandom");
  static const char* hex = "0123456789abcdef";
  std::string s = "btw_";
  for (unsigned char c : b) {
    s += hex[c >> 4];
    s += hex[c & 15];
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"BedTwin server: JSON-RPC 2.0 over TCP, one message per line (docs/protocol.md)"};
  app.set_version_flag("--version", std::string("bedtwin-server ") + bedtwin::dem::build_id());  // version+commit[+dirty.hash]
  bedtwin::server::Config cfg;
  app.add_option("--data", cfg.data_dir, "Run store folder (bedtwin.sqlite, runs/)")->capture_default_str();
  app.add_option("--listen", cfg.listen, "HOST:PORT to listen on (loopback by default; port 0 picks a free one)")->capture_default_str();
  app.add_option("--http", cfg.http_listen, "HOST:PORT for HTTP (dashboard, /metrics, /api/v1); 'off' for none")->capture_default_str();
  app.add_option("--worker", cfg.worker, "The bedtwin executable that runs jobs (default: next to this server)");
  app.add_option("--files-root", cfg.files_root, "Folder that relative file names in programs resolve against")->capture_default_str();
  app.add_option("--import-root", cfg.import_root, "Folder below which measurement.import may read bench logs by path (default: none)");
  app.add_option("--jobs", cfg.max_parallel, "Jobs run at once")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--threads", cfg.threads, "Solver threads per job (0: all cores)")->check(CLI::Range(0, 1024))->capture_default_str();
  app.add_option("--max-message", cfg.limits.max_message_bytes, "Largest message in bytes")->check(CLI::Range(1024, 1 << 30))->capture_default_str();
  app.add_option("--max-depth", cfg.limits.max_depth, "Deepest JSON nesting")->check(CLI::Range(2, 1000))->capture_default_str();
  app.add_option("--max-batch", cfg.limits.max_batch, "Most requests in one batch")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--max-connections", cfg.max_connections, "Most open connections")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--max-inflight", cfg.max_inflight, "Answers queued per connection before the server stops reading it")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--idle-timeout", cfg.idle_timeout_s, "Seconds of silence before a connection is closed")->check(CLI::Range(0.1, 1e6))->capture_default_str();
  app.add_option("--submits-per-minute", cfg.submits_per_minute, "job.submit calls per caller per minute")->check(CLI::Range(1, 1000000))->capture_default_str();

  auto* token = app.add_subcommand("token", "Manage bearer tokens");
  auto* create = token->add_subcommand("create", "Create a token and print it (only its hash is stored)");
  std::string scope = "read", label;
  create->add_option("--scope", scope, "read, submit or admin")->check(CLI::IsMember({"read", "submit", "admin"}))->capture_default_str();
  create->add_option("--label", label, "Who or what the token is for");
  token->require_subcommand(1);
  token->fallthrough();
  create->fallthrough();  // --data may follow the subcommand

  CLI11_PARSE(app, argc, argv);
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %l %v");
  try {
    if (*create) {
      std::filesystem::create_directories(cfg.data_dir);
      bedtwin::db::Store store((std::filesystem::path(cfg.data_dir) / "bedtwin.sqlite").string());
      const std::string t = random_token();
      store.add_token(bedtwin::db::sha256_hex(t), scope, label);
      std::cout << t << "\n";
      std::cerr << "token with scope '" << scope << "' stored (hashed) in " << cfg.data_dir
                << "; the server now requires tokens (restart it if it is running)\n";
      return 0;
    }
    return bedtwin::server::run(cfg);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
