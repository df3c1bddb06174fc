"""Comparison and diagnosis through the service: a synthetic bench log with a hidden compliant
subgrade is imported, diagnose.run and compare.run run as jobs with progress, the result names
the cause and its gain, the report and the overlay series come back; bad requests are refused
naming the field."""

import json
import re
import subprocess
import tempfile
import unittest
import urllib.error
import urllib.request
from pathlib import Path

from harness import BIN, RpcError, Server
from test_dashboard import OUT, chromium


class DiagnosisServiceTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = Path(tempfile.mkdtemp(prefix="bedtwin-diag-"))
        cls.log = cls.tmp / "log"
        subprocess.run([str(BIN / "bedtwin"), "synth-bench", "--effect", "subgrade=stiffness:120,damping:60", "--seed", "5",
                        "--cycles", "20", "--out", str(cls.log)], check=True, capture_output=True)
        cls.srv = Server(None).start()

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def test_diagnose_and_compare_jobs(self):
        with self.srv.client() as c:
            m = c.import_log(str(self.log))
            job = c.diagnose(m["measurement_id"])
            self.assertEqual(job["type"], "diagnosis")
            seen = []
            done = c.wait(job["job_id"], on_progress=seen.append, timeout=600)
            self.assertEqual(done["state"], "succeeded", done)
            self.assertTrue(seen, "no progress notification")
            r = c.results(job["job_id"], series=["set_s4_measured", "set_s4_base", "set_s4_extended"], max_points=400)
            s = r["summary"]
            self.assertEqual(s["verdict"], "cause")
            self.assertEqual(s["causes"][0]["name"], "subgrade")
            k = s["causes"][0]["parameters"]["stiffness_MN/m"]
            self.assertLess(abs(k - 120) / 120, 0.25)
            self.assertGreaterEqual(s["gain"]["reduction"], 0.3)
            self.assertTrue((self.srv.data / "runs" / str(job["job_id"]) / s["report"]).is_file())
            # The extended model is closer to the measurement than the base model.
            meas = r["series"]["set_s4_measured"]["values"]
            base = r["series"]["set_s4_base"]["values"]
            ext = r["series"]["set_s4_extended"]["values"]
            err = lambda a: sum((x - y) ** 2 for x, y in zip(a, meas))
            self.assertLess(err(ext), 0.5 * err(base))

            self.check_http_and_dashboard(job["job_id"])

            cj = c.compare(m["measurement_id"])
            self.assertEqual(c.wait(cj["job_id"], timeout=300)["state"], "succeeded")
            cs = c.results(cj["job_id"])["summary"]
            self.assertEqual(cs["aligned_on"], "F4")
            self.assertIn("set_s4", cs["channels"])

    def check_http_and_dashboard(self, job_id: int):
        base = f"http://127.0.0.1:{self.srv.http_port}/api/v1/runs/{job_id}"
        summary = json.load(urllib.request.urlopen(base + "/summary"))
        self.assertEqual(summary["verdict"], "cause")
        png = urllib.request.urlopen(base + "/report/plots/set_s4.png").read()
        self.assertEqual(png[:8], b"\x89PNG\r\n\x1a\n")
        md = urllib.request.urlopen(base + "/report/report.md").read().decode()
        self.assertIn("subgrade", md)
        for bad in ("/report/..%2Fsummary.json", "/report/../results.h5", "/report/plots/x.sh"):
            with self.assertRaises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(base + bad)
            self.assertIn(e.exception.code, (400, 404))
        # The dashboard shows the verdict, the cause and the three-line overlays.
        url = f"http://127.0.0.1:{self.srv.http_port}/?job={job_id}"
        r = chromium("--dump-dom", url)
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        dom = r.stdout
        self.assertIn('data-verdict="cause"', dom)
        self.assertIn('data-cause="subgrade"', dom)
        if not any(c["at_bound"] for c in summary["causes"]):  # fits inside their ranges are not flagged (the page's own script has the attribute's template)
            self.assertIsNone(re.search(r'data-at-bound="(?!\$)', dom))
        lines = re.findall(r'class="overlay" data-line="([a-z ]+)"', dom)
        self.assertGreaterEqual(lines.count("extended model"), 2, dom[:3000])
        self.assertIn("measured", lines)
        OUT.mkdir(parents=True, exist_ok=True)
        shot = OUT / "diagnosis.png"
        r = chromium(f"--screenshot={shot}", url)
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        print(f"\ndiagnosis dashboard screenshot: {shot}")

    def test_a_fit_at_the_end_of_its_range_is_flagged(self):
        # A gap of 6 mm, the top of the hanging sleeper's range: the fit ends there, and the
        # summary and the dashboard say so instead of showing it as an estimate.
        log = self.tmp / "hang6"
        subprocess.run([str(BIN / "bedtwin"), "synth-bench", "--effect", "hanging_sleeper=gap:6,sleeper:4", "--seed", "5",
                        "--cycles", "20", "--out", str(log)], check=True, capture_output=True)
        with self.srv.client() as c:
            m = c.import_log(str(log))
            job = c.diagnose(m["measurement_id"])
            self.assertEqual(c.wait(job["job_id"], timeout=600)["state"], "succeeded")
            s = c.results(job["job_id"])["summary"]
        self.assertEqual(s["causes"][0]["name"], "hanging_sleeper")
        self.assertEqual(s["causes"][0]["at_bound"], {"gap_mm": "upper"})
        self.assertIn("at the top of its range", s["summary"])
        r = chromium("--dump-dom", f"http://127.0.0.1:{self.srv.http_port}/?job={job['job_id']}")
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        self.assertIn('data-at-bound="gap_mm"', r.stdout)
        self.assertIn("at the top of its range", r.stdout)

    def test_refusals(self):
        with self.srv.client() as c:
            with self.assertRaises(RpcError) as e:
                c.diagnose(999999)
            self.assertEqual(e.exception.data["field"], "program.measurement_id")
            with self.assertRaises(RpcError) as e:  # clients do not name files
                c.submit({"type": "diagnosis", "measurement_id": 1, "log": "/etc"})
            self.assertEqual(e.exception.data["field"], "program.log")
            with self.assertRaises(RpcError) as e:
                c.submit({"type": "bench", "loading": {"stages": [{"type": "cyclic", "oil_pressure_MPa": 40,
                                                                     "frequency_Hz": 2, "cycles": 4}]}})
            self.assertEqual(e.exception.data["field"], "program.loading.stages[0].oil_pressure_MPa")

    def test_bench_program_job(self):
        prog = {"type": "bench", "name": "USP 20 MPa", "configuration": {"usp": True},
                "loading": {"stages": [{"type": "cyclic", "oil_pressure_MPa": 20, "frequency_Hz": 2, "cycles": 10,
                                        "ramp_s": 0.5}]}}
        with self.srv.client() as c:
            job = c.submit(prog)
            self.assertEqual(c.wait(job["job_id"], timeout=300)["state"], "succeeded")
            r = c.results(job["job_id"], series=["F4", "set_s4"], max_points=200)
            # The study's sleeper 4 settles 4.55–5.05 mm after 10 cycles at 20 MPa; the reduced
            # model's densification law is set to that range (docs/diagnosis.md).
            self.assertGreater(r["summary"]["final_set_s4_m"], 4.0e-3)
            self.assertLess(r["summary"]["final_set_s4_m"], 5.5e-3)
            self.assertAlmostEqual(max(r["series"]["F4"]["values"]) / 245.17e3, 1.0, delta=0.03)


if __name__ == "__main__":
    unittest.main(verbosity=2)
