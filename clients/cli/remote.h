#pragma once
// The CLI's client commands: they talk to a bedtwin-server.
#include <CLI/CLI.hpp>
#include <string>

namespace bedtwin::cli {

// Exit codes of the client commands (docs/cli.md).
inline constexpr int kOk = 0;
inline constexpr int kJobFailed = 1;      // the job failed (submit --watch)
inline constexpr int kUsage = 2;          // bad arguments or an invalid program
inline constexpr int kRejected = 3;       // the server refused the request (error printed)
inline constexpr int kJobCancelled = 4;   // the job was cancelled (submit --watch)
inline constexpr int kUnreachable = 5;    // no server at the address

// Adds submit, jobs, status, cancel, results; returns a function that runs the chosen one
// (or -1 when none of them was chosen).
std::function<int()> add_remote_commands(CLI::App& app);

}  // namespace bedtwin::cli
