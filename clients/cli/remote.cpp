#include "clients/cli/remote.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fmt/core.h>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "protocol/client.h"
#include "solver/common/atomic_file.h"

namespace bedtwin::cli {

using nlohmann::json;
using protocol::Client;
using protocol::RpcError;

namespace {

struct Common {
  std::string server, token;
  bool as_json = false;
};

std::string env_or(const char* name, const std::string& def) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : def;
}

void add_common(CLI::App* c, Common& o) {
  c->add_option("--server", o.server, "Server HOST:PORT (default: $BEDTWIN_SERVER or 127.0.0.1:7878)");
  c->add_option("--token", o.token, "Bearer token (default: $BEDTWIN_TOKEN)");
  c->add_flag("--json", o.as_json, "Print JSON for scripts");
}

std::unique_ptr<Client> connect(const Common& o, json* hello = nullptr) {
  auto c = std::make_unique<Client>(protocol::parse_endpoint(o.server.empty() ? env_or("BEDTWIN_SERVER", "127.0.0.1:7878") : o.server));
  const json h = c->hello("bedtwin-cli", o.token.empty() ? env_or("BEDTWIN_TOKEN", "") : o.token);
  if (hello) *hello = h;
  return c;
}

// A bench-log file; a missing one is a usage error naming it.
std::string read_log_file(const std::string& path) {
  try {
    return read_file(path);
  } catch (const std::runtime_error&) {
    throw std::invalid_argument("cannot read '" + path + "' (a bench log is a folder with log.json and data.csv)");
  }
}

void print_measurement(const json& m) {
  fmt::print("measurement {}  {}\n", m["measurement_id"].get<std::int64_t>(), m["name"].get<std::string>());
  fmt::print("  recorded   {}\n", m["recorded_at"].get<std::string>());
  fmt::print("  samples    {} over {:.6g} s ({} missing cells)\n", m["samples"].get<std::int64_t>(),
             m["duration_s"].get<double>(), m["missing_samples"].get<std::int64_t>());
  for (const json& c : m["channels"])
    fmt::print("  {:<10} {:<22} {:<6} (logged in {}){}\n", c["name"].get<std::string>(), c["quantity"].get<std::string>(),
               c["unit"].get<std::string>(), c["logged_unit"].get<std::string>(),
               c.contains("sleeper") ? fmt::format(", sleeper {}", c["sleeper"].get<int>()) : std::string());
}

std::string fmt_duration(double s) {
  if (!(s >= 0)) return "--";
  if (s < 60) return fmt::format("{:.0f} s", s);
  if (s < 3600) return fmt::format("{:.0f} min {:02.0f} s", std::floor(s / 60), std::fmod(s, 60));
  return fmt::format("{:.0f} h {:02.0f} min", std::floor(s / 3600), std::fmod(s / 60, 60));
}

void print_job(const json& j) {
  fmt::print("job {}  {}  ({})\n", j["job_id"].get<std::int64_t>(), j["name"].get<std::string>(), j["type"].get<std::string>());
  fmt::print("  state      {}\n", j["state"].get<std::string>());
  fmt::print("  progress   {:.1f} %  step {} of {}, simulated {:.6g} s\n", j["percent"].get<double>(),
             j["step"].get<std::int64_t>(), j["total_steps"].get<std::int64_t>(), j["sim_time"].get<double>());
  if (j.contains("eta_s") && j["eta_s"].is_number()) fmt::print("  ETA        {}\n", fmt_duration(j["eta_s"].get<double>()));
  fmt::print("  submitted  {} by {}\n", j["created_at"].get<std::string>(), j["submitted_by"].get<std::string>());
  if (j["finished_at"].is_string()) fmt::print("  finished   {}\n", j["finished_at"].get<std::string>());
  fmt::print("  attempts   {}\n", j["attempts"].get<int>());
  if (!j["error"].get<std::string>().empty()) fmt::print("  note       {}\n", j["error"].get<std::string>());
}

int state_exit(const std::string& state) {
  if (state == "succeeded") return kOk;
  if (state == "cancelled") return kJobCancelled;
  return kJobFailed;
}

void progress_bar(const json& p, bool tty) {
  const double pct = p.value("percent", 0.0);
  const int width = 30, fill = static_cast<int>(pct / 100.0 * width + 0.5);
  std::string bar(static_cast<std::size_t>(std::clamp(fill, 0, width)), '#');
  bar.resize(width, ' ');
  const double eta = p.contains("eta_s") && p["eta_s"].is_number() ? p["eta_s"].get<double>() : -1;
  const std::string line = fmt::format("[{}] {:5.1f} %  step {}/{}  t = {:.4g} s  {:.3g} steps/s  ETA {}", bar, pct,
                                       p.value("step", 0LL), p.value("total", 0LL), p.value("sim_time", 0.0),
                                       p.value("steps_per_s", 0.0), fmt_duration(eta));
  if (tty)
    std::cerr << "\r" << line << "\033[K" << std::flush;
  else
    std::cerr << line << "\n";
}

// shown: warnings already printed (at submission); the results do not repeat them.
int watch(Client& c, std::int64_t id, bool as_json, const std::vector<std::string>& shown = {}) {
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  json sub = c.call("job.subscribe", {{"job_id", id}, {"interval_s", tty ? 0.2 : 2.0}});
  std::string state = sub["job"]["state"].get<std::string>();
  auto last_poll = std::chrono::steady_clock::now();
  while (state == "queued" || state == "running") {
    auto n = c.next_notification(std::chrono::seconds(1));
    if (n) {
      const json& p = (*n)["params"];
      if (p.value("job_id", 0LL) != id) continue;
      if ((*n)["method"] == "job.progress" && !as_json) progress_bar(p, tty);
      if ((*n)["method"] == "job.state") state = p["state"].get<std::string>();
    }
    // A safety net: the state also arrives by polling (a dropped notification cannot hang us).
    if (std::chrono::steady_clock::now() - last_poll > std::chrono::seconds(5)) {
      state = c.call("job.get", {{"job_id", id}})["state"].get<std::string>();
      last_poll = std::chrono::steady_clock::now();
    }
  }
  if (tty && !as_json) std::cerr << "\n";
  const json j = c.call("job.get", {{"job_id", id}});
  if (as_json) {
    json out = j;
    if (state == "succeeded") out["summary"] = c.call("run.results", {{"job_id", id}, {"series", json::array()}})["summary"];
    std::cout << out.dump(2) << "\n";
  } else {
    print_job(j);
    if (state == "succeeded") {
      const json r = c.call("run.results", {{"job_id", id}, {"series", json::array()}});
      fmt::print("  results    {}/results.h5 ({} series)\n", r["run_dir"].get<std::string>(), r["available"].size());
      for (const auto& [k, v] : r["summary"].items())
        if (v.is_number() || v.is_string()) fmt::print("    {:<22} {}\n", k, v.dump());
      if (r["summary"].contains("warnings") && r["summary"]["warnings"].is_array())
        for (const auto& w : r["summary"]["warnings"]) {
          const std::string text = w.is_string() ? w.get<std::string>() : w.dump();
          if (std::find(shown.begin(), shown.end(), text) == shown.end())
            fmt::print("    warning                {}\n", text);
        }
    }
  }
  return state_exit(state);
}

json read_program(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("cannot open program file '" + path + "'");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument("program file '" + path + "' is not JSON: " + e.what());
  }
}

void print_table(const json& jobs) {
  fmt::print("{:>6}  {:<11} {:>7}  {:<28} {}\n", "JOB", "STATE", "DONE", "NAME", "SUBMITTED");
  for (const json& j : jobs)
    fmt::print("{:>6}  {:<11} {:>6.1f}%  {:<28} {}\n", j["job_id"].get<std::int64_t>(), j["state"].get<std::string>(),
               j["percent"].get<double>(), j["name"].get<std::string>().substr(0, 28), j["created_at"].get<std::string>());
}

}  // namespace

std::function<int()> add_remote_commands(CLI::App& app) {
  struct State {
    Common common;
    std::string program_file, key, name, state_filter;
    bool watch = false;
    std::int64_t id = 0;
    int limit = 50;
    std::int64_t after = 0;
    std::vector<std::string> series;
    std::optional<double> from, to;
    int max_points = 2000;
    bool csv = false;
    std::string log_dir;
    bool by_path = false;
  };
  auto st = std::make_shared<State>();

  auto* submit = app.add_subcommand("submit", "Submit a program to the server");
  submit->add_option("program", st->program_file, "Program file (JSON, docs/programs.md)")->required();
  submit->add_option("--key", st->key, "Idempotency key: resubmitting with it returns the same job");
  submit->add_option("--name", st->name, "Job name (default: the program's)");
  submit->add_flag("--watch", st->watch, "Show progress until the job ends; exit status follows its outcome");
  add_common(submit, st->common);

  auto* jobs = app.add_subcommand("jobs", "List jobs");
  jobs->add_option("--state", st->state_filter, "Only jobs in this state");
  jobs->add_option("--limit", st->limit, "At most this many")->check(CLI::Range(1, 500));
  jobs->add_option("--after", st->after, "Jobs after this id (paging)");
  add_common(jobs, st->common);

  auto* status = app.add_subcommand("status", "Show one job");
  status->add_option("id", st->id, "Job id")->required();
  add_common(status, st->common);

  auto* cancel = app.add_subcommand("cancel", "Cancel a queued or running job");
  cancel->add_option("id", st->id, "Job id")->required();
  add_common(cancel, st->common);

  auto* results = app.add_subcommand("results", "Results of a finished job");
  results->add_option("id", st->id, "Job id")->required();
  results->add_option("--series", st->series, "Series to print (repeatable; see the list without it)");
  results->add_option("--from", st->from, "Start time (s)");
  results->add_option("--to", st->to, "End time (s)");
  results->add_option("--max-points", st->max_points, "Decimate to at most this many points")->check(CLI::Range(2, 1000000));
  results->add_flag("--csv", st->csv, "Series as CSV (time and one column per series)");
  add_common(results, st->common);

  auto* import = app.add_subcommand("import", "Import a bench log folder (log.json + data.csv) into the server");
  import->add_option("logdir", st->log_dir, "Bench-log folder (../shared/bench-log-format.md)")->required();
  import->add_flag("--by-path", st->by_path, "Send the folder's path (the server reads it below its --import-root)");
  add_common(import, st->common);

  auto* measurements = app.add_subcommand("measurements", "List imported bench logs");
  measurements->add_option("--limit", st->limit, "At most this many")->check(CLI::Range(1, 500));
  measurements->add_option("--after", st->after, "Measurements after this id (paging)");
  add_common(measurements, st->common);

  return [=]() -> int {
    try {
      if (*submit) {
        json params{{"program", read_program(st->program_file)}};
        if (!st->key.empty()) params["idempotency_key"] = st->key;
        if (!st->name.empty()) params["name"] = st->name;
        auto c = connect(st->common);
        const json j = c->call("job.submit", params);
        const std::int64_t id = j["job_id"].get<std::int64_t>();
        std::vector<std::string> shown;
        if (!st->common.as_json && j.contains("warnings") && j["warnings"].is_array())
          for (const auto& w : j["warnings"])
            if (w.is_string()) {
              fmt::print(stderr, "bedtwin: warning: {}\n", w.get<std::string>());
              shown.push_back(w.get<std::string>());
            }
        if (!st->watch) {
          if (st->common.as_json)
            std::cout << j.dump(2) << "\n";
          else
            fmt::print("job {} {} ({}){}\n", id, j["state"].get<std::string>(), j["name"].get<std::string>(),
                       j["existing"].get<bool>() ? ", existing job for this key" : "");
          return kOk;
        }
        if (!st->common.as_json) fmt::print(stderr, "job {} submitted; watching (Ctrl-C stops watching, not the job)\n", id);
        return watch(*c, id, st->common.as_json, shown);
      }
      if (*jobs) {
        auto c = connect(st->common);
        json p{{"limit", st->limit}, {"after", st->after}};
        if (!st->state_filter.empty()) p["state"] = st->state_filter;
        const json r = c->call("job.list", p);
        if (st->common.as_json)
          std::cout << r.dump(2) << "\n";
        else {
          print_table(r["jobs"]);
          if (r["next_after"].is_number()) fmt::print("(more: --after {})\n", r["next_after"].get<std::int64_t>());
        }
        return kOk;
      }
      if (*status || *cancel) {
        auto c = connect(st->common);
        const json j = c->call(*status ? "job.get" : "job.cancel", {{"job_id", st->id}});
        if (st->common.as_json)
          std::cout << j.dump(2) << "\n";
        else
          print_job(j);
        return kOk;
      }
      if (*import) {
        json hello;
        auto c = connect(st->common, &hello);
        json p;
        if (st->by_path) {
          p["path"] = std::filesystem::absolute(st->log_dir).string();
        } else {
          p["log_json"] = read_log_file((std::filesystem::path(st->log_dir) / "log.json").string());
          p["data_csv"] = read_log_file((std::filesystem::path(st->log_dir) / "data.csv").string());
          const std::size_t limit = hello["limits"]["max_message_bytes"].get<std::size_t>();
          const std::size_t size = p["log_json"].get<std::string>().size() + p["data_csv"].get<std::string>().size();
          if (size + 4096 > limit)
            throw std::invalid_argument(fmt::format("the log is {} bytes, more than the server takes in one message ({}); "
                                                    "use --by-path with a server started with --import-root", size, limit));
        }
        const json m = c->call("measurement.import", p);
        if (st->common.as_json)
          std::cout << m.dump(2) << "\n";
        else {
          print_measurement(m);
          if (m["existing"].get<bool>()) fmt::print("  (already imported: the same files)\n");
        }
        return kOk;
      }
      if (*measurements) {
        auto c = connect(st->common);
        const json r = c->call("measurement.list", {{"limit", st->limit}, {"after", st->after}});
        if (st->common.as_json) {
          std::cout << r.dump(2) << "\n";
        } else {
          fmt::print("{:>5}  {:<36} {:>9} {:>10}  {}\n", "ID", "NAME", "SAMPLES", "SECONDS", "CHANNELS");
          for (const json& m : r["measurements"]) {
            std::string ch;
            for (const json& c2 : m["channels"]) ch += (ch.empty() ? "" : " ") + c2["name"].get<std::string>();
            fmt::print("{:>5}  {:<36} {:>9} {:>10.4g}  {}\n", m["measurement_id"].get<std::int64_t>(),
                       m["name"].get<std::string>().substr(0, 36), m["samples"].get<std::int64_t>(),
                       m["duration_s"].get<double>(), ch);
          }
        }
        return kOk;
      }
      if (*results) {
        auto c = connect(st->common);
        json p{{"job_id", st->id}, {"max_points", st->max_points}, {"series", st->series}};
        if (st->from) p["from"] = *st->from;
        if (st->to) p["to"] = *st->to;
        const json r = c->call("run.results", p);
        if (st->common.as_json) {
          std::cout << r.dump(2) << "\n";
        } else if (st->csv) {
          if (st->series.empty()) throw std::invalid_argument("--csv needs at least one --series NAME");
          // One block per series: decimation keeps different points for each.
          for (const std::string& n : st->series) {
            const json& s = r["series"][n];
            fmt::print("time_s,{}_{}\n", n, s["unit"].get<std::string>());
            for (std::size_t k = 0; k < s["time"].size(); ++k)
              fmt::print("{:.17g},{:.17g}\n", s["time"][k].get<double>(), s["values"][k].get<double>());
          }
        } else {
          fmt::print("job {} results in {}\n", st->id, r["run_dir"].get<std::string>());
          for (const auto& [k, v] : r["summary"].items())
            if (v.is_number() || v.is_string()) fmt::print("  {:<22} {}\n", k, v.dump());
          fmt::print("series:\n");
          for (const json& a : r["available"])
            fmt::print("  {:<26} {:<4} {} samples\n", a["name"].get<std::string>(), a["unit"].get<std::string>(),
                       a["length"].get<std::size_t>());
          for (const std::string& n : st->series) {
            const json& s = r["series"][n];
            fmt::print("\n{} [{}] ({} of {} samples)\n", n, s["unit"].get<std::string>(), s["time"].size(), s["length"].get<std::size_t>());
            for (std::size_t k = 0; k < s["time"].size(); ++k)
              fmt::print("  {:>14.6g} s  {:>16.8g}\n", s["time"][k].get<double>(), s["values"][k].get<double>());
          }
        }
        return kOk;
      }
    } catch (const RpcError& e) {
      const json d = e.data();
      std::cerr << "bedtwin: server refused: " << e.what();
      if (!d["field"].get<std::string>().empty()) std::cerr << " [field " << d["field"].get<std::string>() << "]";
      std::cerr << " (code " << e.code() << ")\n";
      const int c = e.code();
      return c == protocol::code::kInvalidProgram || c == protocol::code::kInvalidLog || c == protocol::code::kInvalidParams
                 ? kUsage
                 : kRejected;
    } catch (const protocol::TransportError& e) {
      std::cerr << "bedtwin: " << e.what() << "\n";
      return kUnreachable;
    } catch (const std::invalid_argument& e) {
      std::cerr << "bedtwin: " << e.what() << "\n";
      return kUsage;
    }
    return -1;
  };
}

}  // namespace bedtwin::cli
