"""Nothing is lost: a server killed in the middle of a job (kill -9, with or without its worker),
or stopped with SIGTERM, resumes the job on restart and the results equal the uninterrupted
run's bit for bit; the database passes its integrity check."""

import json
import os
import signal
import sqlite3
import subprocess
import tempfile
import time
import unittest
from pathlib import Path

import h5py
import numpy as np

from harness import BIN, SOURCE, Server, load_program

PROGRAM = SOURCE / "tests" / "data" / "programs" / "resume.json"
COUPLED = SOURCE / "tests" / "data" / "programs" / "coupled-resume.json"


def read_h5(path: Path) -> dict:
    with h5py.File(path) as f:
        out = {f"series/{k}": f["series"][k][:] for k in f["series"]}
        for k in f["snapshot"]:
            out[f"snapshot/{k}"] = f["snapshot"][k][:]
        return out


class CrashResumeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.ref_dir = Path(tempfile.mkdtemp(prefix="bedtwin-ref-"))
        subprocess.run([str(BIN / "bedtwin"), "run", str(PROGRAM), "--out", str(cls.ref_dir), "--files-root",
                        str(SOURCE), "--threads", "2"], check=True, capture_output=True, timeout=600)
        cls.reference = read_h5(cls.ref_dir / "results.h5")

    def run_until(self, srv: Server, fraction: float, program: str = "resume.json") -> int:
        with srv.client() as c:
            job = c.submit(load_program(program))
            c.call("job.subscribe", job_id=job["job_id"], interval_s=0.05)
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                n = c.notification(5)
                if n and n["method"] == "job.progress" and n["params"]["percent"] >= 100 * fraction:
                    return job["job_id"]
            self.fail("the job did not get going")

    def finish_and_compare(self, srv: Server, job_id: int, expect_attempts: int, reference: dict | None = None):
        with srv.client() as c:
            done = c.wait(job_id, timeout=300)
        self.assertEqual(done["state"], "succeeded", done["error"])
        self.assertEqual(done["attempts"], expect_attempts)
        run_dir = srv.data / "runs" / str(job_id)
        summary = json.loads((run_dir / "summary.json").read_text())
        self.assertTrue(summary["resumed"])
        got = read_h5(run_dir / "results.h5")
        reference = reference or self.reference
        self.assertEqual(sorted(got), sorted(reference))
        for k, ref in reference.items():
            np.testing.assert_array_equal(got[k], ref, err_msg=k)
        db = sqlite3.connect(srv.data / "bedtwin.sqlite")
        self.assertEqual(db.execute("PRAGMA integrity_check").fetchone()[0], "ok")
        self.assertEqual(db.execute("SELECT complete FROM runs WHERE job_id = ?", (job_id,)).fetchone()[0], 1)
        db.close()

    def test_kill_9_server(self):
        srv = Server().start()
        job = self.run_until(srv, 0.3)
        srv.proc.send_signal(signal.SIGKILL)  # the worker gets SIGTERM from the kernel and checkpoints
        srv.proc.wait()
        srv.start()
        self.finish_and_compare(srv, job, 2)
        srv.stop()

    def test_kill_9_server_and_worker(self):
        srv = Server().start()
        job = self.run_until(srv, 0.45)  # past at least one periodic checkpoint (every 10 %)
        pids = subprocess.run(["pgrep", "-f", f"{srv.data}/runs/{job}/program.json"], capture_output=True, text=True)
        worker_pids = [int(p) for p in pids.stdout.split()]
        self.assertEqual(len(worker_pids), 1, pids.stdout)
        os.kill(worker_pids[0], signal.SIGKILL)  # a power cut: nobody writes anything more
        srv.proc.send_signal(signal.SIGKILL)
        srv.proc.wait()
        srv.start()
        self.finish_and_compare(srv, job, 2)
        srv.stop()

    def test_kill_9_coupled_job(self):
        # A coupled job (flexible sleeper with pad on a sphere bed): killed with its worker in the
        # coupled steps, it resumes from its last periodic resume point (every tenth).
        ref_dir = Path(tempfile.mkdtemp(prefix="bedtwin-cref-"))
        subprocess.run([str(BIN / "bedtwin"), "run", str(COUPLED), "--out", str(ref_dir), "--files-root", str(SOURCE),
                        "--threads", "2"], check=True, capture_output=True, timeout=600)
        reference = read_h5(ref_dir / "results.h5")
        srv = Server().start()
        job = self.run_until(srv, 0.8, "coupled-resume.json")  # settling is 3000 of the 5000 steps
        pids = subprocess.run(["pgrep", "-f", f"{srv.data}/runs/{job}/program.json"], capture_output=True, text=True)
        for pid in pids.stdout.split():
            os.kill(int(pid), signal.SIGKILL)
        srv.proc.send_signal(signal.SIGKILL)
        srv.proc.wait()
        point = json.loads((srv.data / "runs" / str(job) / "output" / "resume.json").read_text())
        self.assertEqual(point["stage"], "coupled", point)
        srv.start()
        self.finish_and_compare(srv, job, 2, reference)
        srv.stop()

    def test_sigterm_checkpoints_and_exits_0(self):
        srv = Server().start()
        job = self.run_until(srv, 0.3)
        self.assertEqual(srv.stop(signal.SIGTERM), 0)
        db = sqlite3.connect(srv.data / "bedtwin.sqlite")
        state, = db.execute("SELECT state FROM jobs WHERE id = ?", (job,)).fetchone()
        db.close()
        self.assertEqual(state, "interrupted")
        srv.start()
        self.finish_and_compare(srv, job, 2)
        srv.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
