#!/usr/bin/env bash
# Instructions per sphere-step on the dense-bed case, for BedTwin and the peer (LIGGGHTS 3.8),
# counted by valgrind (cachegrind): repeatable whatever else the machine is doing, unlike
# wall-clock time on a shared machine. The cost of N steps is the difference between a run of
# A+N and one of A timed steps, so start-up and reading the settled bed cancel out.
# Usage: bench/count-instructions.sh [STEPS]   needs valgrind, liggghts, and the settled beds:
#   build/bin/bedtwin bench dem --case dense-bed --bed /tmp/dense.ckpt   (writes the bed once)
#   bash ../shared/bench/liggghts/run.sh /tmp/ligwork                    (writes settled.restart)
# Valgrind runs no AVX-512 code: on a CPU with it, count a build made with BEDTWIN_ARCH=x86-64-v3
# and pass it as BIN=path/to/bedtwin.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
N="${1:-100}"
BED="${BED:-/tmp/dense.ckpt}"
LIG="${LIGWORK:-/tmp/ligwork}"
SPHERES=26528
BIN="${BIN:-$ROOT/build/bin/bedtwin}"
count() { valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file=/dev/null "$@" 2>&1 |
          sed -n 's/.*I *refs: *\([0-9,]*\).*/\1/p' | tr -d ,; }
ours_a=$(count "$BIN" bench dem --case dense-bed --threads 1 --quiet --json --bed "$BED" --steps 50)
ours_b=$(count "$BIN" bench dem --case dense-bed --threads 1 --quiet --json --bed "$BED" --steps $((50 + N)))
cd "$LIG"
peer_a=$(count liggghts -var nsteps 50 -in in.dense)
peer_b=$(count liggghts -var nsteps $((50 + N)) -in in.dense)
python3 - "$ours_a" "$ours_b" "$peer_a" "$peer_b" "$N" "$SPHERES" <<'PY'
import json, sys
oa, ob, pa, pb, n, s = map(int, sys.argv[1:])
ours, peer = (ob - oa) / (n * s), (pb - pa) / (n * s)
print(json.dumps({"steps": n, "spheres": s, "bedtwin_instructions_per_sphere_step": round(ours, 1),
                  "liggghts_instructions_per_sphere_step": round(peer, 1), "ratio": round(peer / ours, 3)}))
PY
