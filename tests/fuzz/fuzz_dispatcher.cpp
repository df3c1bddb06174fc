// libFuzzer target: the line codec and dispatcher must answer any byte sequence with valid
// JSON-RPC (or nothing, for notifications), never crash, hang or leak.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "protocol/jsonrpc.h"

using namespace bedtwin::protocol;

namespace {

Dispatcher make() {
  Dispatcher d(Limits{4096, 16, 8});
  d.add("server.hello", Method{Scope::kNone, [](const json& p, CallContext& c) {
    allow_only(p, {"client", "token"});
    c.hello_done = true;
    c.granted = get_string(p, "token", "") == "admin" ? Scope::kAdmin : Scope::kRead;
    return json{{"ok", true}};
  }, true});
  d.add("job.get", Method{Scope::kRead, [](const json& p, CallContext&) {
    allow_only(p, {"job_id"});
    return json{{"job_id", get_int(p, "job_id", std::nullopt, 1)}};
  }});
  d.add("run.results", Method{Scope::kRead, [](const json& p, CallContext&) {
    allow_only(p, {"job_id", "from", "to", "max_points", "summary", "series"});
    json out{{"from", get_number(p, "from", -1.0)}, {"max_points", get_int(p, "max_points", 10, 2, 1000)},
             {"summary", get_bool(p, "summary", true)}};
    if (p.contains("series")) out["series"] = p["series"];
    return out;
  }});
  d.add("job.submit", Method{Scope::kSubmit, [](const json& p, CallContext&) { return require(p, "program"); }});
  d.add("admin.only", Method{Scope::kAdmin, [](const json&, CallContext&) { return json(1); }});
  return d;
}

void check_reply(const std::string& r) {
  const json j = json::parse(r);  // throws (and the fuzzer reports) if the reply is not JSON
  auto one = [](const json& m) {
    if (!m.is_object() || m.value("jsonrpc", "") != "2.0" || !m.contains("id") ||
        (m.contains("result") == m.contains("error")))
      std::abort();
    if (m.contains("error") && (!m["error"]["code"].is_number_integer() || !m["error"]["message"].is_string())) std::abort();
  };
  if (j.is_array()) {
    if (j.empty()) std::abort();
    for (const json& m : j) one(m);
  } else {
    one(j);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Dispatcher d = make();
  CallContext ctx;
  std::string_view all(reinterpret_cast<const char*>(data), size);
  // Several lines per input: the session state (hello, scopes) carries across them.
  while (!all.empty()) {
    const auto nl = all.find('\n');
    const std::string_view line = all.substr(0, nl);
    if (auto r = d.handle_line(line, ctx)) check_reply(*r);
    if (nl == std::string_view::npos) break;
    all.remove_prefix(nl + 1);
  }
  return 0;
}
