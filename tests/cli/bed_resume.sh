#!/usr/bin/env bash
# `bedtwin bed build` stopped by SIGTERM exits 3 with its resume point named, the same command
# continues from it, and the bed equals the uninterrupted build of the same options (REF, the
# cli_bed_build_mini fixture) stone for stone; then `bed compact` the same way.
set -uo pipefail
BIN="$1" CONFIG="$2" REF="$3" OUT="$4"
rm -rf "$OUT"
fail() { echo "FAIL: $*"; exit 1; }
# Two bed.json files: the same stones (positions, orientations) and the same report entry $3.
same_bed() {
  /usr/bin/python3 - "$@" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
ok = a["stones"] == b["stones"] and a["report"][sys.argv[3]] == b["report"][sys.argv[3]]
print(f"{len(a['stones'])} stones and {sys.argv[3]}, resumed vs uninterrupted: {'identical' if ok else 'DIFFERENT'}")
sys.exit(0 if ok else 1)
PY
}
"$BIN" bed build --config "$CONFIG" --cycles 1 --threads 1 --out "$OUT" 2> "$OUT.log" &
pid=$!
for _ in $(seq 1 1200); do [ -f "$OUT/resume/resume.json" ] && break; sleep 0.05; done
[ -f "$OUT/resume/resume.json" ] || fail "no resume point after 60 s"
kill -TERM "$pid"; wait "$pid"; rc=$?
[ $rc -eq 3 ] || fail "SIGTERM: expected exit 3, got $rc ($(tail -2 "$OUT.log"))"
grep -q "resumes from 'under-sleeper layer" "$OUT.log" || fail "the stop does not name its resume point: $(tail -2 "$OUT.log")"
"$BIN" bed build --config "$CONFIG" --cycles 1 --threads 1 --out "$OUT" >> "$OUT.log" 2>&1 || fail "the resumed build failed: $(tail -3 "$OUT.log")"
grep -q "resumed: under-sleeper layer" "$OUT.log" || fail "the second build did not resume"
[ ! -e "$OUT/resume" ] || fail "a finished build left its resume points"
same_bed "$OUT/bed.json" "$REF/bed.json" after_compaction || fail "the resumed bed differs from the uninterrupted one"

# `bed compact` likewise: two more preload cycles on a copy of the bed, stopped after its first
# resume point and continued, against the same two cycles uninterrupted.
rm -rf "$OUT-c1" "$OUT-c2"; cp -r "$REF" "$OUT-c1"; cp -r "$REF" "$OUT-c2"
"$BIN" bed compact "$OUT-c1" --cycles 2 --threads 1 --quiet > /dev/null || fail "the uninterrupted compaction failed"
"$BIN" bed compact "$OUT-c2" --cycles 2 --threads 1 2> "$OUT-c2.log" > /dev/null &
pid=$!
for _ in $(seq 1 1200); do [ -f "$OUT-c2/compact-resume/resume.json" ] && break; sleep 0.05; done
kill -TERM "$pid"; wait "$pid"; rc=$?
[ $rc -eq 3 ] || fail "compaction SIGTERM: expected exit 3, got $rc ($(tail -1 "$OUT-c2.log"))"
"$BIN" bed compact "$OUT-c2" --cycles 2 --threads 1 >> "$OUT-c2.log" 2>&1 || fail "the resumed compaction failed: $(tail -2 "$OUT-c2.log")"
grep -q "resumed: compaction" "$OUT-c2.log" || fail "the second compaction did not resume"
[ ! -e "$OUT-c2/compact-resume" ] || fail "a finished compaction left its resume points"
same_bed "$OUT-c2/bed.json" "$OUT-c1/bed.json" cycle_settlement_mm || fail "the resumed compaction differs from the uninterrupted one"
echo "bed build and bed compact resumed after SIGTERM: the same bed"
