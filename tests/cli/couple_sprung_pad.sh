#!/usr/bin/env bash
# The coupled scene with the study's pad joint (pad model "springs") against the bonded hex8
# pad of the same scene: the pad layer gets its own interface nodes ((nx+1)(ny+1) more), the
# sleeper weighs the same, and at the end of the run (the sleeper landed and loaded) it has
# settled the same within 2 % (both pads are 80 kN/mm).
set -euo pipefail
BIN="$1" SCENE="$2" OUT="$3"
mkdir -p "$OUT"
/usr/bin/python3 -c "
import json
d = json.load(open('$SCENE')); d['sleeper']['pad']['model'] = 'springs'; d['output']['vtu'] = False
json.dump(d, open('$OUT/springs.json', 'w'))
d['sleeper']['pad']['model'] = 'hex8'
json.dump(d, open('$OUT/hex8.json', 'w'))"
"$BIN" couple "$OUT/hex8.json" --out "$OUT/hex8" --quiet --json > "$OUT/hex8.out"
"$BIN" couple "$OUT/springs.json" --out "$OUT/springs" --quiet --json > "$OUT/springs.out"
/usr/bin/python3 - "$OUT" "$SCENE" <<'PY'
import json, sys
out, scene = sys.argv[1], sys.argv[2]
h = json.load(open(out + '/hex8.out')); s = json.load(open(out + '/springs.out'))
nx, ny, nz = json.load(open(scene))['sleeper']['mesh']
extra = s['fe_nodes'] - h['fe_nodes']
ok = True
def check(cond, what):
    global ok
    print(('ok   ' if cond else 'FAIL ') + what)
    ok = ok and cond
check(extra == (nx + 1) * (ny + 1), f"interface nodes copied: {extra} (expected {(nx + 1) * (ny + 1)})")
check(s['fe_elements'] == h['fe_elements'], f"same elements: {s['fe_elements']}")
check(abs(s['sleeper_mass_kg'] - h['sleeper_mass_kg']) < 1e-9 * h['sleeper_mass_kg'], f"mass {s['sleeper_mass_kg']:.4f} kg vs {h['sleeper_mass_kg']:.4f} kg")
rel = abs(s['final_settlement_m'] - h['final_settlement_m']) / h['final_settlement_m']
check(rel < 0.02, f"settlement {1e3 * s['final_settlement_m']:.4f} mm vs {1e3 * h['final_settlement_m']:.4f} mm ({100 * rel:.2f} %)")
print("sprung pad agrees with the bonded pad" if ok else "sprung pad disagrees")
sys.exit(0 if ok else 1)
PY
