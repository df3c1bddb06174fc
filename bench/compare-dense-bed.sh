#!/usr/bin/env bash
# Runs the peer (LIGGGHTS 3.8, ../shared/bench/liggghts/run.sh) and BedTwin on the dense-bed case
# one after the other on this machine and prints both JSON lines and the ratio.
# Usage: bench/compare-dense-bed.sh [THREADS]   (needs `apt-get install liggghts` for the peer)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
THREADS="${1:-1}"
PEER="$ROOT/../shared/bench/liggghts/run.sh"
work="$(mktemp -d)"
peer_json="$(bash "$PEER" "$work")"
ours_json="$("$ROOT/build/bin/bedtwin" bench dem --case dense-bed --threads "$THREADS" --json --quiet)"
echo "$peer_json"
echo "$ours_json"
python3 - "$peer_json" "$ours_json" <<'PY'
import json, sys
p, o = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(json.dumps({"ratio_sphere_steps_per_s": o["sphere_steps_per_s"] / p["sphere_steps_per_s"],
                  "threads": o["threads"]}))
PY
