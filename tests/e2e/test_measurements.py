"""Bench logs through the service: import inline and by path (inside the import root only),
malformed logs refused naming file, line and column, listing, series back in SI units."""

import json
import math
import shutil
import subprocess
import tempfile
import unittest
from pathlib import Path

from harness import BIN, SOURCE, RpcError, Server

LOG = SOURCE / "tests" / "data" / "bench-logs" / "minimal"


class MeasurementTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = Path(tempfile.mkdtemp(prefix="bedtwin-logs-"))
        shutil.copytree(LOG, cls.root / "run3")
        cls.srv = Server(None, "--import-root", str(cls.root)).start()

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def inline(self, **edits):
        lj, csv = (LOG / "log.json").read_text(), (LOG / "data.csv").read_text()
        for a, b in edits.get("csv", []):
            csv = csv.replace(a, b, 1)
        for a, b in edits.get("json", []):
            lj = lj.replace(a, b, 1)
        return {"log_json": lj, "data_csv": csv}

    def test_import_inline_and_by_path(self):
        with self.srv.client() as c:
            m = c.call("measurement.import", **self.inline())
            self.assertEqual(m["samples"], 9)
            self.assertEqual({ch["name"]: ch["unit"] for ch in m["channels"]}["acc_s4"], "m/s^2")
            again = c.call("measurement.import", path="run3")  # same content: the same measurement
            self.assertEqual(again["measurement_id"], m["measurement_id"])
            self.assertTrue(again["existing"])
            got = c.call("measurement.get", measurement_id=m["measurement_id"], series=["F4", "set_s4"])
            f4 = got["series"]["F4"]
            self.assertEqual(f4["unit"], "N")
            self.assertEqual(f4["values"][7], 61.0e3)
            s4 = got["series"]["set_s4"]  # missing samples are left out
            self.assertEqual(s4["time"], [0.0, 0.004, 0.008])
            self.assertTrue(math.isclose(s4["values"][2], 0.031e-3, rel_tol=1e-12))
            listed = c.call("measurement.list")["measurements"]
            self.assertIn(m["measurement_id"], [x["measurement_id"] for x in listed])
        # The stored HDF5 file opens in h5py with SI units.
        import h5py
        h5 = next((self.srv.data / "measurements").glob("*/measurement.h5"))
        with h5py.File(h5) as f:
            self.assertEqual(f.attrs["format"], "bedtwin-measurement")
            self.assertEqual(f["series/acc_s4"].attrs["unit"], "m/s^2")
            self.assertEqual(f["series/acc_s4"].attrs["logged_unit"], "g")
            self.assertAlmostEqual(f["series/acc_s4"][4], 0.0150 * 9.80665, places=15)

    def test_paths_outside_the_root_are_refused(self):
        with self.srv.client() as c:
            for bad in [str(LOG), "../", "run3/../../etc", "/etc"]:
                with self.assertRaises(RpcError) as e:
                    c.call("measurement.import", path=bad)
                self.assertIn(e.exception.code, (1403, 1004), bad)
            with self.assertRaises(RpcError) as e:
                c.call("measurement.import", path="nope")
            self.assertEqual(e.exception.code, 1004)
            with self.assertRaises(RpcError) as e:
                c.call("measurement.import", path="run3", data_csv="x")
            self.assertEqual(e.exception.code, -32602)

    def test_malformed_logs_name_file_line_and_column(self):
        cases = [
            ({"csv": [("0.003,36.1", "0.003,NaN")]}, "data_csv", "line 6, column F4"),
            ({"csv": [("0.005,", "0.004,")]}, "data_csv", "line 8, column time_s"),
            ({"csv": [("0.006,59.1,9.90,0.0080,,", "0.006,59.1")]}, "data_csv", "line 9"),
            ({"json": [('"unit": "kN"', '"unit": "lbf"')]}, "log_json.channels[0].unit", ""),
            ({"json": [('"format": "bedtwin-bench-log/1"', '"format": "csv"')]}, "log_json.format", ""),
        ]
        with self.srv.client() as c:
            before = len(c.call("measurement.list")["measurements"])
            for edits, field, detail in cases:
                with self.assertRaises(RpcError) as e:
                    c.call("measurement.import", **self.inline(**edits))
                self.assertEqual(e.exception.code, 1002)
                self.assertEqual(e.exception.field, field, e.exception.message)
                self.assertEqual(e.exception.data["detail"], detail, e.exception.message)
            self.assertEqual(len(c.call("measurement.list")["measurements"]), before)  # nothing stored

    def test_cli_import(self):
        bad = self.root / "bad"
        shutil.copytree(LOG, bad)
        (bad / "data.csv").write_text((LOG / "data.csv").read_text().replace("0.012,9.5", "0.012,high"))
        r = self.srv.cli("import", str(bad))
        self.assertEqual(r.returncode, 2)
        self.assertIn("data.csv:7 'disp_b4'", r.stderr)
        r = self.srv.cli("import", str(LOG))
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("acc_s4", r.stdout)
        r = self.srv.cli("measurements", "--json")
        self.assertGreaterEqual(len(json.loads(r.stdout)["measurements"]), 1)


if __name__ == "__main__":
    unittest.main(verbosity=2)
