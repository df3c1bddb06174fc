#!/usr/bin/env bash
# Starts a scene, stops it with SIGTERM, checks the checkpoint and exit status 3, resumes it.
set -u
bin="$1"; scene="$2"; out="$3"
rm -rf "$out"
"$bin" dem "$scene" --out "$out" --quiet --threads 2 --steps 15000 > /dev/null 2> "$out.err" &
pid=$!
sleep 1
kill -TERM "$pid"
wait "$pid"
rc=$?
[ "$rc" -eq 3 ] || { echo "expected exit status 3 after SIGTERM, got $rc"; cat "$out.err"; exit 1; }
[ -s "$out/checkpoint.bin" ] || { echo "no checkpoint written"; exit 1; }
grep -q "continue with --restart" "$out.err" || { echo "no restart hint"; exit 1; }
"$bin" dem "$scene" --out "$out" --quiet --threads 2 --steps 15000 --restart "$out/checkpoint.bin" --json > "$out.json" || exit 1
steps=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['steps'])" "$out.json")
echo "resumed to step $steps"
