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
if $MODES > 0: d['coupling']['modes'] = $MODES
json.dump(d, open('$OUT/scene.json', 'w'))"
exec bash "$(dirname "$0")/couple_resume.sh" "$BIN" "$OUT/scene.json" "$OUT/runs"
