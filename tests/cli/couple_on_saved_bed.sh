#!/usr/bin/env bash
# A flexible sleeper on a saved clump bed (the suite's mini bed, half width): the rigid sleeper
# is replaced by a half FE sleeper of the same box and mass, loaded statically, with no pad, a
# bonded hex8 pad and the study's sprung pad (1.2 kN/mm: the 80 kN/mm pad's bedding modulus on
# the small sleeper; 11 mm). Over the last fifth of the run the bed carries the model's share of
# the load plus the sleeper's weight within 1 %, without chatter (the median change from one
# sample to the next under 0.5 % of the load; the bed still creeps and a stone may slip, which
# the largest change shows) and the interface works agree within 5 %; a pad lets the sleeper
# settle more; the stones in a padded sleeper's way are set aside (none without a pad, at most
# 1 % of the bed with one). A sprung pad meshed 32 × 8 (6.25 × 7.5 mm elements under stones of
# 14.9 mm median size; two steps) has a warning in its summary, printed once as the run sets up:
# pads this fine chattered (docs/paper.md "The pad's mesh"); 8 × 2 has none.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4"
rm -rf "$OUT"; mkdir -p "$OUT"
for model in none hex8 springs; do
  /usr/bin/python3 -c "
import json
d = json.load(open('$SCENE')); d['sleeper']['pad']['model'] = '$model'; d['bed']['saved'] = '$BEDS/' + d['bed']['saved']
json.dump(d, open('$OUT/$model.json', 'w'))"
  (OMP_NUM_THREADS=1 "$BIN" couple "$OUT/$model.json" --out "$OUT/$model" --threads 1 --quiet --json > "$OUT/$model.out")
done
/usr/bin/python3 -c "
import json
d = json.load(open('$OUT/springs.json')); d['sleeper']['mesh'] = [32, 8, 2]; d['coupling']['steps'] = 2
json.dump(d, open('$OUT/fine.json', 'w'))"
(OMP_NUM_THREADS=1 "$BIN" couple "$OUT/fine.json" --out "$OUT/fine" --threads 1 --json > "$OUT/fine.out" 2> "$OUT/fine.err")
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, statistics, sys
out = sys.argv[1]
ok = True
settle = {}
for model in ['none', 'hex8', 'springs']:
    s = json.load(open(f'{out}/{model}.out'))
    rows = list(csv.DictReader(open(f'{out}/{model}/series.csv')))
    tail = rows[len(rows) - len(rows) // 5:]
    r = [float(x['bed_reaction_N']) for x in tail]
    load = float(tail[-1]['actuator_load_N'])
    expected = load + s['sleeper_mass_kg'] * 9.81
    mean = sum(r) / len(r)
    steps = [abs(a - b) for a, b in zip(r[1:], r[:-1])]
    chatter = statistics.median(steps) / expected
    wd, wf = s['interface_work_dem_J'], s['interface_work_fe_J']
    settle[model] = float(tail[-1]['sleeper_settlement_m'])
    good = abs(mean - expected) < 0.01 * expected and chatter < 0.005 and abs(wd - wf) < 0.05 * abs(wd) and s['load_share'] == 0.5
    ok = ok and good
    print(f"{'ok  ' if good else 'FAIL'} pad {model}: reaction {mean:.3f} N vs load {load:.3f} N + weight {s['sleeper_mass_kg'] * 9.81:.3f} N "
          f"({100 * (mean - expected) / expected:+.3f} %), median change {100 * chatter:.3f} % (largest {100 * max(steps) / expected:.1f} %), works DEM {wd:.5g} J / MFBD {wf:.5g} J, "
          f"settlement {1e3 * settle[model]:.4f} mm")
aside = {m: json.load(open(f'{out}/{m}.out'))['stones_set_aside'] for m in ['none', 'hex8', 'springs']}
# The sleeper without a pad stands where the rigid one stood: no stone is in its way. A pad
# raises it by 11 mm into what rests at the rigid sleeper's top edge: never more than 1 % of the
# bed is set aside. How many depends on the packing: one on an earlier deposit of the mini bed,
# none on the present one, where no stone rests there (tried up to a 50 mm pad); the
# three-sleeper runs on the bench3 bed set one aside (couple_sleepers_on_saved_bed.sh, not checked).
bodies = json.load(open(f'{out}/none.out'))['bodies']
good = aside['none'] == 0 and all(aside[m] <= 0.01 * bodies for m in ['hex8', 'springs'])
ok = ok and good
print(f"{'ok  ' if good else 'FAIL'} stones set aside: {aside} of {bodies}")
for model in ['hex8', 'springs']:
    good = settle[model] > settle['none']
    ok = ok and good
    print(f"{'ok  ' if good else 'FAIL'} the {model} pad settles more than no pad")
fine = [w for w in json.load(open(f'{out}/fine.out'))['warnings'] if "sprung pad's elements" in w]
coarse = [w for w in json.load(open(f'{out}/springs.out'))['warnings'] if "sprung pad's elements" in w]
err = open(f'{out}/fine.err').read().splitlines()
told = [k for k, l in enumerate(err) if "sprung pad's elements" in l]  # printed once, before the run's progress
steps = [k for k, l in enumerate(err) if l.startswith('coupled ')]
good = len(fine) == 1 and '6.25 × 7.5 mm' in fine[0] and '14.9 mm' in fine[0] and not coarse and len(told) == 1 and steps and told[0] < steps[0]
ok = ok and good
print(f"{'ok  ' if good else 'FAIL'} the 32 x 8 sprung pad is warned of: {fine}; the 8 x 2 one is not: {coarse}")
print("flexible sleeper on the saved bed carries its load" if ok else "flexible sleeper on the saved bed: checks failed")
sys.exit(0 if ok else 1)
PY
