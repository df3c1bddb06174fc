"""Beds through the service: a bed is built as a job (progress by phase), a loading program runs
on it as a second job that names the bed by the job that built it, its probes come back over the
protocol and the run says which bed it used; a coupled run (a flexible sleeper in place of the
rigid one) and the study's cases (a paper job) name the bed the same way; a bed_run that names a folder itself, a job that is not a
bed, or an actuator the bed has no sleeper for is refused naming the field. A server killed
in the middle of a build resumes it from its last resume point on restart, and the bed is the
one an uninterrupted build makes, stone for stone."""

import json
import re
import signal
import subprocess
import tempfile
import time
import unittest
from pathlib import Path

from harness import BIN, SOURCE, RpcError, Server
from test_dashboard import chromium

DATA = SOURCE / "tests" / "data" / "bed"


class BedServiceTest(unittest.TestCase):
    reference_bed: Path | None = None  # the uninterrupted build of bed-program.json

    @classmethod
    def setUpClass(cls):
        cls.srv = Server(None, threads=1).start()

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def test_build_then_run_on_the_bed(self):
        build = json.loads((DATA / "bed-program.json").read_text())
        run = json.loads((DATA / "bed-run-program.json").read_text())
        with self.srv.client() as c:
            job = c.submit(build)
            phases = []
            done = c.wait(job["job_id"], on_progress=phases.append, timeout=600)
            self.assertEqual(done["state"], "succeeded", done)
            self.assertTrue(phases, "no progress while building")
            s = c.results(job["job_id"])["summary"]
            self.assertGreater(s["stones"], 300)
            self.assertEqual(s["preload_cycles"], 1)
            self.assertTrue((self.srv.data / "runs" / str(job["job_id"]) / "bed.ckpt").is_file())
            self.assertFalse((self.srv.data / "runs" / str(job["job_id"]) / "output" / "resume.json").exists())
            BedServiceTest.reference_bed = self.srv.data / "runs" / str(job["job_id"])

            # The server fills in the bed's folder from bed_job; clients never name it.
            with self.assertRaises(RpcError) as e:
                c.submit(dict(run, bed_dir="/etc"))
            self.assertEqual(e.exception.data.get("field"), "program.bed_dir")
            with self.assertRaises(RpcError) as e:
                c.submit(dict(run, bed_job=job["job_id"] + 1000))
            self.assertEqual(e.exception.data.get("field"), "program.bed_job")
            three = dict(run, bed_job=job["job_id"])
            three["loading"] = {"stages": [{"type": "cyclic", "amplitude_kN": 0.08, "frequency_Hz": 10, "cycles": 1}]}
            with self.assertRaises(RpcError) as e:
                c.submit(three)
            self.assertIn("F3 acts on sleeper 3", e.exception.message)

            rj = c.submit(dict(run, bed_job=job["job_id"]))
            done = c.wait(rj["job_id"], timeout=300)
            self.assertEqual(done["state"], "succeeded", done)
            r = c.results(rj["job_id"], series=["sleeper4_settlement", "sleeper4_contacts", "point2_displacement"])
            rs = r["summary"]
            self.assertEqual(rs["bed"]["job"], job["job_id"])
            self.assertEqual(len(rs["bed"]["bed_json_fnv1a"]), 16)
            self.assertEqual(rs["bed"]["stones"], s["stones"])
            self.assertEqual(rs["sleepers"][0]["sleeper"], 4)
            self.assertGreater(rs["sleepers"][0]["contacts_mean"], 5)
            contacts = r["series"]["sleeper4_contacts"]["values"]
            self.assertGreater(len(contacts), 50)
            self.assertEqual(max(contacts), rs["sleepers"][0]["contacts_max"])

            # A flexible sleeper on the same bed: a coupled program names it by bed_job too.
            scene = json.loads((SOURCE / "tests" / "data" / "coupled" / "on-saved-bed.json").read_text())
            scene["bed"] = {"bed_job": job["job_id"]}
            scene["sleeper"]["pad"]["model"] = "springs"
            scene["coupling"]["steps"] = 1500
            coupled = {"type": "coupled", "name": "flexible sleeper on the built bed", "scene": scene}
            with self.assertRaises(RpcError) as e:
                c.submit({**coupled, "scene": {**scene, "bed": {"saved": "/etc"}}})
            self.assertEqual(e.exception.data.get("field"), "program.scene.bed.saved")
            with self.assertRaises(RpcError) as e:
                c.submit({**coupled, "scene": {**scene, "bed": {"bed_job": rj["job_id"]}}})
            self.assertEqual(e.exception.data.get("field"), "program.scene.bed.bed_job")
            cj = c.submit(coupled)
            self.assertEqual(cj["warnings"], [])  # 8 × 2: elements larger than half a median stone
            # A sprung pad finer than half a median stone (32 × 8 on the mini bed): the check
            # says so before anything runs, as the submission would.
            fine = c.validate({**coupled, "scene": {**scene, "sleeper": {**scene["sleeper"], "mesh": [32, 8, 2]}}})
            self.assertEqual(len(fine["warnings"]), 1, fine)
            self.assertIn("chatter", fine["warnings"][0])
            done = c.wait(cj["job_id"], timeout=300)
            self.assertEqual(done["state"], "succeeded", done)
            cs = c.results(cj["job_id"])["summary"]
            self.assertEqual(cs["saved_bed"]["bed_json_hash"], rs["bed"]["bed_json_fnv1a"])
            self.assertEqual(cs["load_share"], 0.5)
            self.assertEqual(cs["bodies"], s["stones"])
            self.assertEqual(cs["coupling_steps"], 1500)
            self.assertGreater(cs["mean_bed_reaction_N"], 0.0)
            # The CLI's submit --watch says the setup warning once: at the submission, and not
            # again among the results.
            with tempfile.TemporaryDirectory() as tmp:
                f = Path(tmp) / "fine.json"
                fine_prog = {**coupled, "name": "fine sprung pad",
                             "scene": {**scene, "sleeper": {**scene["sleeper"], "mesh": [32, 8, 2]},
                                       "coupling": {**scene["coupling"], "steps": 300}}}
                f.write_text(json.dumps(fine_prog))
                w = self.srv.cli("submit", str(f), "--watch")
                self.assertEqual(w.returncode, 0, w.stderr)
                self.assertIn("succeeded", w.stdout)
                self.assertEqual((w.stdout + w.stderr).count("chatter"), 1, w.stdout + w.stderr)

            # The study's cases on the same bed as one job (shortened: 20 MPa, one cycle at
            # 10 Hz): the cases' table in the summary, their curves side by side as series.
            paper = {"type": "paper", "name": "the study's cases, shortened", "bed_job": job["job_id"],
                     "pressures_MPa": [20], "cycles": 1, "frequency_Hz": 10}
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "pressures_MPa": [20, 40]})  # beyond the calibration table
            self.assertEqual(e.exception.data.get("field"), "program.pressures_MPa[1]")
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "bed_dir": "/etc"})
            self.assertEqual(e.exception.data.get("field"), "program.bed_dir")
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "colour": "red"})
            self.assertEqual(e.exception.data.get("field"), "program.colour")
            pj = c.submit(paper)
            done = c.wait(pj["job_id"], timeout=300)
            self.assertEqual(done["state"], "succeeded", done)
            names = ["20MPa-none_sleeper_settlement", "20MPa-usp_sleeper_settlement", "20MPa-usp_actuator_load"]
            r = c.results(pj["job_id"], series=["time"] + names)
            ps = r["summary"]
            self.assertEqual([x["name"] for x in ps["cases"]], ["20MPa-none", "20MPa-usp"])
            self.assertEqual(ps["bed"]["job"], job["job_id"])
            self.assertEqual(len(ps["findings"]), 8)
            t = r["series"]["time"]["values"]
            self.assertAlmostEqual(t[-1], 0.1, delta=0.002)  # one cycle at 10 Hz
            for n in names:
                self.assertEqual(len(r["series"][n]["values"]), len(t), n)
            # The case's end settlement is its curve's last value; the load peaks at mid-cycle.
            self.assertAlmostEqual(r["series"]["20MPa-usp_sleeper_settlement"]["values"][-1] * 1e3, ps["cases"][1]["settlement_mm"], places=9)
            load = r["series"]["20MPa-usp_actuator_load"]["values"]
            self.assertAlmostEqual(t[load.index(max(load))], 0.05, delta=0.002)
            self.assertTrue((self.srv.data / "runs" / str(pj["job_id"]) / "report" / "report.md").is_file())
            # The dashboard shows the findings, the cases and the report's plots of a paper job.
            dom = chromium("--dump-dom", f"http://127.0.0.1:{self.srv.http_port}/?job={pj['job_id']}").stdout
            self.assertEqual(len(re.findall(r'<tr data-finding="[^$]', dom)), 8, dom[-3000:])
            self.assertIn("20MPa-usp", dom)
            self.assertEqual(len(re.findall(r'<img alt="(settlement|acceleration-depth)"', dom)), 2, dom[-3000:])

            # The same cases on two packings of the bed: another bed job, the same build with the
            # next seed, named by replica_bed_jobs; the figures are the two beds' means.
            other = json.loads(json.dumps(build))
            other["bed"]["seed"] = build["bed"].get("seed", 7) + 1
            other["name"] = "mini bed, another packing"
            oj = c.submit(other)
            self.assertEqual(c.wait(oj["job_id"], timeout=600)["state"], "succeeded")
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "replica_dirs": ["/etc"]})
            self.assertEqual(e.exception.data.get("field"), "program.replica_dirs")
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "replica_bed_jobs": [oj["job_id"], rj["job_id"]]})  # a bed_run job is no bed
            self.assertEqual(e.exception.data.get("field"), "program.replica_bed_jobs[1]")
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "replica_bed_jobs": [oj["job_id"], job["job_id"]]})  # the bed itself: the same packing
            self.assertEqual(e.exception.data.get("field"), "program.replica_bed_jobs[1]")
            self.assertIn("the same packing", e.exception.message)
            with self.assertRaises(RpcError) as e:
                c.submit({**paper, "element_d50": 0.4})  # a sprung pad this fine chatters
            self.assertEqual(e.exception.data.get("field"), "program.element_d50")
            self.assertIn("chatter", e.exception.message)
            two = c.submit({**paper, "name": "the study's cases on two packings", "replica_bed_jobs": [oj["job_id"]]})
            done = c.wait(two["job_id"], timeout=300)
            self.assertEqual(done["state"], "succeeded", done)
            ts = c.results(two["job_id"])["summary"]
            self.assertEqual(ts["beds"], 2)
            self.assertEqual(ts["replica_bed_jobs"], [oj["job_id"]])
            self.assertEqual(len(ts["cases"]), 2)
            self.assertEqual(len(ps["cases"]), 2)
            for case, first in zip(ts["cases"], ps["cases"]):
                per = case["per_bed"]
                self.assertEqual(len(per), 2)
                self.assertAlmostEqual(per[0]["settlement_mm"], first["settlement_mm"], places=9)  # the first bed's case again
                self.assertAlmostEqual(case["settlement_mm"], (per[0]["settlement_mm"] + per[1]["settlement_mm"]) / 2, places=9)
                self.assertNotAlmostEqual(per[0]["settlement_mm"], per[1]["settlement_mm"], places=6)  # another packing
            self.assertIn("## Several packings", (self.srv.data / "runs" / str(two["job_id"]) / "report" / "report.md").read_text())
            dom = chromium("--dump-dom", f"http://127.0.0.1:{self.srv.http_port}/?job={two['job_id']}").stdout
            self.assertIn("the mean over 2 packings of the bed", dom, dom[-3000:])

    def test_cancel_stops_a_build(self):
        # A bed build polls for the stop signal while it runs: cancelled within seconds, not at
        # the end of the build.
        build = json.loads((DATA / "bed-program.json").read_text())
        build["bed"]["seed"] = 99
        with self.srv.client() as c:
            job = c.submit(build)
            deadline = time.time() + 120
            while time.time() < deadline:
                j = c.job(job["job_id"])
                if j["state"] == "running" and j.get("step", 0) > 0:
                    break
                time.sleep(0.5)
            self.assertEqual(c.job(job["job_id"])["state"], "running")
            c.cancel(job["job_id"])
            t0 = time.time()
            done = c.wait(job["job_id"], timeout=60)
            self.assertEqual(done["state"], "cancelled", done)
            self.assertLess(time.time() - t0, 30)

    def test_killed_build_resumes_to_the_same_bed(self):
        ref = BedServiceTest.reference_bed
        if ref is None:  # run alone: build the reference by hand with the worker
            ref = Path(tempfile.mkdtemp(prefix="bedtwin-bedref-"))
            subprocess.run([str(BIN / "bedtwin"), "run", str(DATA / "bed-program.json"), "--out", str(ref), "--threads", "1"],
                           check=True, capture_output=True, timeout=900)
        srv = Server(threads=1).start()
        try:
            with srv.client() as c:
                job = c.submit(json.loads((DATA / "bed-program.json").read_text()))["job_id"]
                # Past the first layers (4 % per layer under the sleepers): a resume point exists.
                deadline = time.time() + 300
                while time.time() < deadline and c.job(job).get("step", 0) < 120:
                    time.sleep(0.2)
                self.assertGreaterEqual(c.job(job).get("step", 0), 120, "the build did not get going")
            srv.proc.send_signal(signal.SIGKILL)  # the worker gets SIGTERM from the kernel and stops
            srv.proc.wait()
            run_dir = srv.data / "runs" / str(job)
            deadline = time.time() + 60
            while time.time() < deadline and subprocess.run(["pgrep", "-f", f"{run_dir}/program.json"], capture_output=True).returncode == 0:
                time.sleep(0.2)
            point = json.loads((run_dir / "output" / "resume.json").read_text())
            self.assertIn(point["stage"], (0, 1), point.get("detail"))
            srv.start()
            with srv.client() as c:
                done = c.wait(job, timeout=600)
            self.assertEqual(done["state"], "succeeded", done.get("error"))
            self.assertEqual(done["attempts"], 2)
            got, want = (json.loads((d / "bed.json").read_text()) for d in (run_dir, ref))
            self.assertEqual(len(got["stones"]), len(want["stones"]))
            self.assertEqual(got["stones"], want["stones"])  # positions and orientations, exactly
            self.assertEqual(got["report"]["after_compaction"], want["report"]["after_compaction"])
        finally:
            srv.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
