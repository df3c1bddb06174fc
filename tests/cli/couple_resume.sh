#!/usr/bin/env bash
# `bedtwin couple` stopped by SIGTERM saves its state and exits 3; the same command continues,
# and the series equal the uninterrupted run's byte for byte. Stopped once early (in the bed's
# settling, or just after it) and once in the coupled steps.
set -uo pipefail
BIN="$1" SCENE="$2" OUT="$3"
rm -rf "$OUT"; mkdir -p "$OUT"
export OMP_NUM_THREADS=2
fail() { echo "FAIL: $*"; exit 1; }
"$BIN" couple "$SCENE" --out "$OUT/ref" --quiet > /dev/null || fail "the uninterrupted run failed"
run() { "$BIN" couple "$SCENE" --out "$OUT/run" --quiet > /dev/null 2>> "$OUT/run.log"; }
"$BIN" couple "$SCENE" --out "$OUT/run" --quiet > /dev/null 2>> "$OUT/run.log" & pid=$!
sleep 0.5; kill -TERM "$pid"; wait "$pid"; rc1=$?
[ $rc1 -eq 3 ] || fail "first stop: expected exit 3, got $rc1 ($(tail -1 "$OUT/run.log"))"
# Rows the first run left (its saved state's); the second is stopped once it has written two
# more (the tiny scene: the header, step 0 and step 500 of 2000).
rows0=$( (wc -l < "$OUT/run/series.csv") 2>/dev/null || echo 0)
[ "$rows0" -ge 1 ] || rows0=1
"$BIN" couple "$SCENE" --out "$OUT/run" --quiet > /dev/null 2>> "$OUT/run.log" & pid=$!
rows=0
for _ in $(seq 1 600); do
  rows=$( (wc -l < "$OUT/run/series.csv") 2>/dev/null || echo 0)
  [ "$rows" -ge $((rows0 + 2)) ] && break
  sleep 0.05
done
kill -TERM "$pid"; wait "$pid"; rc2=$?
[ $rc2 -eq 3 ] || fail "second stop: expected exit 3, got $rc2 ($(tail -1 "$OUT/run.log"))"
grep -q "saved (coupling step" "$OUT/run.log" || fail "no stop in the coupled steps: $(cat "$OUT/run.log")"
run || fail "the resumed run failed: $(tail -2 "$OUT/run.log")"
[ ! -e "$OUT/run/resume.json" ] || fail "a finished run left its resume state"
cmp -s "$OUT/ref/series.csv" "$OUT/run/series.csv" || fail "series.csv differs from the uninterrupted run's"
# The summary names the one build that computed every part of the run, and does not warn of others.
build=$("$BIN" --version | awk '{print $2}')
[ -n "$build" ] || fail "bedtwin --version printed no build id"
tr -d ' \n' < "$OUT/run/summary.json" | grep -q "\"builds\":\[\"$build\"\]" ||
  fail "the resumed run's summary does not name its one build $build: $(grep -A3 '"builds"' "$OUT/run/summary.json")"
! grep -q "resumed by another build" "$OUT/run/summary.json" || fail "the summary warns of another build"
echo "$(wc -l < "$OUT/ref/series.csv") rows; stops: $(grep -o 'saved ([^)]*)' "$OUT/run.log" | tr '\n' ' ')"
echo "coupled run resumed twice: the same series"
