#pragma once
// A small read-only HTTP/1.1 server (Boost.Beast) on the server's event loop: keep-alive,
// bounded request size and time, GET and HEAD only. Routing lives with the caller.
#include <utility>  // before Asio: Boost 1.74 uses std::exchange without including it
#include <boost/asio.hpp>
#include <functional>
#include <map>
#include <memory>
#include <string>

namespace bedtwin::server {

struct HttpRequest {
  std::string method, path;                    // path without the query
  std::map<std::string, std::string> query;    // decoded
  std::string authorization;                   // the Authorization header
  std::string peer;                            // remote address
  bool loopback = false;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::string route = "other";  // for metrics
};

using HttpHandler = std::function<HttpResponse(const HttpRequest&)>;

class HttpServer {
 public:
  HttpServer(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& ep, HttpHandler h,
             double idle_timeout_s);
  unsigned short port() const;
  void stop();

 private:
  void accept();
  boost::asio::ip::tcp::acceptor acceptor_;
  HttpHandler handler_;
  double idle_timeout_s_;
};

// Percent-decoding of a URL component ('+' as space in queries).
std::string url_decode(const std::string& s, bool plus_is_space);

}  // namespace bedtwin::server
