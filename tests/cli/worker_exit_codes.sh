#!/usr/bin/env bash
# `bedtwin run` exit codes: 2 for an invalid program or a folder holding another program,
# 3 after SIGTERM (checkpoint written), 0 when the same command finishes the run.
set -uo pipefail
BIN="$1" SRC="$2" OUT="$3"
rm -rf "$OUT"; mkdir -p "$OUT"
fail() { echo "FAIL: $*"; exit 1; }
echo '{"type": "dem", "scene": {"dt": -1}}' > "$OUT/bad.json"
"$BIN" run "$OUT/bad.json" --out "$OUT/bad" --files-root "$SRC" 2> "$OUT/bad.err"
[ $? -eq 2 ] || fail "invalid program: expected exit 2"
grep -q "scene" "$OUT/bad.err" || fail "the error does not name the scene key: $(cat "$OUT/bad.err")"
P="$SRC/tests/data/programs/resume.json"
"$BIN" run "$P" --out "$OUT/run" --files-root "$SRC" --threads 2 --events > "$OUT/events.jsonl" &
pid=$!
for _ in $(seq 1 200); do grep -q '"progress"' "$OUT/events.jsonl" 2>/dev/null && break; sleep 0.05; done
kill -TERM "$pid"; wait "$pid"; rc=$?
[ $rc -eq 3 ] || fail "SIGTERM: expected exit 3, got $rc"
grep -q '"checkpointed"' "$OUT/events.jsonl" || fail "no checkpointed event"
"$BIN" run "$SRC/tests/data/programs/tiny.json" --out "$OUT/run" --files-root "$SRC" 2> "$OUT/other.err"
[ $? -eq 2 ] || fail "another program in the folder: expected exit 2"
"$BIN" run "$P" --out "$OUT/run" --files-root "$SRC" --threads 2 --events > "$OUT/events2.jsonl"
[ $? -eq 0 ] || fail "resume: expected exit 0"
grep -q '"resumed":true' "$OUT/events2.jsonl" || fail "the second run did not resume"
"$BIN" run "$P" --out "$OUT/run" --files-root "$SRC" --events > "$OUT/events3.jsonl"
grep -q '"already_complete":true' "$OUT/events3.jsonl" || fail "a finished run ran again"
echo "worker exit codes ok (2 invalid, 3 checkpointed, 0 resumed, complete runs not rerun)"
