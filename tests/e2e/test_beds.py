"""Beds through the service: a bed is built as a job (progress by phase), a loading program runs
on it as a second job that names the bed by the job that built it, its probes come back over the
protocol and the run says which bed it used; a bed_run that names a folder itself, a job that is
not a bed, or an actuator the bed has no sleeper for is refused naming the field."""

import json
import time
import unittest

from harness import SOURCE, RpcError, Server

DATA = SOURCE / "tests" / "data" / "bed"


class BedServiceTest(unittest.TestCase):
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


if __name__ == "__main__":
    unittest.main(verbosity=2)
