#!/usr/bin/env bash
# `bedtwin paper` on the suite's mini bed and two other packings of it (seeds 8 and 9),
# shortened (20 and 25 MPa, one cycle at 10 Hz): four coupled cases on each bed, the report with
# its tables, plots and findings on the three beds' means. The load factor is the bed's (0.2 ×
# 0.06 m sleeper base over 2.6 × 0.30 m, times 0.1 over 0.5 GPa); each case's load peaks at its
# half sleeper's share of A0 (within 0.2 %: the 1 ms sampling) with A0 = the factor × the
# calibration table's axle weight; the same command again keeps the finished cases and writes
# the same paper.json. Two of the study's findings hold on the means, as in the study: the pad
# raises the sleeper–ballast contact count, and the peak acceleration falls with depth (the pad's
# lower settlement is reported; three mini beds do not decide it, see below).
set -euo pipefail
BIN="$1" BED="$2" OUT="$3" BED8="$4" BED9="$5"
rm -rf "$OUT"
run() { OMP_NUM_THREADS=1 "$BIN" paper --bed "$BED" --replicas "$BED8" "$BED9" --out "$OUT" --pressures 20 25 --cycles 1 --frequency 10 --threads 1 --quiet --json; }
run > "$OUT.first.json"
stat -c %Y "$OUT"/cases/*/output/summary.json "$OUT"/replicas/*/cases/*/output/summary.json > "$OUT.mtimes"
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
check(p.get('beds') == 3 and len(p.get('replicas', [])) == 2, f"three beds: {p.get('beds')}")
for c in p['cases']:
    axle_t = {20: 25.0, 25: 31.0}[int(c['pressure_MPa'])]
    expected = 0.5 * scale * axle_t * 1000 * 9.80665
    for k, base in enumerate([out, out + '/replicas/1', out + '/replicas/2']):
        s = json.load(open(f"{base}/cases/{c['name']}/output/summary.json"))
        peak = max(float(r['actuator_load_N']) for r in csv.DictReader(open(f"{base}/cases/{c['name']}/output/series.csv")))
        check(abs(peak - expected) < 0.002 * expected, f"{c['name']} on bed {k}: peak load {peak:.3f} N against {expected:.3f} N")
        check((s['points'] is not None) and len(s['points']) == 3 and s['interface_work_mismatch'] < 0.05,
              f"{c['name']} on bed {k}: points 2-4, interface works {100 * s['interface_work_mismatch']:.2f} % apart")
        check(abs(c['per_bed'][k]['settlement_mm'] - 1e3 * s['final_settlement_m']) < 1e-9, f"{c['name']} on bed {k}: its settlement in per_bed")
    mean = sum(b['settlement_mm'] for b in c['per_bed']) / 3
    check(abs(c['settlement_mm'] - mean) < 1e-9, f"{c['name']}: settlement {c['settlement_mm']:.3f} mm, the mean of the three beds")
check(p['sound'], 'every case sound (interface works within 5 %)')
check(len(p['findings']) == 8 and all(isinstance(f['reproduced'], bool) for f in p['findings']), 'eight findings, each decided')
for f in p['findings']:
    print(f"     finding: {f['finding']}: {'reproduced' if f['reproduced'] else 'not reproduced'}")
# Two of the study's findings hold on the three beds' means and are required here: the pad raises
# the mean sleeper-ballast contact count (by 9-10 % when this test was written; the study: 2-14 %),
# and the low-passed peak acceleration falls with depth (points 2 > 3 > 4) in every case. On the
# first bed alone the pad's contact count was 1.4 % lower at 20 MPa: one packing of 681 stones
# cannot decide it. The pad's lower settlement (the study: 15-28 %) is decided and reported, not
# required: three mini beds do not decide it either. Measured 2026-12-25, the same two builds
# crossed over the same three seeds' beds: the beds the earlier DEM code built gave 25.4 and 18.1 %
# less settlement with the pad under the later code, and the beds the later code built (a packing
# moved by rounding) gave 23.3 and 20.5 % more under the earlier code. The finding follows the
# packing, not the code. The superlinear settlement does not hold on these beds (docs/paper.md
# "Settlement against load").
f = {x['finding']: x for x in p['findings']}
red = [x['reduction_percent'] for x in f['USP lowers settlement']['per_pressure']]
check(isinstance(f['USP lowers settlement']['reproduced'], bool) and len(red) == 2 and
      all(isinstance(r, float) for r in red), f'USP settlement decided: lower by {red} %')
more = f['USP raises the sleeper-ballast contact count (mean)']
rise = [x['mean_change_percent'] for x in more['per_pressure']]
# Its size follows the packing as well: per bed it spread from −12.7 to +16.4 % (2026-12-25), so the
# mean of three beds is held to its sign only.
check(more['reproduced'] and all(r > 0 for r in rise), f'USP raises the mean contact count: by {rise} % '
      f"(per bed: {[[round(v, 1) for v in x['per_bed_mean_change_percent']] for x in more['per_pressure']]})")
depth = f['peak ballast acceleration falls with depth (points 2 > 3 > 4)']
check(depth['reproduced'] and len(depth['per_case']) == 4,
      'peak acceleration falls with depth: ' + '; '.join(f"{c['case']} {c['point2_m_s2']:.3g} > {c['point3_m_s2']:.3g} > {c['point4_m_s2']:.3g}" for c in depth['per_case']))
md = open(out + '/report.md').read()
for h in ['## Settlement (the study\'s Table 4)', '## Sleeper–ballast contacts (the study\'s Table 3)',
          '## Ballast acceleration against depth', '## The study\'s qualitative findings', '## Several packings', '## Soundness of each case',
          'plots/settlement.png']:
    check(h in md, f'report has "{h}"')
for png in ['settlement.png', 'acceleration-depth.png']:
    check(open(f'{out}/plots/{png}', 'rb').read(8) == b'\x89PNG\r\n\x1a\n', f'plots/{png} is a PNG')
before = open(out + '.mtimes').read()
after = subprocess.run(f'stat -c %Y {out}/cases/*/output/summary.json {out}/replicas/*/cases/*/output/summary.json', shell=True,
                       capture_output=True, text=True).stdout
check(before == after, 'the second run kept the finished cases')
check(json.load(open(out + '.second.json')) == p, 'and wrote the same paper.json')
print('the paper cases and their report' if ok else 'paper: checks failed')
sys.exit(0 if ok else 1)
PY
