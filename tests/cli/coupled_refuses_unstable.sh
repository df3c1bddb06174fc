#!/usr/bin/env bash
# A coupled scene whose MFBD step is beyond the stable range is refused naming coupling.substeps.
set -uo pipefail
BIN="$1" SCENE="$2" OUT="$3"
mkdir -p "$OUT"
/usr/bin/python3 -c "
import json, sys
d = json.load(open('$SCENE')); d['coupling']['substeps'] = 10
json.dump(d, open('$OUT/unstable.json', 'w'))"
"$BIN" couple "$OUT/unstable.json" --out "$OUT/run" --quiet 2> "$OUT/err.txt"
rc=$?
cat "$OUT/err.txt"
[ $rc -ne 0 ] || { echo "FAIL: accepted"; exit 1; }
grep -q "coupling.substeps: 10 DEM steps per MFBD step is beyond the stable range" "$OUT/err.txt" && echo "refused as expected"
