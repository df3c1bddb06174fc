"""50 concurrent clients x 200 mixed requests (health, job.get, job.list, run.results) while a
job runs: no errors, the job's progress keeps arriving, latency percentiles reported."""

import threading
import time
import unittest

from harness import Server, load_program

CLIENTS, REQUESTS = 50, 200


class LoadTest(unittest.TestCase):
    def test_fifty_clients_while_a_job_runs(self):
        srv = Server().start()
        try:
            with srv.client() as c:
                done = c.submit(load_program("tiny.json"))
                c.wait(done["job_id"], timeout=300)
                running = c.submit(load_program("resume.json"))
            watcher = srv.client()
            watcher.call("job.subscribe", job_id=running["job_id"], interval_s=0.05)
            latencies, errors = [], []
            lock = threading.Lock()
            start = threading.Barrier(CLIENTS)

            def worker(k: int):
                try:
                    with srv.client() as cl:
                        start.wait()
                        local = []
                        for r in range(REQUESTS):
                            t0 = time.perf_counter()
                            kind = (k + r) % 4
                            if kind == 0:
                                assert cl.health()["status"] == "ok"
                            elif kind == 1:
                                assert cl.job(running["job_id"])["state"] in ("queued", "running", "succeeded")
                            elif kind == 2:
                                assert isinstance(cl.call("job.list", limit=20)["jobs"], list)
                            else:
                                res = cl.results(done["job_id"], series="kinetic_translational", max_points=200)
                                assert res["series"]["kinetic_translational"]["unit"] == "J"
                            local.append(time.perf_counter() - t0)
                        with lock:
                            latencies.extend(local)
                except Exception as e:  # noqa: BLE001 - reported below
                    with lock:
                        errors.append(repr(e))

            threads = [threading.Thread(target=worker, args=(k,)) for k in range(CLIENTS)]
            t0 = time.perf_counter()
            for t in threads:
                t.start()
            progress = []
            while any(t.is_alive() for t in threads):
                n = watcher.notification(0.2)
                if n and n["method"] == "job.progress":
                    progress.append(n["params"]["step"])
            wall = time.perf_counter() - t0
            self.assertEqual(errors, [])
            self.assertEqual(len(latencies), CLIENTS * REQUESTS)
            final = watcher.wait(running["job_id"], timeout=300)
            self.assertEqual(final["state"], "succeeded")
            self.assertEqual(progress, sorted(progress))  # progress kept arriving, in order
            self.assertGreater(len(progress), 0)
            latencies.sort()
            pct = lambda q: 1e3 * latencies[min(len(latencies) - 1, int(q * len(latencies)))]
            print(f"\nload: {CLIENTS} clients x {REQUESTS} requests in {wall:.2f} s "
                  f"({len(latencies) / wall:.0f} requests/s), latency p50 {pct(0.5):.2f} ms, "
                  f"p99 {pct(0.99):.2f} ms, max {1e3 * latencies[-1]:.2f} ms; "
                  f"{len(progress)} progress notifications while loaded")
            watcher.close()
        finally:
            srv.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
