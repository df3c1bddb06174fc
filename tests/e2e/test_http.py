"""The HTTP side: /healthz, /metrics (Prometheus text format, checked with Prometheus' promtool), the JSON API the Grafana Infinity data source reads, auth, and bad requests."""

import http.client
import json
import re
import shutil
import subprocess
import unittest
import urllib.request

from harness import BIN, Server, load_program

METRIC_LINE = re.compile(r'^[a-zA-Z_:][a-zA-Z0-9_:]*(\{([a-zA-Z_][a-zA-Z0-9_]*="([^"\\]|\\.)*",?)*\})? -?[0-9.eE+-]+$|'
                         r'^[a-zA-Z_:][a-zA-Z0-9_:]*(\{.*\})? (\+Inf|NaN)$')


def get(port, path, token=None, method="GET"):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    c.request(method, path, headers=headers)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, r.getheader("Content-Type"), body


def metric(text, name, **labels):
    want = ",".join(f'{k}="{v}"' for k, v in labels.items())
    for line in text.splitlines():
        if line.startswith(f"{name}{{{want}}} ") or (not labels and line.startswith(name + " ")):
            return float(line.rsplit(" ", 1)[1])
    return None


class HttpTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.srv = Server().start()
        with cls.srv.client() as c:
            cls.job = c.submit(load_program("tiny.json"))["job_id"]
            c.wait(cls.job, timeout=300)
            cls.rpc_series = c.results(cls.job, series="dissipated", max_points=8)["series"]["dissipated"]

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def test_healthz(self):
        status, ctype, body = get(self.srv.http_port, "/healthz")
        self.assertEqual(status, 200)
        self.assertEqual(json.loads(body)["status"], "ok")

    def test_metrics_are_prometheus_text(self):
        status, ctype, body = get(self.srv.http_port, "/metrics")
        self.assertEqual(status, 200)
        self.assertTrue(ctype.startswith("text/plain; version=0.0.4"))
        text = body.decode()
        for line in text.splitlines():
            if line.startswith("#"):
                self.assertRegex(line, r"^# (HELP|TYPE) [a-zA-Z_:][a-zA-Z0-9_:]* .+$")
            else:
                self.assertRegex(line, METRIC_LINE)
        self.assertEqual(metric(text, "bedtwin_jobs", state="succeeded"), 1)
        self.assertEqual(metric(text, "bedtwin_queue_length"), 0)
        self.assertGreaterEqual(metric(text, "bedtwin_rpc_requests_total", method="job.submit", outcome="ok"), 1)
        self.assertEqual(metric(text, "bedtwin_rpc_request_duration_seconds_count", method="job.submit"),
                         metric(text, "bedtwin_rpc_request_duration_seconds_bucket", method="job.submit", le="+Inf"))
        promtool = shutil.which("promtool")  # Prometheus' own checker (Debian package prometheus)
        self.assertIsNotNone(promtool, "promtool missing: ./bedtwin.sh setup installs prometheus")
        if promtool:
            r = subprocess.run([promtool, "check", "metrics"], input=body, capture_output=True, timeout=60)
            self.assertEqual(r.returncode, 0, r.stdout.decode() + r.stderr.decode())
            print("\npromtool check metrics: ok")

    def test_jobs_api(self):
        status, ctype, body = get(self.srv.http_port, "/api/v1/jobs")
        self.assertEqual(status, 200)
        self.assertEqual(ctype, "application/json")
        jobs = json.loads(body)
        self.assertIsInstance(jobs, list)
        self.assertEqual(jobs[0]["job_id"], self.job)
        self.assertEqual(jobs[0]["state"], "succeeded")
        status, _, body = get(self.srv.http_port, f"/api/v1/jobs/{self.job}")
        self.assertEqual(json.loads(body)["total_steps"], 6000)
        self.assertEqual(get(self.srv.http_port, "/api/v1/jobs?state=failed")[2], b"[]")
        self.assertEqual(get(self.srv.http_port, "/api/v1/jobs/999")[0], 404)
        self.assertEqual(get(self.srv.http_port, "/api/v1/jobs/abc")[0], 404)

    def test_series_for_grafana(self):
        port = self.srv.http_port
        status, _, body = get(port, f"/api/v1/runs/{self.job}/series")
        names = [s["name"] for s in json.loads(body)]
        self.assertIn("dissipated", names)
        status, _, body = get(port, f"/api/v1/runs/{self.job}/series/dissipated?max_points=8")
        self.assertEqual(status, 200)
        doc = json.loads(body)
        self.assertEqual(doc["unit"], "J")
        self.assertEqual([r["time"] for r in doc["rows"]], self.rpc_series["time"])
        self.assertEqual([r["value"] for r in doc["rows"]], self.rpc_series["values"])
        status, _, body = get(port, f"/api/v1/runs/{self.job}/series/dissipated?from=0.02&to=0.04")
        self.assertTrue(all(0.02 <= r["time"] <= 0.04 for r in json.loads(body)["rows"]))
        self.assertEqual(get(port, f"/api/v1/runs/{self.job}/series/dissipated?from=soon")[0], 400)
        self.assertEqual(get(port, f"/api/v1/runs/{self.job}/series/dissipated?max_points=1")[0], 400)
        self.assertEqual(get(port, f"/api/v1/runs/{self.job}/series/nope")[0], 404)
        self.assertEqual(get(port, f"/api/v1/runs/{self.job}/series/..%2Fsnapshot%2Fradius")[0], 404)
        self.assertEqual(get(port, "/api/v1/runs/77/series")[0], 404)

    def test_bad_requests(self):
        port = self.srv.http_port
        self.assertEqual(get(port, "/nothing/here")[0], 404)
        self.assertEqual(get(port, "/api/v1/jobs", method="POST")[0], 405)
        self.assertEqual(get(port, "/api/v1/jobs", method="DELETE")[0], 405)
        status, _, body = get(port, "/healthz", method="HEAD")
        self.assertEqual((status, body), (200, b""))
        import socket
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        s.sendall(b"THIS IS NOT HTTP\r\n\r\n")
        self.assertIn(b"400", s.recv(1000))
        s.close()
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 40000 + b"\r\n\r\n")
        self.assertIn(b"400", s.recv(1000))
        s.close()
        self.assertEqual(get(port, "/healthz")[0], 200)  # still serving


class HttpAuthTest(unittest.TestCase):
    def test_tokens_apply_to_http(self):
        srv = Server()
        tok = subprocess.run([str(BIN / "bedtwin-server"), "token", "create", "--scope", "read", "--data", str(srv.data)],
                             capture_output=True, text=True, check=True).stdout.strip()
        srv.start()
        try:
            self.assertEqual(get(srv.http_port, "/healthz")[0], 200)  # liveness needs no token
            self.assertEqual(get(srv.http_port, "/metrics")[0], 401)
            self.assertEqual(get(srv.http_port, "/api/v1/jobs", token="btw_wrong")[0], 401)
            self.assertEqual(get(srv.http_port, "/api/v1/jobs", token=tok)[0], 200)
            self.assertEqual(get(srv.http_port, "/metrics", token=tok)[0], 200)
        finally:
            srv.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
