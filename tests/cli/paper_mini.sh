#!/usr/bin/env bash
# `bedtwin paper` on the suite's mini bed, shortened (20 and 25 MPa, one cycle at 10 Hz): four
# coupled cases, the report with its tables, plots and findings. The load factor is the bed's
# (0.2 × 0.06 m sleeper base over 2.6 × 0.30 m, times 0.1 over 0.5 GPa); each case's load
# peaks at its half sleeper's share of A0 (within 0.2 %: the 1 ms sampling) with A0 = the factor × the calibration table's axle weight;
# the same command again keeps the finished cases and writes the same paper.json. The pad lowers
# the settlement and the peak acceleration falls with depth on this bed, as in the study.
set -euo pipefail
BIN="$1" BED="$2" OUT="$3"
rm -rf "$OUT"
run() { OMP_NUM_THREADS=1 "$BIN" paper --bed "$BED" --out "$OUT" --pressures 20 25 --cycles 1 --frequency 10 --threads 1 --quiet --json; }
run > "$OUT.first.json"
stat -c %Y "$OUT"/cases/*/output/summary.json > "$OUT.mtimes"
sleep 1
run > "$OUT.second.json"
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, os, subprocess, sys
out = sys.argv[1]
ok = True
def check(good, text):
    global ok
    ok = ok and good
    print(('ok   ' if good else 'FAIL ') + text)
p = json.load(open(out + '.first.json'))
scale = (0.2 * 0.06) / (2.6 * 0.30) * (1e8 / 5e8)
check(abs(p['load_scale'] - scale) < 1e-12, f"load factor {p['load_scale']:.6g} against {scale:.6g}")
names = [c['name'] for c in p['cases']]
check(names == ['20MPa-none', '20MPa-usp', '25MPa-none', '25MPa-usp'], f'cases {names}')
for c in p['cases']:
    s = json.load(open(f"{out}/cases/{c['name']}/output/summary.json"))
    axle_t = {20: 25.0, 25: 31.0}[int(c['pressure_MPa'])]
    expected = 0.5 * scale * axle_t * 1000 * 9.80665
    peak = max(float(r['actuator_load_N']) for r in csv.DictReader(open(f"{out}/cases/{c['name']}/output/series.csv")))
    check(abs(peak - expected) < 0.002 * expected, f"{c['name']}: peak load {peak:.3f} N against {expected:.3f} N")
    check((s['points'] is not None) and len(s['points']) == 3 and s['interface_work_mismatch'] < 0.05,
          f"{c['name']}: points 2-4, interface works {100 * s['interface_work_mismatch']:.2f} % apart")
check(p['sound'], 'every case sound (interface works within 5 %)')
check(len(p['findings']) == 8 and all(isinstance(f['reproduced'], bool) for f in p['findings']), 'eight findings, each decided')
for f in p['findings']:
    print(f"     finding: {f['finding']}: {'reproduced' if f['reproduced'] else 'not reproduced'}")
# Two of the study's four findings hold on this bed in one cycle, and are required here: the
# pad lowers the settlement at both pressures (by 13 % and 24 %; the study: 15–28 %), and the
# low-passed peak acceleration falls with depth (points 2 > 3 > 4) in every case. The pad's
# higher contact count and the superlinear settlement do not hold on this bed (the report says so).
f = {x['finding']: x for x in p['findings']}
red = [x['reduction_percent'] for x in f['USP lowers settlement']['per_pressure']]
check(f['USP lowers settlement']['reproduced'] and all(r > 5 for r in red), f'USP lowers settlement: by {red} %')
depth = f['peak ballast acceleration falls with depth (points 2 > 3 > 4)']
check(depth['reproduced'] and len(depth['per_case']) == 4,
      'peak acceleration falls with depth: ' + '; '.join(f"{c['case']} {c['point2_m_s2']:.3g} > {c['point3_m_s2']:.3g} > {c['point4_m_s2']:.3g}" for c in depth['per_case']))
md = open(out + '/report.md').read()
for h in ['## Settlement (the study\'s Table 4)', '## Sleeper–ballast contacts (the study\'s Table 3)',
          '## Ballast acceleration against depth', '## The study\'s qualitative findings', '## Soundness of each case', 'plots/settlement.png']:
    check(h in md, f'report has "{h}"')
for png in ['settlement.png', 'acceleration-depth.png']:
    check(open(f'{out}/plots/{png}', 'rb').read(8) == b'\x89PNG\r\n\x1a\n', f'plots/{png} is a PNG')
before = open(out + '.mtimes').read()
after = subprocess.run('stat -c %Y ' + out + '/cases/*/output/summary.json', shell=True, capture_output=True, text=True).stdout
check(before == after, 'the second run kept the finished cases')
check(json.load(open(out + '.second.json')) == p, 'and wrote the same paper.json')
print('the paper cases and their report' if ok else 'paper: checks failed')
sys.exit(0 if ok else 1)
PY
