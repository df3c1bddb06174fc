#include "protocol/client.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace bedtwin::protocol {

Endpoint parse_endpoint(const std::string& text) {
  Endpoint ep;
  const auto colon = text.rfind(':');
  std::string port = colon == std::string::npos ? text : text.substr(colon + 1);
  if (colon != std::string::npos && colon > 0) ep.host = text.substr(0, colon);
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5 ||
      std::stoi(port) > 65535 || std::stoi(port) == 0)
    throw std::invalid_argument("server address '" + text + "' is not HOST:PORT");
  ep.port = port;
  return ep;
}

Client::Client(const Endpoint& ep) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (const int rc = ::getaddrinfo(ep.host.c_str(), ep.port.c_str(), &hints, &res); rc != 0)
    throw TransportError("cannot resolve '" + ep.host + "': " + gai_strerror(rc));
  std::string last = "no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) {
      fd_ = fd;
      break;
    }
    last = std::strerror(errno);
    ::close(fd);
  }
  ::freeaddrinfo(res);
  if (fd_ < 0)
    throw TransportError("cannot connect to the server at " + ep.host + ":" + ep.port + " (" + last +
                         "); is bedtwin-server running?");
}

Client::~Client() {
  if (fd_ >= 0) ::close(fd_);
}

void Client::send_line(const std::string& line) {
  std::string out = line + "\n";
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t w = ::send(fd_, out.data() + done, out.size() - done, MSG_NOSIGNAL);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw TransportError(std::string("connection lost while sending: ") + std::strerror(errno));
    }
    done += static_cast<std::size_t>(w);
  }
}

std::optional<std::string> Client::read_line(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
      std::string line = buf_.substr(0, nl);
      buf_.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      return line;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    pollfd p{fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 1000000)));
    if (rc < 0 && errno == EINTR) continue;
    if (rc < 0) throw TransportError(std::string("poll failed: ") + std::strerror(errno));
    if (rc == 0) continue;
    char tmp[65536];
    const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw TransportError("the server closed the connection");
    buf_.append(tmp, static_cast<std::size_t>(n));
  }
}

json Client::hello(const std::string& client_name, const std::string& token) {
  json p{{"client", client_name}, {"protocol", kProtocolName}, {"version", kProtocolVersion}};
  if (!token.empty()) p["token"] = token;
  return call("server.hello", p);
}

json Client::call(const std::string& method, const json& params) {
  const std::int64_t id = next_id_++;
  send_line(json{{"jsonrpc", "2.0"}, {"method", method}, {"params", params}, {"id", id}}.dump());
  for (;;) {
    auto line = read_line(std::chrono::minutes(10));
    if (!line) throw TransportError("no answer to '" + method + "' within 10 minutes");
    json msg;
    try {
      msg = json::parse(*line);
    } catch (const json::parse_error&) {
      throw TransportError("the server sent a line that is not JSON");
    }
    if (msg.is_object() && msg.contains("method") && !msg.contains("id")) {
      notifications_.push_back(std::move(msg));
      continue;
    }
    if (!msg.is_object() || !msg.contains("id")) throw TransportError("the server sent an unexpected message");
    if (msg.contains("error")) {
      const json& e = msg["error"];
      const json d = e.value("data", json::object());
      auto s = [&](const char* k) { return d.is_object() && d.contains(k) && d[k].is_string() ? d[k].get<std::string>() : std::string(); };
      // Errors about a message that could not be read carry a null id.
      if (!msg["id"].is_null() && msg["id"] != id) continue;
      throw RpcError(e.value("code", 0), s("reason"), e.value("message", std::string("error")), s("field"), s("detail"));
    }
    if (msg["id"] != id) continue;
    return msg.value("result", json());
  }
}

std::optional<json> Client::next_notification(std::chrono::milliseconds timeout) {
  if (!notifications_.empty()) {
    json n = std::move(notifications_.front());
    notifications_.pop_front();
    return n;
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    auto line = read_line(left);
    if (!line) return std::nullopt;
    try {
      json msg = json::parse(*line);
      if (msg.is_object() && msg.contains("method")) return msg;
    } catch (const json::parse_error&) {
      throw TransportError("the server sent a line that is not JSON");
    }
  }
}

}  // namespace bedtwin::protocol
