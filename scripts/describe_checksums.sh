#!/usr/bin/env bash
# Checksums of `pmc describe --json` on repcount_dev, repcount_dev_mix and the bundled sample, for
# the default and --single / --no-refine / --no-phase: a refactor that must not change what pmc
# describes compares these before and after.
#   scripts/describe_checksums.sh [PMC_BINARY] [OUT_DIR]   (defaults: target/release/pmc, a temp dir)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/pmc}
OUT=${2:-$(mktemp -d)}
DATA=../shared/data
mkdir -p "$OUT"
for v in default single no-refine no-phase; do
  F=""; [ "$v" != default ] && F="--$v"
  for d in repcount_dev repcount_dev_mix; do
    if [ -d "$DATA/$d" ]; then
      RAYON_NUM_THREADS=1 "$BIN" describe "$DATA/$d" --json $F > "$OUT/$d.$v.jsonl" 2>/dev/null &
    else
      echo "skipped $d: $DATA/$d not found" >&2
    fi
  done
  "$BIN" describe samples/sports2d/reference_keypoints_mediapipe_box_person.json --json $F > "$OUT/sample.$v.jsonl"
  wait
done
(cd "$OUT" && sha256sum -- *.jsonl)
