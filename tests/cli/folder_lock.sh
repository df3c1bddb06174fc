#!/usr/bin/env bash
# A folder another process holds is refused at once, naming it, and what it holds is untouched:
# `flock` stands in for a running `bedtwin couple` on OUT.
set -uo pipefail
BIN="$1" SCENE="$2" OUT="$3"
rm -rf "$OUT"
mkdir -p "$OUT/run"
echo "kept" > "$OUT/run/series.csv"
echo '{"stage": "coupled"}' > "$OUT/run/resume.json"  # --fresh would clear it: the lock comes first
flock "$OUT/run/.lock" "$BIN" couple "$SCENE" --out "$OUT/run" --quiet --fresh 2> "$OUT/err.txt"
rc=$?
cat "$OUT/err.txt"
[ $rc -ne 0 ] || { echo "FAIL: ran in a held folder"; exit 1; }
grep -q "another bedtwin process is writing to '$OUT/run'" "$OUT/err.txt" || { echo "FAIL: message"; exit 1; }
[ "$(cat "$OUT/run/series.csv")" = "kept" ] && [ -f "$OUT/run/resume.json" ] || { echo "FAIL: the held folder was changed"; exit 1; }
echo "refused a held folder"
