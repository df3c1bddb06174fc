#include "server/http.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <optional>
#include <spdlog/spdlog.h>

namespace bedtwin::server {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using asio::ip::tcp;

std::string url_decode(const std::string& s, bool plus_is_space) {
  std::string o;
  for (std::size_t k = 0; k < s.size(); ++k) {
    const char c = s[k];
    if (c == '+' && plus_is_space) {
      o += ' ';
    } else if (c == '%' && k + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[k + 1])) &&
               std::isxdigit(static_cast<unsigned char>(s[k + 2]))) {
      o += static_cast<char>(std::stoi(s.substr(k + 1, 2), nullptr, 16));
      k += 2;
    } else {
      o += c;
    }
  }
  return o;
}

namespace {

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket s, const HttpHandler& h, double timeout)
      : stream_(std::move(s)), handler_(h), timeout_(timeout) {}

  void start() { read(); }

 private:
  void read() {
    parser_.emplace();
    parser_->body_limit(64 * 1024);
    parser_->header_limit(16 * 1024);
    stream_.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(timeout_)));
    http::async_read(stream_, buf_, *parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec == http::error::end_of_stream || ec == beast::error::timeout || ec == asio::error::operation_aborted) {
        self->close();
        return;
      }
      if (ec) {  // a request we cannot parse: answer 400 and close
        self->respond_error(400, "bad request: " + ec.message());
        return;
      }
      self->handle(self->parser_->release());
    });
  }

  void handle(http::request<http::string_body> req) {
    HttpRequest r;
    r.method = std::string(req.method_string());
    const std::string target(req.target());
    const auto q = target.find('?');
    r.path = url_decode(target.substr(0, q), false);
    if (q != std::string::npos) {
      std::string qs = target.substr(q + 1);
      std::size_t pos = 0;
      while (pos <= qs.size()) {
        const auto amp = std::min(qs.find('&', pos), qs.size());
        const std::string kv = qs.substr(pos, amp - pos);
        if (!kv.empty()) {
          const auto eq = kv.find('=');
          r.query[url_decode(kv.substr(0, eq), true)] = eq == std::string::npos ? "" : url_decode(kv.substr(eq + 1), true);
        }
        pos = amp + 1;
      }
    }
    r.authorization = std::string(req[http::field::authorization]);
    beast::error_code ec;
    const auto ep = stream_.socket().remote_endpoint(ec);
    r.peer = ec ? "?" : ep.address().to_string();
    r.loopback = !ec && ep.address().is_loopback();
    HttpResponse out;
    if (req.method() != http::verb::get && req.method() != http::verb::head) {
      out = {405, "application/json", R"({"error":"only GET and HEAD are served"})", "other"};
    } else {
      try {
        out = handler_(r);
      } catch (const std::exception& e) {
        out = {500, "application/json", std::string(R"({"error":"internal error"})"), "other"};
        spdlog::error("http {}: {}", r.path, e.what());
      }
    }
    auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(out.status), req.version());
    res->set(http::field::server, "bedtwin-server");
    res->set(http::field::content_type, out.content_type);
    res->set(http::field::cache_control, "no-store");
    if (out.status == 401) res->set(http::field::www_authenticate, "Bearer");
    res->keep_alive(req.keep_alive());
    res->body() = req.method() == http::verb::head ? std::string() : std::move(out.body);
    res->prepare_payload();
    write(res);
  }

  void respond_error(int status, const std::string& msg) {
    auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(status), 11);
    res->set(http::field::content_type, "text/plain");
    res->keep_alive(false);
    res->body() = msg + "\n";
    res->prepare_payload();
    write(res);
  }

  void write(std::shared_ptr<http::response<http::string_body>> res) {
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || res->need_eof()) {
        self->close();
        return;
      }
      self->read();
    });
  }

  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.close();
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buf_{16 * 1024};
  std::optional<http::request_parser<http::string_body>> parser_;
  const HttpHandler& handler_;
  double timeout_;
};

}  // namespace

HttpServer::HttpServer(asio::io_context& io, const tcp::endpoint& ep, HttpHandler h, double idle_timeout_s)
    : acceptor_(io), handler_(std::move(h)), idle_timeout_s_(idle_timeout_s) {
  acceptor_.open(ep.protocol());
  acceptor_.set_option(tcp::acceptor::reuse_address(true));
  acceptor_.bind(ep);
  acceptor_.listen();
  accept();
}

unsigned short HttpServer::port() const { return acceptor_.local_endpoint().port(); }

void HttpServer::stop() {
  beast::error_code ec;
  acceptor_.close(ec);
}

void HttpServer::accept() {
  acceptor_.async_accept([this](beast::error_code ec, tcp::socket s) {
    if (ec) {
      if (ec != asio::error::operation_aborted) accept();
      return;
    }
    std::make_shared<HttpSession>(std::move(s), handler_, idle_timeout_s_)->start();
    accept();
  });
}

}  // namespace bedtwin::server
