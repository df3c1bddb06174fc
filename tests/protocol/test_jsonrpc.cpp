// The JSON-RPC codec and dispatcher alone (no transport): responses per the specification.
#include <gtest/gtest.h>

#include "protocol/jsonrpc.h"

namespace bedtwin::protocol {
namespace {

class DispatcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    d.add("server.hello", Method{Scope::kNone, [](const json&, CallContext& c) {
      c.hello_done = true;
      c.granted = Scope::kRead;
      return json{{"ok", true}};
    }, true});
    d.add("echo", Method{Scope::kRead, [](const json& p, CallContext&) { return p; }});
    d.add("sum", Method{Scope::kRead, [](const json& p, CallContext&) {
      allow_only(p, {"a", "b"});
      return json(get_int(p, "a") + get_int(p, "b", 0));
    }});
    d.add("admin.only", Method{Scope::kAdmin, [](const json&, CallContext&) { return json(1); }});
    d.add("boom", Method{Scope::kRead, [](const json&, CallContext&) -> json { throw std::runtime_error("kaput"); }});
  }
  json call(const std::string& line) {
    auto r = d.handle_line(line, ctx);
    return r ? json::parse(*r) : json();
  }
  void hello() { call(R"({"jsonrpc":"2.0","method":"server.hello","id":0})"); }
  Dispatcher d{Limits{1000, 8, 4}};
  CallContext ctx;
};

TEST_F(DispatcherTest, SpecExamples) {
  hello();
  // Named parameters and echoing of string and integer ids.
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"sum","params":{"a":19,"b":23},"id":"x"})"),
            json::parse(R"({"jsonrpc":"2.0","result":42,"id":"x"})"));
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"sum","params":{"a":1},"id":3})")["result"], 1);
  // Notification: no response at all.
  EXPECT_FALSE(d.handle_line(R"({"jsonrpc":"2.0","method":"sum","params":{"a":1}})", ctx).has_value());
  // Parse error carries a null id.
  const json pe = call(R"({"jsonrpc":"2.0","method":"foobar,"params":"bar","baz])");
  EXPECT_EQ(pe["error"]["code"], -32700);
  EXPECT_TRUE(pe["id"].is_null());
  // Unknown method.
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"foobar","id":"1"})")["error"]["code"], -32601);
  // Batch with an invalid member and a notification.
  const json b = call(R"([{"jsonrpc":"2.0","method":"sum","params":{"a":1,"b":2},"id":"1"},
                          {"jsonrpc":"2.0","method":"sum","params":{"a":7}}, 1,
                          {"foo":"boo"}])");
  ASSERT_EQ(b.size(), 3u);
  EXPECT_EQ(b[0]["result"], 3);
  EXPECT_EQ(b[1]["error"]["code"], -32600);
  EXPECT_EQ(b[2]["error"]["code"], -32600);
  EXPECT_TRUE(b[2]["id"].is_null());
  // A malformed request without an id is still answered; a well-formed notification never is.
  EXPECT_EQ(call(R"({"jsonrpc":"1.0","method":"sum"})")["error"]["code"], -32600);
  EXPECT_FALSE(d.handle_line(R"({"jsonrpc":"2.0","method":"nope"})", ctx).has_value());
  // A batch of notifications only: no response.
  EXPECT_FALSE(d.handle_line(R"([{"jsonrpc":"2.0","method":"sum","params":{"a":1}}])", ctx).has_value());
  EXPECT_EQ(call("[]")["error"]["code"], -32600);
}

TEST_F(DispatcherTest, ErrorsNameTheField) {
  hello();
  const json e = call(R"({"jsonrpc":"2.0","method":"sum","params":{"a":"1"},"id":1})");
  EXPECT_EQ(e["error"]["code"], -32602);
  EXPECT_EQ(e["error"]["data"]["field"], "a");
  EXPECT_EQ(e["error"]["data"]["reason"], "wrong_type");
  const json u = call(R"({"jsonrpc":"2.0","method":"sum","params":{"a":1,"c":2},"id":1})");
  EXPECT_EQ(u["error"]["data"]["field"], "c");
  EXPECT_EQ(u["error"]["data"]["reason"], "unknown_param");
  // A handler's unexpected failure is an internal error, not a crash.
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"boom","id":1})")["error"]["code"], -32603);
}

TEST_F(DispatcherTest, HelloAndScopes) {
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"echo","id":1})")["error"]["code"], code::kHelloRequired);
  hello();
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"echo","id":1})")["result"], json::object());
  const json f = call(R"({"jsonrpc":"2.0","method":"admin.only","id":1})");
  EXPECT_EQ(f["error"]["code"], code::kForbidden);
  EXPECT_EQ(f["error"]["data"]["reason"], "forbidden");
}

TEST_F(DispatcherTest, Limits) {
  hello();
  EXPECT_EQ(call(std::string(1001, ' ') + "{}")["error"]["code"], code::kTooLarge);
  EXPECT_EQ(call("[[[[[[[[[[1]]]]]]]]]]")["error"]["code"], code::kTooLarge);
  EXPECT_EQ(call("[[[[[[[1]]]]]]]")[0]["error"]["code"], -32600);  // depth 7 < 8: read, then invalid
  const std::string one = R"({"jsonrpc":"2.0","method":"echo","id":1})";
  EXPECT_EQ(call("[" + one + "," + one + "," + one + "," + one + "]").size(), 4u);
  EXPECT_EQ(call("[" + one + "," + one + "," + one + "," + one + "," + one + "]")["error"]["code"], code::kTooLarge);
  // \r\n line ends and blank lines.
  EXPECT_EQ(call(one + "\r")["id"], 1);
  EXPECT_FALSE(d.handle_line("   ", ctx).has_value());
}

TEST_F(DispatcherTest, NumbersBeyondDoubleAreParseErrors) {
  // Found by the fuzzer: nlohmann reports these as out_of_range, not parse_error.
  hello();
  EXPECT_EQ(call("5555e2555.0000")["error"]["code"], -32700);
  EXPECT_EQ(call(R"({"jsonrpc":"2.0","method":"sum","params":{"a":1e400},"id":1})")["error"]["code"], -32700);
}

TEST_F(DispatcherTest, InvalidUtf8NeverBreaksTheAnswer) {
  hello();
  const std::string bad = "{\"jsonrpc\":\"2.0\",\"method\":\"echo\",\"params\":{\"s\":\"\xff\"},\"id\":1}";
  const auto r = d.handle_line(bad, ctx);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(json::parse(*r)["error"]["code"], -32700);
}

}  // namespace
}  // namespace bedtwin::protocol
