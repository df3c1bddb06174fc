// bedtwin-server: the long-running service (JSON-RPC 2.0 over TCP, newline-delimited).
#include <CLI/CLI.hpp>
#include <iostream>
#include <spdlog/spdlog.h>

#include "bedtwin/version.h"

int main(int argc, char** argv) {
  CLI::App app{"BedTwin server: JSON-RPC 2.0 over TCP (newline-delimited)"};
  app.set_version_flag("--version", std::string("bedtwin-server ") + bedtwin::kVersion);
  std::string data_dir = "data";
  std::string listen = "127.0.0.1:7878";
  app.add_option("--data", data_dir, "Run store folder (SQLite + HDF5)");
  app.add_option("--listen", listen, "Address to listen on (loopback by default)");
  CLI11_PARSE(app, argc, argv);
  spdlog::error("the job service is not built yet in this version (see docs/roadmap.md); "
                "run scenes locally with `bedtwin dem SCENE.json`");
  return 2;
}
