#!/usr/bin/env bash
# Rails over the three flexible sleepers of the suite's mini bench3 bed (a rail scaled to its
# 0.1 m spacing). The program rests 50 ms, then F4 alone drives the middle sleeper (the study's 4)
# up to 120 N, ending at the peak (2.5 Hz for 0.2 s): sleepers 3 and 5 carry none of the
# actuator's load but what the rails bring them. Over the last fifth of the run each sleeper's
# bed reaction is its load + weight + the rail pads' force on it − the mass-proportional
# damping's pull on a sinking sleeper (α m v̄, v̄ its mean sinking rate there) within 0.5 %; the
# pads' forces on the three add up to the rails' weight within 1 %; the neighbours each take more
# than a tenth of the load.
# A hanging sleeper: the same with sleeper 4 placed 0.5 mm above where its rigid box stood. Over
# the last 10 ms of the rest the rails hold more than 40 % of its weight (without the gap they
# press on it with their own), its reaction + their pull − the damping's pull on it as it sinks
# (α m v̄, as above) is its weight within 1 %; under the load its
# neighbours take more than 10 % more through the rails than without the gap, and it sinks more.
# Refused: rails on a bed of one sleeper, an unknown rails key, a pad too stiff for the MFBD step,
# gaps without rails, gaps that do not match the flexible sleepers.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4"
rm -rf "$OUT"; mkdir -p "$OUT"
/usr/bin/python3 - "$SCENE" "$BEDS" "$OUT" <<'PY'
import json, sys
scene, beds, out = sys.argv[1:4]
d = json.load(open(scene))
d['bed'] = {'saved': beds + '/mini-bench3', 'sleepers': [2, 1, 3]}
d['sleeper']['pad']['model'] = 'springs'
d['load'] = {'plate_half_length': d['load']['plate_half_length']}
d['loading'] = {'stages': [{'type': 'rest', 'duration_s': 0.05},
                           {'type': 'cyclic', 'amplitude_kN': 0.12, 'frequency_Hz': 2.5, 'duration_s': 0.2, 'actuators': ['F4']}]}
del d['coupling']['steps']
d['output'] = {'every': 40, 'vtu': False}
d['rails'] = {'section': {'youngs_modulus': 2e11, 'inertia': 3e-9, 'mass_per_m': 1.0}, 'pad': {'stiffness': 1e6, 'damping': 500.0}}
json.dump(d, open(out + '/rails.json', 'w'))
hang = json.loads(json.dumps(d)); hang['bed']['gaps'] = [0.0005, 0.0, 0.0]
json.dump(hang, open(out + '/hang.json', 'w'))
bad = json.loads(json.dumps(hang)); del bad['rails']
json.dump(bad, open(out + '/norails.json', 'w'))
bad = json.loads(json.dumps(hang)); bad['bed']['gaps'] = [0.0005]
json.dump(bad, open(out + '/gaps.json', 'w'))
bad = json.loads(json.dumps(d)); bad['rails']['gauge'] = 1.435
json.dump(bad, open(out + '/unknown.json', 'w'))
bad = json.loads(json.dumps(d)); bad['rails']['pad']['stiffness'] = 1e12
json.dump(bad, open(out + '/stiff.json', 'w'))
one = json.load(open(scene)); one['bed']['saved'] = beds + '/mini-bed'; one['rails'] = {}
json.dump(one, open(out + '/one.json', 'w'))
PY
for bad in unknown:rails.gauge stiff:rails.pad.stiffness one:rails norails:bed.gaps gaps:bed.gaps; do
  name="${bad%%:*}" key="${bad#*:}"
  if "$BIN" couple "$OUT/$name.json" --out "$OUT/$name" --quiet > "$OUT/$name.out" 2>&1; then echo "FAIL $name ran"; exit 1; fi
  grep -q "'$key'\|$key:" "$OUT/$name.out" || { cat "$OUT/$name.out"; echo "FAIL the refusal does not name $key"; exit 1; }
  echo "ok   refused: $(cat "$OUT/$name.out")"
done
"$BIN" couple "$OUT/hang.json" --out "$OUT/hang" --threads 1 --quiet --json > "$OUT/hang.out" &
hang=$!
"$BIN" couple "$OUT/rails.json" --out "$OUT/rails" --threads 1 --quiet --json > "$OUT/rails.out"
wait $hang
/usr/bin/python3 - "$OUT" <<'PY'
import csv, json, sys
out = sys.argv[1]
s = json.load(open(f'{out}/rails.out'))
scene = json.load(open(f'{out}/rails.json'))
alpha = scene['sleeper']['damping']['rayleigh_alpha']
rows = list(csv.DictReader(open(f'{out}/rails/series.csv')))
tail = rows[len(rows) - len(rows) // 5:]
m = s['sleeper_mass_kg']
load_peak = float(tail[-1]['actuator_load_N'])
ok = s['rails'] is not None and s['rails']['rails'] == 2 and [x['sleeper'] for x in s['rails']['seats_on']] == [3, 4, 5]
ok = ok and abs(load_peak - 120.0) < 0.01
print(f"{'ok  ' if ok else 'FAIL'} rails: {s['rails']['rails']} over sleepers {[x['sleeper'] for x in s['rails']['seats_on']]}, "
      f"{s['rails']['elements']} elements, {s['rails']['mass_kg']:.3f} kg; load at the end {load_peak:.3f} N")
seats = 0.0
for p in ('', 'sleeper3_', 'sleeper5_'):
    col = {'reaction': 'bed_reaction_N', 'load': 'actuator_load_N', 'seat': 'rail_seat_force_N', 'settle': 'sleeper_settlement_m'} if not p else \
          {'reaction': p + 'reaction_N', 'load': p + 'load_N', 'seat': p + 'rail_seat_force_N', 'settle': p + 'settlement_m'}
    v = (float(tail[-1][col['settle']]) - float(tail[0][col['settle']])) / (float(tail[-1]['time_s']) - float(tail[0]['time_s']))
    mean = lambda c: sum(float(r[col[c]]) for r in tail) / len(tail)
    expected = mean('load') + m * 9.81 + mean('seat') - alpha * m * v
    without = mean('load') + m * 9.81
    err = (mean('reaction') - expected) / expected
    good = abs(err) < 0.005
    ok = ok and good
    seats += float(rows[-1][col['seat']])
    name = p.rstrip('_') or 'sleeper4'
    print(f"{'ok  ' if good else 'FAIL'} {name}: reaction {mean('reaction'):.3f} N against load {mean('load'):.3f} + weight {m * 9.81:.3f} "
          f"+ rail pads {mean('seat'):.3f} - damping {alpha * m * v:.3f} N ({100 * err:+.3f} %; without the rails' share {100 * (mean('reaction') - without) / without:+.1f} %)")
    if p:
        share = (float(tail[-1][col['seat']]) - s['rails']['mass_kg'] * 9.81 / 3) / load_peak
        good = share > 0.1
        ok = ok and good
        print(f"{'ok  ' if good else 'FAIL'} {name} carries {100 * share:.1f} % of F4's load through the rails")
weight = s['rails']['mass_kg'] * 9.81
good = abs(seats - weight) < 0.01 * weight
ok = ok and good
print(f"{'ok  ' if good else 'FAIL'} the pads' forces on the three sleepers add up to {seats:.4f} N, the rails' weight {weight:.4f} N")
# The hanging sleeper against the same run without its gap.
h = json.load(open(f'{out}/hang.out'))
hrows = list(csv.DictReader(open(f'{out}/hang/series.csv')))
W = m * 9.81
# Over the last 10 ms of the rest, so that the sleeper's own rocking on the stones (its m a, which a
# single sample carries: 1.7 % of its weight on one packing) averages out.
window = [r for r in hrows if 0.04 < float(r['time_s']) <= 0.05]
rest = window[-1]
rest0 = [r for r in rows if float(r['time_s']) <= 0.05][-1]
held = -sum(float(r['rail_seat_force_N']) for r in window) / len(window) / W
# The sleeper still sinks there (about 0.5 mm/s on the suite's bed, 2026-12-25): the mass-proportional
# damping's pull, 1.5 % of its weight at that rate, is part of the balance.
v_sink = (float(window[-1]['sleeper_settlement_m']) - float(window[0]['sleeper_settlement_m'])) / \
         (float(window[-1]['time_s']) - float(window[0]['time_s']))
damp = alpha * m * v_sink
balance = (sum(float(r['bed_reaction_N']) - float(r['rail_seat_force_N']) for r in window) / len(window) + damp) / W - 1
good = h['sleepers'][0]['hanging_gap_m'] == 0.0005 and held > 0.4 and abs(balance) < 0.01 and float(rest0['rail_seat_force_N']) > 0
ok = ok and good
print(f"{'ok  ' if good else 'FAIL'} hanging 0.5 mm, {len(window)} samples to t = {float(rest['time_s']):.3f} s: the rails hold {100 * held:.1f} % of its weight "
      f"(without the gap they press on it with {float(rest0['rail_seat_force_N']):.3f} N), reaction {float(rest['bed_reaction_N']):.3f} N "
      f"+ their pull - damping {damp:.3f} N = its weight {100 * balance:+.3f} %, sunk {1e3 * float(rest['sleeper_settlement_m']):.4f} mm, {rest['sleeper_contacts']} contacts")
more = [float(hrows[-1][c]) / float(rows[-1][c]) - 1 for c in ('sleeper3_rail_seat_force_N', 'sleeper5_rail_seat_force_N')]
sink = (float(hrows[-1]['sleeper_settlement_m']) - float(rows[-1]['sleeper_settlement_m']))
good = min(more) > 0.1 and sink > 0
ok = ok and good
print(f"{'ok  ' if good else 'FAIL'} under 120 N the neighbours take {100 * more[0]:+.1f} % / {100 * more[1]:+.1f} % through the rails "
      f"({float(hrows[-1]['sleeper3_rail_seat_force_N']):.2f} / {float(hrows[-1]['sleeper5_rail_seat_force_N']):.2f} N against "
      f"{float(rows[-1]['sleeper3_rail_seat_force_N']):.2f} / {float(rows[-1]['sleeper5_rail_seat_force_N']):.2f} N), "
      f"the hanging sleeper sinks {1e3 * sink:+.4f} mm more than without its gap; sleepers 3 / 5 settle "
      f"{1e3 * float(hrows[-1]['sleeper3_settlement_m']):.3f} / {1e3 * float(hrows[-1]['sleeper5_settlement_m']):.3f} mm against "
      f"{1e3 * float(rows[-1]['sleeper3_settlement_m']):.3f} / {1e3 * float(rows[-1]['sleeper5_settlement_m']):.3f} mm")
print("the rails carry the load between the sleepers" if ok else "rails: checks failed")
sys.exit(0 if ok else 1)
PY
