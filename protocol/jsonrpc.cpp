#include "protocol/jsonrpc.h"

#include <chrono>

namespace bedtwin::protocol {

namespace {

struct TooDeep {};

json error_object(int code, const std::string& message, const json& data) {
  json e{{"code", code}, {"message", message}};
  if (!data.is_null()) e["data"] = data;
  return e;
}

json error_response(const json& id, int code, const std::string& message, const json& data = nullptr) {
  return json{{"jsonrpc", "2.0"}, {"error", error_object(code, message, data)}, {"id", id}};
}

// Text from files or the system may not be valid UTF-8; never let that fail a response.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

json reason(const std::string& r, const std::string& field = {}, const std::string& detail = {}) {
  return json{{"reason", r}, {"field", field}, {"detail", detail}};
}

std::string type_name(const json& v) { return v.type_name(); }

}  // namespace

json RpcError::data() const { return reason(reason_, field_, detail_); }

const char* scope_name(Scope s) {
  switch (s) {
    case Scope::kNone: return "none";
    case Scope::kRead: return "read";
    case Scope::kSubmit: return "submit";
    case Scope::kAdmin: return "admin";
  }
  return "none";
}

std::optional<Scope> scope_from_name(std::string_view s) {
  if (s == "read") return Scope::kRead;
  if (s == "submit") return Scope::kSubmit;
  if (s == "admin") return Scope::kAdmin;
  return std::nullopt;
}

const json& require(const json& params, const char* key) {
  if (!params.is_object() || !params.contains(key))
    throw RpcError(code::kInvalidParams, "missing_param", std::string("missing parameter '") + key + "'", key);
  return params.at(key);
}

namespace {
[[noreturn]] void wrong_type(const char* key, const char* want, const json& got) {
  throw RpcError(code::kInvalidParams, "wrong_type",
                 std::string("parameter '") + key + "' must be " + want + ", not " + type_name(got), key);
}
}  // namespace

std::string get_string(const json& params, const char* key, std::optional<std::string> def) {
  if (def && (!params.is_object() || !params.contains(key))) return *def;
  const json& v = require(params, key);
  if (!v.is_string()) wrong_type(key, "a string", v);
  return v.get<std::string>();
}

std::int64_t get_int(const json& params, const char* key, std::optional<std::int64_t> def,
                     std::int64_t lo, std::int64_t hi) {
  if (def && (!params.is_object() || !params.contains(key))) return *def;
  const json& v = require(params, key);
  if (!v.is_number_integer()) wrong_type(key, "an integer", v);
  const std::int64_t x = v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)
                             ? INT64_MAX
                             : v.get<std::int64_t>();
  if (x < lo || x > hi)
    throw RpcError(code::kInvalidParams, "out_of_range",
                   std::string("parameter '") + key + "' must be in [" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "], not " + std::to_string(x),
                   key);
  return x;
}

double get_number(const json& params, const char* key, std::optional<double> def) {
  if (def && (!params.is_object() || !params.contains(key))) return *def;
  const json& v = require(params, key);
  if (!v.is_number()) wrong_type(key, "a number", v);
  return v.get<double>();
}

bool get_bool(const json& params, const char* key, std::optional<bool> def) {
  if (def && (!params.is_object() || !params.contains(key))) return *def;
  const json& v = require(params, key);
  if (!v.is_boolean()) wrong_type(key, "true or false", v);
  return v.get<bool>();
}

void allow_only(const json& params, std::initializer_list<const char*> allowed) {
  if (!params.is_object()) return;
  for (const auto& [k, v] : params.items()) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || k == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw RpcError(code::kInvalidParams, "unknown_param", "unknown parameter '" + k + "'", k,
                     "accepted: " + list);
    }
  }
}

std::string Dispatcher::error_line(int code, const std::string& message, const json& data) {
  return dump(error_response(nullptr, code, message, data));
}

std::string notification_line(const std::string& method, const json& params) {
  return dump(json{{"jsonrpc", "2.0"}, {"method", method}, {"params", params}});
}

std::optional<json> Dispatcher::handle_one(const json& req, CallContext& ctx,
                                           const std::function<void(const CallRecord&)>& log) {
  const auto t0 = std::chrono::steady_clock::now();
  CallRecord rec;
  auto done = [&](std::optional<int> err) {
    rec.error_code = err;
    rec.duration_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (log) log(rec);
  };
  if (!req.is_object()) {
    done(code::kInvalidRequest);
    return error_response(nullptr, code::kInvalidRequest, "a request must be a JSON object",
                          reason("not_an_object", "", "got " + type_name(req)));
  }
  // The id, when it is valid, is echoed even on errors in other members.
  const bool has_id = req.contains("id");
  json id = nullptr;
  bool id_ok = true;
  if (has_id) {
    const json& v = req.at("id");
    id_ok = v.is_string() || v.is_number_integer() || v.is_null();
    if (id_ok) id = v;
  }
  // A malformed request is answered even without an id (with a null id); a well-formed
  // notification gets no response, errors included.
  bool well_formed = false;
  auto fail = [&](int c, const std::string& msg, const json& data) -> std::optional<json> {
    done(c);
    if (!has_id && well_formed) return std::nullopt;
    return error_response(id, c, msg, data);
  };
  if (!id_ok) return fail(code::kInvalidRequest, "'id' must be a string, an integer or null", reason("bad_id", "id"));
  for (const auto& [k, v] : req.items())
    if (k != "jsonrpc" && k != "method" && k != "params" && k != "id")
      return fail(code::kInvalidRequest, "unknown member '" + k + "' in the request", reason("unknown_member", k));
  if (!req.contains("jsonrpc") || req.at("jsonrpc") != "2.0")
    return fail(code::kInvalidRequest, "'jsonrpc' must be \"2.0\"", reason("bad_version", "jsonrpc"));
  if (!req.contains("method") || !req.at("method").is_string())
    return fail(code::kInvalidRequest, "'method' must be a string", reason("bad_method", "method"));
  rec.method = req.at("method").get<std::string>();
  json params = json::object();
  if (req.contains("params")) {
    params = req.at("params");
    if (!params.is_object() && !params.is_array())
      return fail(code::kInvalidRequest, "'params' must be an object", reason("bad_params", "params"));
  }
  well_formed = true;
  if (params.is_array())
    return fail(code::kInvalidParams, "parameters are named: 'params' must be an object",
                reason("positional_params", "params"));
  const auto it = methods_.find(rec.method);
  if (it == methods_.end())
    return fail(code::kMethodNotFound, "unknown method '" + rec.method + "'", reason("unknown_method", "method"));
  const Method& m = it->second;
  if (!m.before_hello && !ctx.hello_done)
    return fail(code::kHelloRequired, "call server.hello first", reason("hello_required", "method"));
  if (m.scope != Scope::kNone && static_cast<int>(ctx.granted) < static_cast<int>(m.scope))
    return fail(ctx.granted == Scope::kNone ? code::kUnauthorized : code::kForbidden,
                std::string("'") + rec.method + "' needs the '" + scope_name(m.scope) + "' scope",
                reason(ctx.granted == Scope::kNone ? "unauthorized" : "forbidden", "method",
                       std::string("granted: ") + scope_name(ctx.granted)));
  try {
    json result = m.handler(params, ctx);
    done(std::nullopt);
    if (!has_id) return std::nullopt;
    return json{{"jsonrpc", "2.0"}, {"result", std::move(result)}, {"id", id}};
  } catch (const RpcError& e) {
    return fail(e.code(), e.what(), e.data());
  } catch (const json::exception& e) {
    return fail(code::kInvalidParams, std::string("bad parameters: ") + e.what(), reason("bad_params", "params"));
  } catch (const std::exception& e) {
    return fail(code::kInternalError, std::string("internal error: ") + e.what(), reason("internal"));
  }
}

std::optional<std::string> Dispatcher::handle_line(std::string_view line, CallContext& ctx,
                                                   const std::function<void(const CallRecord&)>& log) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.find_first_not_of(" \t") == std::string_view::npos) return std::nullopt;  // blank line
  if (line.size() > limits_.max_message_bytes)
    return error_line(code::kTooLarge, "message larger than " + std::to_string(limits_.max_message_bytes) + " bytes",
                      reason("message_too_large", "", std::to_string(line.size()) + " bytes"));
  json msg;
  const int max_depth = limits_.max_depth;
  try {
    msg = json::parse(line.begin(), line.end(), [max_depth](int depth, json::parse_event_t ev, json&) {
      if ((ev == json::parse_event_t::object_start || ev == json::parse_event_t::array_start) && depth >= max_depth)
        throw TooDeep{};
      return true;
    });
  } catch (const TooDeep&) {
    if (log) log({"", code::kTooLarge, 0.0});
    return error_line(code::kTooLarge, "JSON nested deeper than " + std::to_string(max_depth) + " levels",
                      reason("too_deep"));
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number literal beyond double ("1e999"): both are lines
    // we cannot read.
    if (log) log({"", code::kParseError, 0.0});
    return error_line(code::kParseError, std::string("parse error: ") + e.what(), reason("parse_error", "", e.what()));
  }
  if (!msg.is_array()) {
    auto r = handle_one(msg, ctx, log);
    if (!r) return std::nullopt;
    return dump(*r);
  }
  if (msg.empty()) return error_line(code::kInvalidRequest, "empty batch", reason("empty_batch"));
  if (msg.size() > limits_.max_batch)
    return error_line(code::kTooLarge,
                      "batch of " + std::to_string(msg.size()) + " requests; the limit is " + std::to_string(limits_.max_batch),
                      reason("batch_too_large"));
  json out = json::array();
  for (const json& req : msg)
    if (auto r = handle_one(req, ctx, log)) out.push_back(std::move(*r));
  if (out.empty()) return std::nullopt;
  return dump(out);
}

}  // namespace bedtwin::protocol
