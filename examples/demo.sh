#!/usr/bin/env bash
# The demo: the largest real piece that exists end to end. Today that is the DEM engine:
# its verification report, then a bed of ballast-like clumps settling in a box, written for
# ParaView.
set -euo pipefail
BIN="${1:-build/bin}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
echo "== BedTwin $("$BIN/bedtwin" --version | awk '{print $2}') demo =="
echo
echo "-- DEM verification (analytic and published references) --"
"$BIN/bedtwin" verify --filter dem/ | tail -n 1
echo
echo "-- clump bed settling (examples/dem/clump-settle.json) --"
"$BIN/bedtwin" dem examples/dem/clump-settle.json --out runs/demo/clump-settle
echo
echo "Energy and contacts at the last outputs (runs/demo/clump-settle/energy.csv):"
f=runs/demo/clump-settle/energy.csv
{ head -n 1 "$f"; tail -n 3 "$f"; } | cut -d, -f1,2,4,8,11,12 |
  awk -F, '{ printf "%-8s %-26s %-18s %-14s %-22s %s\n", $1, $2, $3, $4, $5, $6 }'
