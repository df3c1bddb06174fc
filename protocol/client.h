#pragma once
// A blocking client for the line protocol (used by the `bedtwin` CLI and the tests).
#include <chrono>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "protocol/jsonrpc.h"

namespace bedtwin::protocol {

// The server could not be reached, or the connection broke.
class TransportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Endpoint {
  std::string host = "127.0.0.1";
  std::string port = "7878";
};
// "HOST:PORT", ":PORT" or "PORT"; throws std::invalid_argument naming the text.
Endpoint parse_endpoint(const std::string& text);

class Client {
 public:
  explicit Client(const Endpoint& ep);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // server.hello with an optional bearer token; returns the server's answer.
  json hello(const std::string& client_name, const std::string& token = {});
  // One call; an error response is thrown as RpcError (code, reason, field, detail preserved).
  json call(const std::string& method, const json& params = json::object());
  // The next notification, waiting at most `timeout`; nothing when none came.
  std::optional<json> next_notification(std::chrono::milliseconds timeout);

 private:
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  void send_line(const std::string& line);
  int fd_ = -1;
  std::string buf_;
  std::int64_t next_id_ = 1;
  std::deque<json> notifications_;
};

}  // namespace bedtwin::protocol
