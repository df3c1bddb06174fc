#!/usr/bin/env bash
# A coupled run on a saved bed (the suite's mini bed, the sprung pad) stopped twice and resumed:
# the same series as the uninterrupted run, byte for byte (couple_resume.sh does the stops).
# A fifth argument > 0: the sleeper reduced to that many modes (coupling.modes).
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
  exit 0
fi
exec bash "$(dirname "$0")/couple_resume.sh" "$BIN" "$OUT/scene.json" "$OUT/runs"
