#!/usr/bin/env bash
# Builds the libFuzzer target with clang (ASan + UBSan), replays the corpus, then fuzzes for
# FUZZ_SECONDS (default 20). Usage: run.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
SRC="$1"
OUT="$2/fuzz"
SECONDS_BUDGET="${FUZZ_SECONDS:-20}"
mkdir -p "$OUT/found"
BIN="$OUT/fuzz_dispatcher"
sources=("$SRC/tests/fuzz/fuzz_dispatcher.cpp" "$SRC/protocol/jsonrpc.cpp" "$SRC/protocol/jsonrpc.h")
rebuild=0
[ -x "$BIN" ] || rebuild=1
for s in "${sources[@]}"; do [ "$s" -nt "$BIN" ] && rebuild=1; done
if [ "$rebuild" = 1 ]; then
  echo "building $BIN with clang++ -fsanitize=fuzzer,address,undefined"
  clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
    -I "$SRC" "$SRC/tests/fuzz/fuzz_dispatcher.cpp" "$SRC/protocol/jsonrpc.cpp" -o "$BIN"
fi
# The stored corpus first (each input once), then new inputs for the time budget; anything new
# that raises coverage goes to $OUT/found, crashes to $OUT/crash-*.
"$BIN" -runs=0 "$SRC/tests/fuzz/corpus"
"$BIN" -max_total_time="$SECONDS_BUDGET" -max_len=8192 -timeout=5 -rss_limit_mb=2048 \
  -artifact_prefix="$OUT/" "$OUT/found" "$SRC/tests/fuzz/corpus" 2>&1 | tail -n 5
echo "fuzzing finished without a crash"
