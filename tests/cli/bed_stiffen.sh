#!/usr/bin/env bash
# `bedtwin bed stiffen`: the suite's mini bed (0.1 GPa stones) ramped to 1 GPa and saved beside.
# The saved bed reloads from its checkpoint at the new modulus; its step is the old one × √(1/10)
# (the Rayleigh step at the same fraction); the packing dilates only slightly (the overlaps
# shrink, the stones do not rearrange) and lifts the sleeper by a fraction of a millimetre;
# the stones come to rest. The same modulus again, or a ramp too short for its stages, is refused
# with the reason and the bed untouched.
set -uo pipefail
BIN="$1" BED="$2" OUT="$3"
rm -rf "$OUT"
mkdir -p "$(dirname "$OUT")"
fail() { echo "FAIL: $*"; exit 1; }
"$BIN" bed stiffen "$BED" --modulus 1e9 --ramp 0.02 --stages 10 --settle 0.05 --threads 1 --quiet --json --out "$OUT" > "$OUT.json" 2> "$OUT.log" \
  || fail "stiffen failed: $(tail -3 "$OUT.log")"
"$BIN" bed info "$OUT" > "$OUT.info" 2>&1 || fail "the stiffened bed does not reload: $(tail -3 "$OUT.info")"
grep -q "reloaded from the checkpoint" "$OUT.info" || fail "bed info: $(tail -3 "$OUT.info")"
/usr/bin/python3 - "$BED/bed.json" "$OUT/bed.json" <<'PY' || exit 1
import json, math, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
ea, eb = a["options"]["ballast"]["youngs_modulus_Pa"], b["options"]["ballast"]["youngs_modulus_Pa"]
ok = True
def check(cond, what):
    global ok
    print(("ok   " if cond else "FAIL ") + what)
    ok = ok and cond
check(ea == 1e8 and eb == 1e9, f"modulus {ea:g} -> {eb:g} Pa")
ratio = b["time_step_s"] / a["time_step_s"]
check(abs(ratio - math.sqrt(0.1)) < 1e-12, f"time step ratio {ratio:.15f} (√0.1 = {math.sqrt(0.1):.15f})")
check(b["report"]["time_step_s"] == b["time_step_s"], "the report states the new step")
st = b["report"]["stiffening"]
check(len(st) == 1 and st[0]["from_Pa"] == 1e8 and st[0]["to_Pa"] == 1e9, "one stiffening record, 0.1 -> 1 GPa")
rise = st[0]["sleeper_rise_mm"]
check(0.0 < rise < 1.0, f"the sleeper rises {rise:.4f} mm (overlaps × 10^(-2/3), 0 < rise < 1 mm)")
va, vb = st[0]["void_ratio_spheres"]
# The packing dilates by its overlaps only: the sleeper's rise over the 30 mm layer is ~1 %.
check(0.0 < vb - va < 0.03, f"void ratio of the sphere model {va:.4f} -> {vb:.4f} (dilates, by less than 0.03)")
check(st[0]["kinetic_J_per_stone"] < 1e-5, f"kinetic energy left {st[0]['kinetic_J_per_stone']:.3g} J per stone (< 1e-5)")
check(b["report"]["sleeper_contacts"] > 0, f"{b['report']['sleeper_contacts']:.0f} ballast contacts on the sleeper")
check(a["stones"] != b["stones"] and len(a["stones"]) == len(b["stones"]), f"the same {len(b['stones'])} stones, moved")
sys.exit(0 if ok else 1)
PY
before=$(sha256sum "$OUT/bed.json" | cut -d' ' -f1)
"$BIN" bed stiffen "$OUT" --modulus 1e9 --threads 1 --quiet > "$OUT.again" 2>&1 && fail "the same modulus again was accepted"
grep -q "already have 1.000 GPa" "$OUT.again" || fail "the refusal does not name the modulus: $(cat "$OUT.again")"
"$BIN" bed stiffen "$OUT" --modulus 2e9 --ramp 1e-4 --stages 1000 --threads 1 --quiet > "$OUT.jump" 2>&1 && fail "a ramp of sub-step stages was accepted"
grep -q "under 10 steps" "$OUT.jump" || fail "the refusal of a one-jump ramp does not say why: $(cat "$OUT.jump")"
[ "$(sha256sum "$OUT/bed.json" | cut -d' ' -f1)" = "$before" ] || fail "a refused stiffening changed the bed"
echo "the stiffened bed reloads at its new modulus"
