"""The dashboard page in headless Chromium: it loads, lists the real runs with their states,
and draws the selected run's series; a screenshot is written for people to look at."""

import os
import re
import shutil
import subprocess
import unittest
from pathlib import Path

import json

from harness import SOURCE, Server, load_program

OUT = Path(os.environ.get("BEDTWIN_TEST_OUT", "/tmp")) / "dashboard"


def chromium(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    assert exe, "chromium missing: ./bedtwin.sh setup installs it"
    return subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--window-size=1400,900", "--virtual-time-budget=6000", *args],
                          capture_output=True, text=True, timeout=120)


class DashboardTest(unittest.TestCase):
    def test_page_lists_runs_and_plots(self):
        srv = Server().start()
        try:
            with srv.client() as c:
                done = c.submit(load_program("tiny.json"))["job_id"]
                c.wait(done, timeout=300)
                running = c.submit(load_program("resume.json"))["job_id"]
                c.call("job.subscribe", job_id=running, interval_s=0.05)
                while True:  # wait until it really runs
                    n = c.notification(60)
                    self.assertIsNotNone(n)
                    if n["method"] == "job.progress":
                        break
                url = f"http://127.0.0.1:{srv.http_port}/?job={done}"
                r = chromium("--dump-dom", url)
                self.assertEqual(r.returncode, 0, r.stderr[-2000:])
                dom = r.stdout
                states = dict(re.findall(r'data-job="(\d+)" data-state="([a-z]+)"', dom))
                self.assertEqual(states.get(str(done)), "succeeded", dom[:3000])
                self.assertIn(states.get(str(running)), ("running", "succeeded"))
                points = [int(p) for p in re.findall(r'<svg class="plot"[^>]*data-points="(\d+)"', dom)]
                self.assertGreaterEqual(len(points), 2, "no plots drawn")
                self.assertTrue(all(p > 10 for p in points), points)
                self.assertIn('class="series"', dom)
                self.assertIn("kinetic translational", dom)
                OUT.mkdir(parents=True, exist_ok=True)
                shot = OUT / "dashboard.png"
                if shot.exists():
                    shot.unlink()
                r = chromium(f"--screenshot={shot}", url)
                self.assertEqual(r.returncode, 0, r.stderr[-2000:])
                data = shot.read_bytes()
                self.assertEqual(data[:8], b"\x89PNG\r\n\x1a\n")
                self.assertGreater(len(data), 20000)
                print(f"\ndashboard screenshot: {shot} ({len(data)} bytes)")
                c.cancel(running)
        finally:
            srv.stop()


class DashboardOverlayTest(unittest.TestCase):
    def test_bench_log_overlays_the_sleeper_series(self):
        srv = Server().start()
        try:
            with srv.client() as c:
                prog = json.loads((SOURCE / "examples" / "programs" / "sleeper-on-spheres.json").read_text())
                prog["scene"]["coupling"]["steps"] = 800  # 8 ms, the span of the small bench log
                prog["scene"]["output"] = {"every": 100, "vtu": False}
                job = c.submit(prog)["job_id"]
                self.assertEqual(c.wait(job, timeout=600)["state"], "succeeded")
                log = SOURCE / "tests" / "data" / "bench-logs" / "minimal"
                m = c.call("measurement.import", log_json=(log / "log.json").read_text(), data_csv=(log / "data.csv").read_text())
            url = f"http://127.0.0.1:{srv.http_port}/?job={job}&measurement={m['measurement_id']}"
            r = chromium("--dump-dom", url)
            self.assertEqual(r.returncode, 0, r.stderr[-2000:])
            channels = re.findall(r'<path class="bench" data-channel="([a-z0-9_]+)"', r.stdout)
            self.assertIn("set_s4", channels, r.stdout[:3000])  # settlement of the middle sleeper
            self.assertIn("acc_s4", channels)
            OUT.mkdir(parents=True, exist_ok=True)
            shot = OUT / "dashboard-overlay.png"
            r = chromium(f"--screenshot={shot}", url)
            self.assertEqual(r.returncode, 0)
            self.assertGreater(shot.stat().st_size, 20000)
            print(f"\ndashboard with bench overlay: {shot}")
        finally:
            srv.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
