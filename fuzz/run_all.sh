#!/usr/bin/env bash
# Runs fuzz targets one after another (one libFuzzer process at a time), each until 1M executions
# or MAX_TIME seconds (default 600), whichever comes first. Logs go to fuzz/logs/<target>.log, new
# corpus entries to fuzz/corpus/<target>/, crashes to fuzz/artifacts/<target>/.
#
# Usage: fuzz/run_all.sh [TARGET ...] (default: all; seed first with fuzz/seed.sh)
# Environment: MAX_TIME (s), RUNS (executions), CARGO_TARGET_DIR (default /tmp/tgt_A_fuzz).
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
max_time="${MAX_TIME:-600}"
runs="${RUNS:-1000000}"
tdir="${CARGO_TARGET_DIR:-/tmp/tgt_A_fuzz}"
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(program edit_ops csv npy mediapipe openpose alphapose coco pmc_json deepmimic repcount pennaction library model)
mkdir -p logs
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t"
  echo "== $t start $(date -u +%FT%TZ)" | tee -a logs/summary.txt
  start=$(date +%s)
  cargo +nightly fuzz run --target-dir "$tdir" "$t" "corpus/$t" -- \
    -runs="$runs" -max_total_time="$max_time" -rss_limit_mb=2048 -malloc_limit_mb=512 \
    -timeout=10 -print_final_stats=1 > "logs/$t.log" 2>&1
  rc=$?
  end=$(date +%s)
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$' | tail -1)
  crashes=$(ls "artifacts/$t" | wc -l)
  echo "== $t end rc=$rc seconds=$((end - start)) execs=${execs:-?} artifacts=$crashes corpus=$(ls "corpus/$t" | wc -l)" | tee -a logs/summary.txt
done
