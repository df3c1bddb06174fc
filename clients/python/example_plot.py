#!/usr/bin/env python3
"""Submit a program to bedtwin-server, follow its progress, and plot its energy series.

    python3 clients/python/example_plot.py examples/programs/clump-settle.json --out energy.png

Uses only bedtwin_client (standard library) and matplotlib (Debian python3-matplotlib).
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bedtwin_client import Client  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("program", type=Path)
    ap.add_argument("--server", default=None, help="HOST:PORT (default $BEDTWIN_SERVER or 127.0.0.1:7878)")
    ap.add_argument("--out", type=Path, default=Path("energy.png"))
    args = ap.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    program = json.loads(args.program.read_text())
    with Client(args.server) as c:
        job = c.submit(program)
        print(f"job {job['job_id']} submitted", file=sys.stderr)

        def show(p):
            eta = "--" if p["eta_s"] is None else f"{p['eta_s']:.0f} s"
            print(f"\r{p['percent']:5.1f} %  step {p['step']}/{p['total']}  ETA {eta}", end="", file=sys.stderr)

        end = c.wait(job["job_id"], on_progress=show)
        print(file=sys.stderr)
        if end["state"] != "succeeded":
            print(f"job {end['job_id']} {end['state']}: {end['error']}", file=sys.stderr)
            return 1
        names = ["kinetic_translational", "kinetic_rotational", "elastic_normal", "dissipated"]
        res = c.results(job["job_id"], series=names)

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for n in names:
        s = res["series"][n]
        ax.plot(s["time"], s["values"], label=f"{n.replace('_', ' ')} [{s['unit']}]")
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("energy [J]")
    ax.set_title(f"job {job['job_id']}: {res['summary']['name']} "
                 f"({res['summary']['spheres']} spheres, {res['summary']['steps']} steps)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
