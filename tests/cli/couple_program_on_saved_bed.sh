#!/usr/bin/env bash
# A bench loading program drives the flexible sleeper on the suite's saved mini bed (the slice's
# sleeper 4, half width, sprung pad): F4 = ½A0[sin(2πft − π/2) + 1] at 10 Hz for two cycles.
# The series' load is the model's half of Eq. 11 at every sample (to 1e-9) until the program
# ends, zero after; its mean over the whole cycles A0/4; over the second cycle the bed carries that mean plus the sleeper's weight
# within 5 %; the interface works agree within 5 %; the monitoring points 2, 3, 4 sit 10, 40,
# 70 mm below the sleeper (the study's 50, 200, 350 mm on a 70 mm layer), and the ballast under
# the sleeper (point 2) moves more than at the base (point 4). A program that does not drive F4
# is refused naming the field.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4"
rm -rf "$OUT"; mkdir -p "$OUT"
/usr/bin/python3 - "$SCENE" "$BEDS" "$OUT" <<'PY'
import json, sys
scene, beds, out = sys.argv[1:4]
d = json.load(open(scene))
d['bed']['saved'] = beds + '/' + d['bed']['saved']
d['sleeper']['pad']['model'] = 'springs'
d['load'] = {'plate_half_length': d['load']['plate_half_length']}
d['loading'] = {'stages': [{'type': 'cyclic', 'amplitude_kN': 0.12, 'frequency_Hz': 10, 'cycles': 2, 'actuators': ['F4']}]}
del d['coupling']['steps']
d['output'] = {'every': 25, 'vtu': False}
json.dump(d, open(out + '/program.json', 'w'))
d['loading']['stages'][0]['actuators'] = ['F3', 'F5']
json.dump(d, open(out + '/no-f4.json', 'w'))
PY
OMP_NUM_THREADS=1 "$BIN" couple "$OUT/program.json" --out "$OUT/run" --threads 1 --quiet --json > "$OUT/run.out"
if "$BIN" couple "$OUT/no-f4.json" --out "$OUT/never" --quiet > "$OUT/no-f4.out" 2>&1; then echo "FAIL a program without F4 ran"; exit 1; fi
grep -q "loading.stages\[0\].actuators: does not drive F4" "$OUT/no-f4.out" || { cat "$OUT/no-f4.out"; echo "FAIL the refusal does not name the field"; exit 1; }
echo "ok   refused: $(cat "$OUT/no-f4.out")"
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, math, sys
out = sys.argv[1]
s = json.load(open(out + '/run.out'))
rows = list(csv.DictReader(open(out + '/run/series.csv')))
A0, f = 120.0, 10.0
ok = True
def check(good, text):
    global ok
    ok = ok and good
    print(('ok   ' if good else 'FAIL ') + text)
t = [float(r['time_s']) for r in rows]
load = [float(r['actuator_load_N']) for r in rows]
worst = max(abs(l - 0.5 * 0.5 * A0 * (math.sin(2 * math.pi * f * x - math.pi / 2) + 1)) for x, l in zip(t, load) if x < 0.2)
check(worst < 1e-9 * A0, f'the load follows Eq. 11 on the half sleeper until the program ends (largest difference {worst:.2e} N)')
end = 0.5 * 0.5 * A0 * (math.sin(2 * math.pi * f * 0.2 - math.pi / 2) + 1)  # F4 at its trough as the program ends
check(abs(load[-1] - end) < 1e-9 * A0 and t[-1] >= 0.2, f'and holds its last value over the last step ({load[-1]} N at {t[-1]:.6f} s)')
check(abs(s['sim_time_s'] - 0.2) < 2 * s['fe_dt_s'], f"the program's length is the run's: {s['sim_time_s']:.6f} s")
mean_load = sum(load[1:]) / len(load[1:])
check(abs(mean_load - A0 / 4) < 0.01 * A0 / 4, f'mean load {mean_load:.3f} N against A0/4 = {A0 / 4:.3f} N')
second = [r for r in rows if float(r['time_s']) > 0.1]
reaction = sum(float(r['bed_reaction_N']) for r in second) / len(second)
expected = sum(float(r['actuator_load_N']) for r in second) / len(second) + 9.81 * s['sleeper_mass_kg']
check(abs(reaction - expected) < 0.05 * expected, f'second cycle: the bed carries {reaction:.3f} N against load + weight {expected:.3f} N ({100 * (reaction / expected - 1):+.2f} %)')
check(s['interface_work_mismatch'] < 0.05, f"interface works {s['interface_work_dem_J']:.5g} / {s['interface_work_fe_J']:.5g} J (mismatch {100 * s['interface_work_mismatch']:.2f} %)")
pts = {p['point']: p for p in s['points']}
depths = {k: round(1e3 * p['depth_m'], 6) for k, p in pts.items()}
check(depths == {'2': 10.0, '3': 40.0, '4': 70.0}, f'points at {depths} mm below the sleeper')
check(all(p['stones'] >= 3 for p in pts.values()) and all(f'point{k}_acceleration_m/s^2' in rows[0] for k in pts), 'each point has its stones and its columns')
check(pts['2']['max_displacement_m'] > pts['4']['max_displacement_m'],
      f"point 2 moves more than point 4: {1e3 * pts['2']['max_displacement_m']:.4f} against {1e3 * pts['4']['max_displacement_m']:.4f} mm")
check(s['program']['stages'][0]['amplitude_kN'] == 0.12, 'the summary carries the resolved program')
print('the loading program drives the flexible sleeper on the saved bed' if ok else 'program on the saved bed: checks failed')
sys.exit(0 if ok else 1)
PY
