#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser and of whole requests (fuzz/): builds the
# targets with clang 14, libFuzzer, ASan and UBSan in build-fuzz/, then runs each for
# FUZZ_SECONDS (default 60) with a memory limit of 2 GiB and 10 s per input, FUZZ_JOBS
# at a time (default 1). New inputs go to build-fuzz/corpus/NAME (seeded from
# fuzz/corpus/NAME); crashes, leaks, timeouts and out-of-memory inputs to
# build-fuzz/findings/. `FUZZ_TARGETS="formula prism"` picks targets.
#   make fuzz FUZZ_SECONDS=600 FUZZ_JOBS=2
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --fuzz
seconds="${FUZZ_SECONDS:-60}"
jobs="${FUZZ_JOBS:-1}"
targets="${FUZZ_TARGETS:-formula preference json_model gridworld prism state request}"

CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOPPORTUNE_FUZZ=ON \
  -DOPPORTUNE_BUILD_TESTS=OFF -DOPPORTUNE_BUILD_BENCH=OFF >/dev/null
# shellcheck disable=SC2086
cmake --build build-fuzz -j "$(nproc)" --target $(for t in $targets; do echo "${t}_fuzzer"; done)

mkdir -p build-fuzz/findings build-fuzz/logs
run_one() {
  local t="$1"
  mkdir -p "build-fuzz/corpus/$t"
  # Exit status 0 when the time ran out without a finding.
  if "build-fuzz/fuzz/${t}_fuzzer" -max_total_time="$seconds" -rss_limit_mb=2048 \
      -malloc_limit_mb=2048 -timeout=10 -max_len=65536 -print_final_stats=1 \
      -artifact_prefix="build-fuzz/findings/${t}-" \
      "build-fuzz/corpus/$t" "fuzz/corpus/$t" >"build-fuzz/logs/$t.log" 2>&1; then
    echo "fuzz $t: ${seconds} s, $(grep -Eo 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+' \
      "build-fuzz/logs/$t.log" | tail -1), no finding"
  else
    echo "fuzz $t: FINDING (build-fuzz/logs/$t.log, build-fuzz/findings/$t-*)"
    return 1
  fi
}
export -f run_one
export seconds
# shellcheck disable=SC2086
printf '%s\n' $targets | xargs -P "$jobs" -I{} bash -c 'run_one {}'
