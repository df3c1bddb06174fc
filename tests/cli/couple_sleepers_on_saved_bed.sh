#!/usr/bin/env bash
# Three flexible sleepers on a saved bed (the suite's mini bench3 bed: three sleepers, full width),
# stepped together on one DEM system, each with the study's sprung pad, loaded statically: the
# main one (bed.sleepers[0], the study's sleeper 4) in the series' main columns, sleepers 3 and 5
# in their own. Over the last fifth of the run each bed reaction is its sleeper's load plus
# weight within 1 %, without chatter (median change from sample to sample under 0.5 % of it), and
# each sleeper's interface works agree within 5 %; the summary lists the three, main first.
# A bed.sleepers that names a sleeper twice, or one the bed has not, is refused naming the entry.
# Under a program the series is the same on one and two threads.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4"
rm -rf "$OUT"; mkdir -p "$OUT"
/usr/bin/python3 - "$SCENE" "$BEDS" "$OUT" <<'PY'
import json, sys
scene, beds, out = sys.argv[1:4]
d = json.load(open(scene))
d['bed'] = {'saved': beds + '/mini-bench3', 'sleepers': [2, 1, 3]}
d['sleeper']['mesh'] = [8, 2, 2]
d['sleeper']['pad']['model'] = 'springs'
d['load']['A0'] = 120.0  # the whole sleeper's (the bed is full width)
json.dump(d, open(out + '/three.json', 'w'))
prog = json.loads(json.dumps(d))
prog['load'] = {'plate_half_length': d['load']['plate_half_length']}
prog['loading'] = {'stages': [{'type': 'cyclic', 'amplitude_kN': 0.12, 'frequency_Hz': 20, 'cycles': 1, 'actuators': ['F3', 'F4']}]}
del prog['coupling']['steps']
prog['output'] = {'every': 20, 'vtu': False}
json.dump(prog, open(out + '/program.json', 'w'))
vtu = json.loads(json.dumps(d))
vtu['coupling']['steps'] = 200
vtu['output'] = {'every': 100, 'vtu': True}
json.dump(vtu, open(out + '/vtu.json', 'w'))
for name, value in (('twice', [2, 2]), ('beyond', [2, 4])):
    d['bed']['sleepers'] = value
    json.dump(d, open(out + f'/{name}.json', 'w'))
PY
for bad in twice beyond; do
  if "$BIN" couple "$OUT/$bad.json" --out "$OUT/$bad" --quiet > "$OUT/$bad.out" 2>&1; then echo "FAIL bed.sleepers $bad ran"; exit 1; fi
  grep -q "bed.sleepers\[1\]" "$OUT/$bad.out" || { cat "$OUT/$bad.out"; echo "FAIL the refusal does not name bed.sleepers[1]"; exit 1; }
  echo "ok   refused: $(cat "$OUT/$bad.out")"
done
# With VTU output each sleeper has its own collection, every frame of it written.
"$BIN" couple "$OUT/vtu.json" --out "$OUT/vtu" --threads 1 --quiet > /dev/null
for pvd in sleeper.pvd sleeper3.pvd sleeper5.pvd; do
  frames=$(grep -o 'file="[^"]*"' "$OUT/vtu/$pvd" | cut -d'"' -f2)
  [ "$(echo "$frames" | wc -w)" -eq 3 ] || { echo "FAIL $pvd lists $(echo "$frames" | wc -w) frames, not 3"; exit 1; }
  for f in $frames; do [ -s "$OUT/vtu/$f" ] || { echo "FAIL $pvd names $f, which is missing"; exit 1; }; done
done
echo "ok   sleeper.pvd, sleeper3.pvd and sleeper5.pvd, 3 frames each"
# A program driving F3 and F4 (Eq. 11 phases 0 and -90 degrees): each sleeper's load column is its
# own actuator's force at every sample, and sleeper 5, whose actuator the program leaves off, carries none.
"$BIN" couple "$OUT/program.json" --out "$OUT/program" --threads 1 --quiet --json > "$OUT/program.out"
# The same on two threads: the same series, byte for byte.
OMP_NUM_THREADS=2 "$BIN" couple "$OUT/program.json" --out "$OUT/program-2" --threads 2 --quiet > /dev/null
cmp -s "$OUT/program/series.csv" "$OUT/program-2/series.csv" || { echo "FAIL the series on two threads differs from one thread's"; exit 1; }
echo "ok   one and two threads: the same series"
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, math, sys
out = sys.argv[1]
s = json.load(open(f'{out}/program.out'))
rows = list(csv.DictReader(open(f'{out}/program/series.csv')))
def f(t, phase):  # the model's load: the whole of Eq. 11 (full width), one cycle at 20 Hz, its end held
    return 60.0 * (math.sin(2 * math.pi * 20 * min(t, 0.05) + phase) + 1)  # over the last step's overshoot
worst = max(max(abs(float(r['sleeper3_load_N']) - f(float(r['time_s']), 0.0)), abs(float(r['actuator_load_N']) - f(float(r['time_s']), -math.pi / 2)),
                abs(float(r['sleeper5_load_N']))) for r in rows)
acts = [x['actuator'] for x in s['sleepers']]
ok = worst < 1e-9 and acts == ['F4', 'F3', None] and len(rows) > 10
print(f"{'ok  ' if ok else 'FAIL'} program: loads of sleepers 4, 3, 5 follow F4, F3 and nothing within {worst:.2g} N over {len(rows)} rows; actuators {acts}")
sys.exit(0 if ok else 1)
PY
OMP_NUM_THREADS=1 "$BIN" couple "$OUT/three.json" --out "$OUT/three" --threads 1 --quiet --json > "$OUT/three.out"
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, statistics, sys
out = sys.argv[1]
s = json.load(open(f'{out}/three.out'))
rows = list(csv.DictReader(open(f'{out}/three/series.csv')))
tail = rows[len(rows) - len(rows) // 5:]
ok = [x['sleeper'] for x in s['sleepers']] == [4, 3, 5] and s['load_share'] == 1.0
print(f"{'ok  ' if ok else 'FAIL'} sleepers {[x['sleeper'] for x in s['sleepers']]}, load share {s['load_share']}")
mass = s['sleeper_mass_kg']
for entry in s['sleepers']:
    prefix = '' if entry['main'] else f"sleeper{entry['sleeper']}_"
    col = (lambda c: c) if entry['main'] else (lambda c, p=prefix: p + {'bed_reaction_N': 'reaction_N', 'actuator_load_N': 'load_N'}[c])
    r = [float(x[col('bed_reaction_N')]) for x in tail]
    load = float(tail[-1][col('actuator_load_N')])
    expected = load + mass * 9.81
    mean = sum(r) / len(r)
    chatter = statistics.median(abs(a - b) for a, b in zip(r[1:], r[:-1])) / expected
    wd, wf = entry['interface_work_dem_J'], entry['interface_work_fe_J']
    good = abs(mean - expected) < 0.01 * expected and chatter < 0.005 and abs(wd - wf) < 0.05 * abs(wd) and abs(load - 120.0) < 1e-3 * 120.0
    ok = ok and good
    print(f"{'ok  ' if good else 'FAIL'} sleeper {entry['sleeper']}: reaction {mean:.3f} N vs load {load:.3f} N + weight {mass * 9.81:.3f} N "
          f"({100 * (mean - expected) / expected:+.3f} %), median change {100 * chatter:.3f} %, works DEM {wd:.5g} J / MFBD {wf:.5g} J, "
          f"settlement {1e3 * entry['final_settlement_m']:.4f} mm")
print("three flexible sleepers on the saved bed carry their loads" if ok else "three flexible sleepers: checks failed")
sys.exit(0 if ok else 1)
PY
