"""End to end against a real server: submit → progress → results through the Python client and
the CLI, idempotency, paging, invalid programs, cancel, auth."""

import json
from pathlib import Path
import subprocess
import unittest

import h5py
import numpy as np

from harness import BIN, SOURCE, RpcError, Server, load_program


class ServiceTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = Server().start()

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def test_submit_progress_results_python(self):
        prog = load_program("tiny.json")
        with self.server.client() as c:
            self.assertEqual(c.hello["auth"]["mode"], "loopback")
            job = c.submit(prog)
            self.assertIn(job["state"], ("queued", "running"))
            seen = []
            done = c.wait(job["job_id"], on_progress=seen.append, interval_s=0.05, timeout=300)
            self.assertEqual(done["state"], "succeeded", done["error"])
            self.assertEqual(done["step"], prog["scene"]["steps"])
            self.assertAlmostEqual(done["sim_time"], prog["scene"]["steps"] * prog["scene"]["dt"], places=9)
            # Progress arrived and never went backwards.
            steps = [p["step"] for p in seen]
            self.assertEqual(steps, sorted(steps))
            for p in seen:
                self.assertGreaterEqual(p["percent"], 0.0)
                self.assertLessEqual(p["percent"], 100.0)
            res = c.results(job["job_id"], series=["kinetic_translational", "dissipated"])
            names = [s["name"] for s in res["available"]]
            self.assertEqual(names[0], "time")
            self.assertIn("kinetic_translational", names)
            ke = res["series"]["kinetic_translational"]
            self.assertEqual(ke["unit"], "J")
            self.assertEqual(len(ke["values"]), ke["length"])
            # The series agree with the HDF5 file the server points at, bit for bit.
            with h5py.File(Path(res["run_dir"]) / "results.h5") as f:
                np.testing.assert_array_equal(f["series/kinetic_translational"][:], ke["values"])
                self.assertEqual(f["series/kinetic_translational"].attrs["unit"], "J")
                self.assertEqual(json.loads(f.attrs["program"]), prog)
            # Decimation keeps at most max_points and the extremes.
            dec = c.results(job["job_id"], series="dissipated", max_points=4)["series"]["dissipated"]
            full = res["series"]["dissipated"]["values"]
            self.assertLessEqual(len(dec["values"]), 4)
            self.assertEqual(max(dec["values"]), max(full))
            self.assertEqual(min(dec["values"]), min(full))
            # Time window.
            win = c.results(job["job_id"], series="dissipated", t_from=0.02, t_to=0.04)["series"]["dissipated"]
            self.assertTrue(all(0.02 <= t <= 0.04 for t in win["time"]))
            self.assertGreater(len(win["time"]), 0)
            with self.assertRaises(RpcError) as e:
                c.results(job["job_id"], series="no_such_series")
            self.assertEqual(e.exception.code, 1004)

    def test_cli_submit_watch_and_results(self):
        prog = SOURCE / "tests" / "data" / "programs" / "tiny.json"
        r = self.server.cli("submit", str(prog), "--watch", "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        job = json.loads(r.stdout)
        self.assertEqual(job["state"], "succeeded")
        self.assertEqual(job["summary"]["steps"], 6000)
        r = self.server.cli("results", str(job["job_id"]), "--series", "kinetic_translational", "--csv")
        self.assertEqual(r.returncode, 0, r.stderr)
        lines = r.stdout.strip().splitlines()
        self.assertEqual(lines[0], "time_s,kinetic_translational_J")
        # The same program through the Python client gives the same numbers (deterministic).
        with self.server.client() as c:
            other = c.submit(load_program("tiny.json"))
            c.wait(other["job_id"], timeout=300)
            py = c.results(other["job_id"], series="kinetic_translational")["series"]["kinetic_translational"]
        cli_values = [float(l.split(",")[1]) for l in lines[1:]]
        self.assertEqual(cli_values, py["values"])
        r = self.server.cli("jobs")
        self.assertEqual(r.returncode, 0)
        self.assertIn("succeeded", r.stdout)
        r = self.server.cli("status", "999999")
        self.assertEqual(r.returncode, 3)
        self.assertIn("no job 999999", r.stderr)

    def test_python_example_plots(self):
        out = self.server.data / "energy.png"
        r = subprocess.run(["/usr/bin/python3", str(SOURCE / "clients" / "python" / "example_plot.py"),
                            str(SOURCE / "tests" / "data" / "programs" / "tiny.json"), "--server", self.server.address,
                            "--out", str(out)], capture_output=True, text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stderr)
        data = out.read_bytes()
        self.assertEqual(data[:8], b"\x89PNG\r\n\x1a\n")
        self.assertGreater(len(data), 10000)

    def test_coupled_program(self):
        prog = json.loads((SOURCE / "examples" / "programs" / "sleeper-on-spheres.json").read_text())
        prog["scene"]["coupling"]["steps"] = 2000  # the landing only: the suite stays short
        prog["scene"]["output"]["every"] = 500
        with self.server.client() as c:
            ok = c.validate(prog)
            self.assertEqual(ok["type"], "coupled")
            self.assertEqual(ok["spheres"], 1056)
            bad = json.loads(json.dumps(prog))
            bad["scene"]["coupling"]["substeps"] = 0
            with self.assertRaises(RpcError) as e:
                c.validate(bad)
            self.assertEqual(e.exception.field, "program.scene.coupling.substeps")
            job = c.submit(prog)
            done = c.wait(job["job_id"], timeout=600)
            self.assertEqual(done["state"], "succeeded", done["error"])
            res = c.results(job["job_id"], series=["sleeper_settlement", "sleeper_acceleration", "bed_reaction"])
            s = res["series"]["sleeper_settlement"]
            self.assertEqual(s["unit"], "m")
            self.assertGreater(s["values"][-1], 0.0)  # the sleeper sank into the bed
            self.assertEqual(res["series"]["sleeper_acceleration"]["unit"], "m/s^2")
            self.assertGreater(max(res["series"]["bed_reaction"]["values"]), 0.0)
            self.assertIn("output/sleeper.pvd", [a["path"] for a in res["artifacts"]])
            self.assertLessEqual(res["summary"]["wall_split"]["mfbd_and_coupling_fraction"], 1.0)
            # The exchange's soundness reaches the client: a warning exactly when the exchange
            # error is above 10 % (docs/coupled-scene.md).
            sm = res["summary"]
            self.assertIsInstance(sm["warnings"], list)
            self.assertEqual(bool(sm["warnings"]), sm["interface_exchange_error"] > 0.10, sm["warnings"])
            # both ways is at least the net: the total variation of a work that starts at 0
            self.assertGreaterEqual(sm["interface_work_exchanged_J"], max(abs(sm["interface_work_dem_J"]), abs(sm["interface_work_fe_J"])) * (1 - 1e-9))

    def test_idempotency(self):
        prog = load_program("tiny.json")
        with self.server.client() as c:
            a = c.submit(prog, idempotency_key="bench-2026-12-13-a")
            b = c.submit(prog, idempotency_key="bench-2026-12-13-a")
            self.assertEqual(a["job_id"], b["job_id"])
            self.assertFalse(a["existing"])
            self.assertTrue(b["existing"])
            other = json.loads(json.dumps(prog))
            other["scene"]["steps"] = 100
            with self.assertRaises(RpcError) as e:
                c.submit(other, idempotency_key="bench-2026-12-13-a")
            self.assertEqual(e.exception.code, 1009)
            self.assertEqual(e.exception.field, "idempotency_key")
            c.wait(a["job_id"], timeout=300)

    def test_list_paging_and_filters(self):
        with self.server.client() as c:
            for _ in range(3):
                c.wait(c.submit(load_program("tiny.json"))["job_id"], timeout=300)
            everything = c.call("job.list", limit=500)["jobs"]
            paged, after = [], 0
            while True:
                page = c.call("job.list", limit=2, after=after)
                paged += page["jobs"]
                self.assertLessEqual(len(page["jobs"]), 2)
                if page["next_after"] is None:
                    break
                after = page["next_after"]
            self.assertEqual([j["job_id"] for j in paged], [j["job_id"] for j in everything])
            ok = c.call("job.list", state="succeeded", limit=500)["jobs"]
            self.assertTrue(all(j["state"] == "succeeded" for j in ok))
            self.assertGreaterEqual(len(ok), 3)
            with self.assertRaises(RpcError) as e:
                c.call("job.list", state="finished")
            self.assertEqual(e.exception.field, "state")

    def test_invalid_program_names_the_field(self):
        bad_scene = json.loads((SOURCE / "tests" / "data" / "bad-scene.json").read_text())
        with self.server.client() as c:
            with self.assertRaises(RpcError) as e:
                c.submit({"type": "dem", "scene": bad_scene})
            self.assertEqual(e.exception.code, 1001)
            self.assertEqual(e.exception.field, "program.scene.walls[0].normal")
            with self.assertRaises(RpcError) as e:
                c.validate({"type": "spin", "scene": {}})
            self.assertEqual(e.exception.field, "program.type")
            with self.assertRaises(RpcError) as e:  # a bench program has a loading, no scene
                c.validate({"type": "bench", "scene": {}})
            self.assertEqual(e.exception.field, "program.scene")
            with self.assertRaises(RpcError) as e:
                c.validate({"type": "dem", "scene": load_program("tiny.json")["scene"], "stages": []})
            self.assertEqual(e.exception.field, "program.stages")
            ok = c.validate(load_program("tiny.json"))
            self.assertTrue(ok["valid"])
            self.assertEqual(ok["spheres"], 720)
            self.assertLess(ok["dt_s"], ok["rayleigh_dt_s"])
            before = c.call("job.list", limit=500)["jobs"]
        # Nothing was stored for the refused programs.
        with self.server.client() as c:
            self.assertEqual(len(c.call("job.list", limit=500)["jobs"]), len(before))

    def test_cancel_running_job(self):
        with self.server.client() as c:
            job = c.submit(load_program("resume.json"))
            c.call("job.subscribe", job_id=job["job_id"], interval_s=0.05)
            while True:  # wait until it really runs
                n = c.notification(30)
                self.assertIsNotNone(n, "no progress within 30 s")
                if n["method"] == "job.progress" and n["params"]["job_id"] == job["job_id"]:
                    break
            c.cancel(job["job_id"])
            end = c.wait(job["job_id"], timeout=120)
            self.assertEqual(end["state"], "cancelled")
            with self.assertRaises(RpcError) as e:
                c.cancel(job["job_id"])
            self.assertEqual(e.exception.code, 1010)
            with self.assertRaises(RpcError) as e:
                c.results(job["job_id"])
            self.assertEqual(e.exception.code, 1010)


class TokenTest(unittest.TestCase):
    def test_tokens_and_scopes(self):
        srv = Server()
        tokens = {}
        for scope in ("read", "submit"):
            r = subprocess.run([str(BIN / "bedtwin-server"), "token", "create", "--scope", scope, "--data", str(srv.data)],
                               capture_output=True, text=True, check=True)
            tokens[scope] = r.stdout.strip()
        # Only the hash is stored.
        self.assertNotIn(tokens["read"].encode(), (srv.data / "bedtwin.sqlite").read_bytes())
        srv.start()
        try:
            with self.assertRaises(RpcError) as e:
                srv.client()
            self.assertEqual(e.exception.code, 1401)
            with self.assertRaises(RpcError) as e:
                srv.client(token="btw_" + "0" * 64)
            self.assertEqual(e.exception.reason, "bad_token")
            with srv.client(token=tokens["read"]) as c:
                self.assertEqual(c.hello["auth"]["scope"], "read")
                self.assertEqual(c.health()["status"], "ok")
                with self.assertRaises(RpcError) as e:
                    c.submit(load_program("tiny.json"))
                self.assertEqual(e.exception.code, 1403)
            with srv.client(token=tokens["submit"]) as c:
                job = c.submit(load_program("tiny.json"))
                self.assertEqual(c.wait(job["job_id"], timeout=300)["state"], "succeeded")
        finally:
            srv.stop()

    def test_submit_rate_limit(self):
        srv = Server(None, "--submits-per-minute", "2").start()
        try:
            with srv.client() as c:
                prog = load_program("tiny.json")
                c.submit(prog)
                c.submit(prog)
                with self.assertRaises(RpcError) as e:
                    c.submit(prog)
                self.assertEqual(e.exception.code, 1029)
        finally:
            srv.stop()



if __name__ == "__main__":
    unittest.main(verbosity=2)
