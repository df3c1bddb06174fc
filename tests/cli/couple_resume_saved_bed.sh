#!/usr/bin/env bash
# A coupled run on a saved bed (the suite's mini bed, the sprung pad) stopped twice and resumed:
# the same series as the uninterrupted run, byte for byte (couple_resume.sh does the stops).
# A fifth argument > 0: the sleeper reduced to that many modes (coupling.modes), also run on one
# thread and on two.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4" MODES="${5:-0}"
mkdir -p "$OUT"
/usr/bin/python3 -c "
import json
d = json.load(open('$SCENE'))
d['bed']['saved'] = '$BEDS/' + d['bed']['saved']; d['sleeper']['pad']['model'] = 'springs'; d['coupling']['steps'] = 2000
if $MODES > 0: d['coupling']['modes'] = $MODES; d['coupling']['steps'] = 8000  # long enough to be stopped twice
json.dump(d, open('$OUT/scene.json', 'w'))"
if [ "$MODES" -gt 0 ]; then
  bash "$(dirname "$0")/couple_resume.sh" "$BIN" "$OUT/scene.json" "$OUT/runs" || exit 1
  # The resumed run says it was the modal body, with the static correction's columns it kept.
  /usr/bin/python3 -c "
import json, sys
b = json.load(open('$OUT/runs/run/summary.json'))['mfbd_body']
ok = b['modes'] == $MODES and b['reduction'].startswith('modal') and b['static_correction_columns'] > 0 and b['spread_load_shapes'] == 2
sys.exit(0 if ok else 'mfbd_body is not the modal body asked for: %s' % b)" || exit 1
  # On one thread and on two: the same series, byte for byte.
  OMP_NUM_THREADS=1 "$BIN" couple "$OUT/scene.json" --out "$OUT/one-thread" --threads 1 --quiet > /dev/null || exit 1
  OMP_NUM_THREADS=2 "$BIN" couple "$OUT/scene.json" --out "$OUT/two-threads" --threads 2 --quiet > /dev/null || exit 1
  cmp -s "$OUT/two-threads/series.csv" "$OUT/one-thread/series.csv" || { echo "FAIL: the modal run differs on one thread"; exit 1; }
  echo "the modal run: the same series on one and two threads"
  exit 0
fi
exec bash "$(dirname "$0")/couple_resume.sh" "$BIN" "$OUT/scene.json" "$OUT/runs"
