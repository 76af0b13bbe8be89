#!/usr/bin/env bash
# The include check of every build (scripts/check_layering.py) accepts the tree as it is
# and refuses, with file and line, an include that the stages' dependency lists do not
# allow: a stage reaching a stage it does not depend on, a header using a PRIVATE
# dependency, core including the service, a test including a benchmark.
# Usage: layering_test.sh SOURCE_DIR PYTHON --stage=... (the build's own stage list)
set -euo pipefail
source_dir=$1
python=$2
shift 2
stages=("$@")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -r "$source_dir/core" "$source_dir/tests" "$work/"
mkdir -p "$work/server"

check() {
  "$python" "$source_dir/scripts/check_layering.py" --root="$work" "${stages[@]}" \
    --forbid=core:server,proto,clients,tools,tests,bench,fuzz,grpc,grpcpp,google,opportune \
    --forbid=tests:bench
}
expect_refusal() {  # FILE LINE_TEXT EXPECTED_MESSAGE
  local file=$1 line=$2 message=$3 out
  cp "$work/$file" "$work/$file.orig"
  printf '%s\n' "$line" >>"$work/$file"
  if out=$(check 2>&1); then
    echo "FAIL: accepted '$line' in $file"; exit 1
  fi
  if ! grep -qF -- "$message" <<<"$out"; then
    echo "FAIL: '$line' in $file refused without '$message':"; echo "$out"; exit 1
  fi
  mv "$work/$file.orig" "$work/$file"
  echo "refused: $file: $line"
}

check || { echo "FAIL: the tree as it is was refused"; exit 1; }
lines=$(wc -l <"$work/core/logic/formula.h")
expect_refusal core/logic/formula.h '#include "core/planning/plan.h"' \
  "core/logic/formula.h:$((lines + 1)): includes core/planning/plan.h, but opportune_logic does not depend on opportune_planning"
# automata's sources may use util (PRIVATE), its headers may not.
expect_refusal core/automata/dfa.h '#include "core/util/bitset.h"' \
  "opportune_automata does not depend on opportune_util (PUBLIC, core/CMakeLists.txt)"
expect_refusal core/mdp/mdp.cc '#include "core/logic/formula.h"' \
  "opportune_mdp does not depend on opportune_logic"
expect_refusal core/planning/plan.cc '#include "grpcpp/grpcpp.h"' \
  "nothing under core/ may include grpcpp/"
expect_refusal tests/planning/qvbs_test.cc '#include "bench/gridworld_families.h"' \
  "nothing under tests/ may include bench/"
check || { echo "FAIL: the restored tree was refused"; exit 1; }
echo "layering check: accepts the tree, refuses each wrong include"
