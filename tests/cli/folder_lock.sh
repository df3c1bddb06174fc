#!/usr/bin/env bash
# A folder another process holds is refused at once, naming it, and what it holds is untouched:
# `flock` stands in for a running `bedtwin couple` (or `bedtwin dem`) on OUT.
set -uo pipefail
BIN="$1" SCENE="$2" OUT="$3" DEM_SCENE="$4"
rm -rf "$OUT"
mkdir -p "$OUT/run"
echo "kept" > "$OUT/run/series.csv"
echo '{"stage": "coupled"}' > "$OUT/run/resume.json"  # --fresh would clear it: the lock comes first
flock "$OUT/run/.lock" "$BIN" couple "$SCENE" --out "$OUT/run" --quiet --fresh 2> "$OUT/err.txt"
rc=$?
cat "$OUT/err.txt"
[ $rc -ne 0 ] || { echo "FAIL: ran in a held folder"; exit 1; }
grep -q "another bedtwin process is writing to '$OUT/run'" "$OUT/err.txt" || { echo "FAIL: message"; exit 1; }
[ "$(cat "$OUT/run/series.csv")" = "kept" ] && [ -f "$OUT/run/resume.json" ] || { echo "FAIL: the held folder was changed"; exit 1; }
# bedtwin dem: its output folder, and a checkpoint file kept elsewhere.
mkdir -p "$OUT/dem" "$OUT/ckpt"
echo "kept" > "$OUT/dem/particles.pvd"
flock "$OUT/dem/.lock" "$BIN" dem "$DEM_SCENE" --steps 10 --out "$OUT/dem" --quiet 2> "$OUT/err-dem.txt"
rc=$?
cat "$OUT/err-dem.txt"
[ $rc -ne 0 ] || { echo "FAIL: dem ran in a held folder"; exit 1; }
grep -q "another bedtwin process is writing to '$OUT/dem'" "$OUT/err-dem.txt" || { echo "FAIL: dem message"; exit 1; }
[ "$(cat "$OUT/dem/particles.pvd")" = "kept" ] || { echo "FAIL: dem changed the held folder"; exit 1; }
echo "kept" > "$OUT/ckpt/shared.bin"
flock "$OUT/ckpt/.shared.bin.lock" "$BIN" dem "$DEM_SCENE" --steps 10 --out "$OUT/dem-2" \
  --checkpoint "$OUT/ckpt/shared.bin" --checkpoint-every 5 --quiet 2> "$OUT/err-ckpt.txt"
rc=$?
cat "$OUT/err-ckpt.txt"
[ $rc -ne 0 ] || { echo "FAIL: dem wrote a held checkpoint"; exit 1; }
grep -q "another bedtwin process is writing to '$OUT/ckpt/shared.bin'" "$OUT/err-ckpt.txt" || { echo "FAIL: checkpoint message"; exit 1; }
[ "$(cat "$OUT/ckpt/shared.bin")" = "kept" ] || { echo "FAIL: the held checkpoint was changed"; exit 1; }
# A run writing its default checkpoint (OUT/checkpoint.bin) holds that file too, so that a run
# told to write it from elsewhere (--checkpoint) is refused, and the other way round.
mkdir -p "$OUT/dem-3"
flock "$OUT/dem-3/.checkpoint.bin.lock" "$BIN" dem "$DEM_SCENE" --steps 10 --out "$OUT/dem-3" --quiet 2> "$OUT/err-default.txt"
rc=$?
cat "$OUT/err-default.txt"
[ $rc -ne 0 ] || { echo "FAIL: dem wrote a held default checkpoint"; exit 1; }
grep -q "another bedtwin process is writing to '$OUT/dem-3/checkpoint.bin'" "$OUT/err-default.txt" || { echo "FAIL: default checkpoint message"; exit 1; }
# Not held: the same run goes through and writes its checkpoint there.
"$BIN" dem "$DEM_SCENE" --steps 10 --out "$OUT/dem-2" --checkpoint "$OUT/ckpt/shared.bin" \
  --checkpoint-every 5 --quiet > /dev/null || { echo "FAIL: dem refused a free folder"; exit 1; }
echo "kept" | cmp -s - "$OUT/ckpt/shared.bin" && { echo "FAIL: no checkpoint written"; exit 1; }
echo "refused a held folder"
