"""A corpus of malformed and hostile input: each gets the right error (or a disconnect), and the
server keeps serving everyone else."""

import json
import socket
import time
import unittest

from harness import Server, load_program

GOOD = {"jsonrpc": "2.0", "method": "job.get", "params": {"job_id": 1}, "id": 7}


class Raw:
    """A bare socket speaking lines."""

    def __init__(self, port: int, hello: bool = True):
        self.s = socket.create_connection(("127.0.0.1", port), timeout=10)
        self.buf = b""
        if hello:
            r = self.ask(json.dumps({"jsonrpc": "2.0", "method": "server.hello", "params": {}, "id": 0}).encode())
            assert "result" in r, r

    def send(self, data: bytes):
        self.s.sendall(data)

    def line(self, timeout: float = 10) -> bytes | None:
        self.s.settimeout(timeout)
        while b"\n" not in self.buf:
            try:
                chunk = self.s.recv(65536)
            except socket.timeout:
                return None
            if not chunk:
                return b""  # closed
            self.buf += chunk
        line, _, self.buf = self.buf.partition(b"\n")
        return line

    def ask(self, data: bytes):
        self.send(data + b"\n")
        line = self.line()
        assert line, f"no answer to {data[:80]!r}"
        return json.loads(line)

    def close(self):
        self.s.close()


def corpus():
    """(name, raw line, expected error code or None for 'answered with a result')."""
    cases = []
    text = json.dumps(GOOD, separators=(",", ":"))
    for k in range(1, len(text)):  # every truncation of a valid request
        cases.append((f"truncated at {k}", text[:k].encode(), -32700))
    for bad in [b"{", b"}", b"[", b"nul", b'"abc', b"{'a': 1}", b"{\"a\":}", b"\x00\x01", b"\xff\xfe{}",
                b"{\"jsonrpc\":\"2.0\",\"method\":\"job.get\",\"id\":1,}", b"NaN", b"[1,2", b"{\"a\" 1}",
                b"5555e2555.0000", b"1e999", b"{\"jsonrpc\":\"2.0\",\"method\":\"job.get\",\"params\":{\"job_id\":1e400},\"id\":1}"]:
        cases.append((f"not JSON {bad[:12]!r}", bad, -32700))
    req = lambda **kw: json.dumps({**GOOD, **kw}).encode()
    cases += [
        ("a number", b"42", -32600),
        ("a string", b'"hello"', -32600),
        ("null", b"null", -32600),
        ("version 1.0", req(jsonrpc="1.0"), -32600),
        ("version missing", json.dumps({"method": "job.get", "id": 1}).encode(), -32600),
        ("id object", req(id={"a": 1}), -32600),
        ("id array", req(id=[1]), -32600),
        ("id float", req(id=1.5), -32600),
        ("id bool", req(id=True), -32600),
        ("method number", req(method=5), -32600),
        ("method missing", json.dumps({"jsonrpc": "2.0", "id": 1}).encode(), -32600),
        ("unknown member", req(extra=1), -32600),
        ("params string", req(params="x"), -32600),
        ("params number", req(params=3), -32600),
        ("params positional", req(params=[1]), -32602),
        ("unknown method", req(method="job.explode"), -32601),
        ("rpc-internal method name", req(method="rpc.discover"), -32601),
        ("empty method", req(method=""), -32601),
        ("empty batch", b"[]", -32600),
        ("batch too large", json.dumps([GOOD] * 65).encode(), 1013),
        ("deep nesting", (b"[" * 40) + (b"]" * 40), 1013),
        ("deep params", req(params={"a": json.loads("[" * 40 + "]" * 40)}), 1013),
        ("job_id string", req(params={"job_id": "1"}), -32602),
        ("job_id zero", req(params={"job_id": 0}), -32602),
        ("job_id negative", req(params={"job_id": -5}), -32602),
        ("job_id float", req(params={"job_id": 1.5}), -32602),
        ("job_id huge", req(params={"job_id": 2 ** 70}), -32602),
        ("job_id null", req(params={"job_id": None}), -32602),
        ("job_id missing", req(params={}), -32602),
        ("unknown param", req(params={"job_id": 1, "verbose": True}), -32602),
        ("no such job", req(params={"job_id": 123456}), 1004),
        ("list bad limit", req(method="job.list", params={"limit": 0}), -32602),
        ("list limit too big", req(method="job.list", params={"limit": 100000}), -32602),
        ("list bad state", req(method="job.list", params={"state": "done"}), -32602),
        ("list after negative", req(method="job.list", params={"after": -1}), -32602),
        ("results of no job", req(method="run.results", params={"job_id": 99}), 1004),
        ("results bad max_points", req(method="run.results", params={"job_id": 1, "max_points": 1}), -32602),
        ("results series number", req(method="run.results", params={"job_id": 1, "series": 5}), None),
        ("subscribe bad interval", req(method="job.subscribe", params={"interval_s": 0}), -32602),
        ("subscribe no job", req(method="job.subscribe", params={"job_id": 77}), 1004),
        ("cancel no job", req(method="job.cancel", params={"job_id": 77}), 1004),
        ("health with params", req(method="server.health", params={"x": 1}), -32602),
        ("hello newer version", req(method="server.hello", params={"version": 99}), -32602),
        ("hello other protocol", req(method="server.hello", params={"protocol": "http"}), -32602),
        ("hello bad token", req(method="server.hello", params={"token": "nope"}), 1401),
        ("hello token number", req(method="server.hello", params={"token": 5}), -32602),
    ]
    tiny = load_program("tiny.json")
    bad_programs = [
        ("program missing", {}, -32602),
        ("program string", {"program": "run it"}, 1001),
        ("program array", {"program": []}, 1001),
        ("program no type", {"program": {"scene": tiny["scene"]}}, 1001),
        ("program unknown type", {"program": {"type": "fem", "scene": tiny["scene"]}}, 1001),
        ("program unknown key", {"program": {**tiny, "stages": []}}, 1001),
        ("program no scene", {"program": {"type": "dem"}}, 1001),
        ("program scene list", {"program": {"type": "dem", "scene": []}}, 1001),
        ("program name number", {"program": {**tiny, "name": 3}}, 1001),
        ("program long name", {"program": {**tiny, "name": "x" * 500}}, 1001),
    ]
    for key, value in [("dt", -1e-5), ("dt", 0), ("dt", 1.0), ("dt", "fast"), ("steps", -3), ("gravity", [0, 0]),
                       ("materials", []), ("materials", "granite"), ("pairs", 3), ("templates", [{"name": "x"}]),
                       ("generators", [{"type": "random_box"}]), ("walls", [{"type": "sphere"}]),
                       ("periodic", {"x": [1, 0]}), ("colour", "red"), ("seed", "abc")]:
        scene = json.loads(json.dumps(tiny["scene"]))
        scene[key] = value
        bad_programs.append((f"scene {key}={value!r}"[:60], {"program": {"type": "dem", "scene": scene}}, 1001))
    for name, params, code in bad_programs:
        cases.append((name, json.dumps({"jsonrpc": "2.0", "method": "program.validate", "params": params, "id": 1}).encode(), code))
        cases.append(("submit " + name, json.dumps({"jsonrpc": "2.0", "method": "job.submit", "params": params, "id": 1}).encode(), code))
    return cases


class MalformedTest(unittest.TestCase):
    def setUp(self):
        self.srv = Server(None, "--idle-timeout", "1", "--max-connections", "16", "--max-message", "65536").start()

    def tearDown(self):
        self.srv.stop()

    def assert_alive(self):
        with self.srv.client() as c:
            self.assertEqual(c.health()["status"], "ok")
        self.assertIsNone(self.srv.proc.poll())

    def test_corpus(self):
        cases = corpus()
        self.assertGreaterEqual(len(cases), 100)
        conn = Raw(self.srv.port)
        for name, line, code in cases:
            with self.subTest(name):
                r = conn.ask(line)
                if code is None:
                    self.assertTrue("result" in r or "error" in r)
                    continue
                self.assertIn("error", r, f"{name}: {r}")
                self.assertEqual(r["error"]["code"], code, f"{name}: {r['error']}")
                self.assertIsInstance(r["error"]["message"], str)
                if code > 0:
                    self.assertIn("reason", r["error"]["data"])
        conn.close()
        print(f"\nmalformed corpus: {len(cases)} cases answered with the expected error")
        self.assert_alive()

    def test_before_hello(self):
        conn = Raw(self.srv.port, hello=False)
        r = conn.ask(json.dumps(GOOD).encode())
        self.assertEqual(r["error"]["code"], 1428)
        conn.close()

    def test_notifications_get_no_answer(self):
        conn = Raw(self.srv.port)
        conn.send(json.dumps({"jsonrpc": "2.0", "method": "server.health"}).encode() + b"\n")
        conn.send(json.dumps({"jsonrpc": "2.0", "method": "no.such"}).encode() + b"\n")
        r = conn.ask(json.dumps({**GOOD, "id": "after"}).encode())
        self.assertEqual(r["id"], "after")  # the two notifications produced nothing
        batch = conn.ask(json.dumps([{"jsonrpc": "2.0", "method": "server.health", "id": 1},
                                     {"jsonrpc": "2.0", "method": "server.health"}, 5]).encode())
        self.assertEqual(len(batch), 2)
        self.assertEqual(batch[0]["id"], 1)
        self.assertEqual(batch[1]["error"]["code"], -32600)
        # \r\n and blank lines are accepted.
        conn.send(b"\r\n\n")
        conn.send(json.dumps({**GOOD, "id": "crlf"}).encode() + b"\r\n")
        self.assertEqual(json.loads(conn.line())["id"], "crlf")
        conn.close()

    def test_oversize_line_errors_then_closes(self):
        conn = Raw(self.srv.port)
        conn.send(b'{"jsonrpc":"2.0","method":"server.health","params":{"pad":"' + b"x" * 70000 + b'"},"id":1}\n')
        r = json.loads(conn.line())
        self.assertEqual(r["error"]["code"], 1013)
        self.assertEqual(conn.line(), b"")  # then closed
        self.assert_alive()

    def test_half_open_and_idle_connections_are_closed(self):
        half = Raw(self.srv.port)
        half.send(b'{"jsonrpc":"2.0","method":')  # never finished
        silent = Raw(self.srv.port, hello=False)
        self.assert_alive()  # others are served meanwhile
        self.assertEqual(half.line(timeout=5), b"")  # closed after the 1 s idle timeout
        self.assertEqual(silent.line(timeout=5), b"")
        self.assert_alive()

    def test_connection_limit(self):
        conns = [socket.create_connection(("127.0.0.1", self.srv.port)) for _ in range(16)]
        time.sleep(0.2)
        extra = Raw(self.srv.port, hello=False)
        r = json.loads(extra.line())
        self.assertEqual(r["error"]["code"], 1503)
        self.assertEqual(extra.line(), b"")
        for c in conns:
            c.close()
        time.sleep(0.2)
        self.assert_alive()

    def test_client_that_never_reads(self):
        hog = Raw(self.srv.port)
        line = json.dumps({"jsonrpc": "2.0", "method": "server.hello", "params": {}, "id": 1}).encode() + b"\n"
        hog.s.settimeout(2)
        sent, blocked = 0, False
        try:
            for _ in range(400000):  # pipelines without reading: the server must stop reading it
                hog.s.sendall(line)
                sent += 1
        except socket.timeout:
            blocked = "blocked"  # the server stopped reading it
        except (ConnectionResetError, BrokenPipeError):
            blocked = "dropped"  # ... and closed it after the idle timeout
        self.assertTrue(blocked, f"the server read {sent} requests from a client that reads nothing")
        self.assert_alive()  # everyone else is served meanwhile
        rss_kib = int(next(l for l in open(f"/proc/{self.srv.proc.pid}/status") if l.startswith("VmRSS")).split()[1])
        self.assertLess(rss_kib, 200 * 1024, "the server buffered the hog's answers in memory")
        print(f"\nnever-reading client: {blocked} after {sent} pipelined requests; server RSS {rss_kib // 1024} MiB")
        hog.close()


if __name__ == "__main__":
    unittest.main(verbosity=2)
