#!/usr/bin/env bash
# `make demo > log 2>&1` keeps the whole demo: stdout and stderr shared one file, and
# nothing in the demo may truncate it (it once did, with `tee /dev/stderr`).
# Usage: demo_test.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
source_dir=$1
build_dir=$2
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cd "$source_dir"
if ! bash scripts/demo.sh "$build_dir" >"$log" 2>&1; then
  echo "FAIL: the demo failed:"; tail -30 "$log"; exit 1
fi
for expected in \
  "opportune demo: the outcomes of the paper's running example as automata." \
  "##### PO1: visit A, B and/or E" \
  "=== A session for PO1 (B > A, E > A): the server solves it and summarizes" \
  "(cleaning robot, PO1)" \
  "=== PO1 from (2,1) with 4 and with 2 units of battery, asked of the server" \
  "=== A simulated fleet of 8 robots" \
  "=== Quantitative opportunism" \
  "=== What the best odds buy" \
  "=== Stopping the server" \
  "=== What opportunism buys"; do
  if ! grep -qF -- "$expected" "$log"; then
    echo "FAIL: the redirected log lacks: $expected"; echo "--- log:"; head -40 "$log"; exit 1
  fi
done
# Every section is there, not just the last ones.
if [ "$(grep -c "^=== " "$log")" -lt 15 ]; then
  echo "FAIL: the log has only $(grep -c '^=== ' "$log") sections"; exit 1
fi
echo "demo: the whole output survives > log 2>&1 ($(wc -l <"$log") lines)"
