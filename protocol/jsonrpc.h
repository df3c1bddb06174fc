#pragma once
// JSON-RPC 2.0 over newline-delimited UTF-8 messages (docs/protocol.md).
//
// The codec and the dispatcher are independent of the transport: a transport hands a complete
// line to `Dispatcher::handle_line` and writes back what it returns (nothing for notifications).
// Every failure becomes an error object; nothing here throws to the transport.
#include <cstddef>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace bedtwin::protocol {

using nlohmann::json;

inline constexpr const char* kProtocolName = "bedtwin-rpc";
inline constexpr int kProtocolVersion = 1;

// Error codes. The first five are the specification's; ours are positive so they stay
// outside the ranges the specification reserves (-32768..-32000).
namespace code {
inline constexpr int kParseError = -32700;
inline constexpr int kInvalidRequest = -32600;
inline constexpr int kMethodNotFound = -32601;
inline constexpr int kInvalidParams = -32602;
inline constexpr int kInternalError = -32603;
inline constexpr int kInvalidProgram = 1001;   // the program fails validation
inline constexpr int kInvalidLog = 1002;       // a bench log is malformed (file, line, key named)
inline constexpr int kNotFound = 1004;         // no such job / run / series
inline constexpr int kConflict = 1009;         // idempotency key reused with another program
inline constexpr int kBadState = 1010;         // e.g. results of a job that has not succeeded
inline constexpr int kTooLarge = 1013;         // message, batch or nesting beyond the limits
inline constexpr int kRateLimited = 1029;      // submits per token per minute exceeded
inline constexpr int kUnauthorized = 1401;     // missing or unknown token
inline constexpr int kForbidden = 1403;        // token lacks the scope
inline constexpr int kHelloRequired = 1428;    // server.hello must come first
inline constexpr int kOverloaded = 1503;       // too many connections or requests in flight
inline constexpr int kStorage = 1500;          // the store failed (nothing was changed)
}  // namespace code

// An error to report to the caller: code, message and data {reason, field, detail}.
class RpcError : public std::runtime_error {
 public:
  RpcError(int code, std::string reason, std::string message, std::string field = {},
           std::string detail = {})
      : std::runtime_error(message), code_(code), reason_(std::move(reason)),
        field_(std::move(field)), detail_(std::move(detail)) {}
  int code() const { return code_; }
  json data() const;

 private:
  int code_;
  std::string reason_, field_, detail_;
};

// Helpers for handlers: fetch a typed parameter or raise kInvalidParams naming it.
const json& require(const json& params, const char* key);
std::string get_string(const json& params, const char* key, std::optional<std::string> def = {});
std::int64_t get_int(const json& params, const char* key, std::optional<std::int64_t> def = {},
                     std::int64_t lo = INT64_MIN, std::int64_t hi = INT64_MAX);
double get_number(const json& params, const char* key, std::optional<double> def = {});
bool get_bool(const json& params, const char* key, std::optional<bool> def = {});
// Rejects keys other than `allowed` (a typo must not pass silently).
void allow_only(const json& params, std::initializer_list<const char*> allowed);

struct Limits {
  std::size_t max_message_bytes = 1 << 20;  // one line, without the newline
  int max_depth = 32;                        // nesting of arrays/objects
  std::size_t max_batch = 64;                // requests in one batch
};

enum class Scope { kNone, kRead, kSubmit, kAdmin };
const char* scope_name(Scope s);
std::optional<Scope> scope_from_name(std::string_view s);

// Per-connection state the dispatcher and handlers see.
struct CallContext {
  bool hello_done = false;
  Scope granted = Scope::kNone;  // set by server.hello (token scopes)
  std::string identity;          // who is calling, for logs and rate limits
  std::string peer;              // remote address
  void* session = nullptr;       // transport's session, for subscriptions
};

struct Method {
  Scope scope = Scope::kRead;
  std::function<json(const json& params, CallContext& ctx)> handler;
  bool before_hello = false;  // may be called before server.hello (only server.hello itself)
};

struct CallRecord {  // one line of the request log
  std::string method;
  std::optional<int> error_code;
  double duration_s = 0.0;
};

class Dispatcher {
 public:
  explicit Dispatcher(Limits limits = {}) : limits_(limits) {}
  void add(const std::string& name, Method m) { methods_[name] = std::move(m); }
  const Limits& limits() const { return limits_; }
  bool has(std::string_view name) const { return methods_.find(name) != methods_.end(); }
  std::vector<std::string> names() const {
    std::vector<std::string> v;
    for (const auto& [k, m] : methods_) v.push_back(k);
    return v;
  }

  // Handles one line (a request, a notification or a batch). Returns the response line, or
  // nothing when no response is due (notifications only). `log` receives one record per call.
  std::optional<std::string> handle_line(std::string_view line, CallContext& ctx,
                                         const std::function<void(const CallRecord&)>& log = {});

  // A response for a message that could not be read at all (e.g. a line over the size limit).
  static std::string error_line(int code, const std::string& message, const json& data = nullptr);

 private:
  std::optional<json> handle_one(const json& req, CallContext& ctx,
                                 const std::function<void(const CallRecord&)>& log);
  Limits limits_;
  std::map<std::string, Method, std::less<>> methods_;
};

// Builds a notification line.
std::string notification_line(const std::string& method, const json& params);

}  // namespace bedtwin::protocol
