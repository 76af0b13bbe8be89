#!/usr/bin/env bash
# The main job, at this stage of the pipeline: translate the outcome formulas of the
# paper's two preference objectives (PO1, PO2) into their minimal good-prefix DFAs and
# print them. Regions A-F are the propositions a-f (F is the eventually operator, so a
# region literally named F would be written "F" in quotes).
set -euo pipefail
build=${1:-build}
opportune="$build/tools/opportune/opportune"

show() {
  local title=$1 formula=$2
  printf '\n=== %s\n' "$title"
  "$opportune" dfa "$formula"
}

echo "opportune demo: the outcomes of the paper's running example as automata."
echo "Each DFA accepts exactly the good prefixes of its outcome: the finite runs after"
echo "which the outcome is secured whatever happens next."

echo
echo "##### PO1: visit A, B and/or E; B > A, E > A, B and E incomparable"
show "PO1 outcome A: F a" "F a"
show "PO1 outcome B: F b" "F b"
show "PO1 outcome E: F e" "F e"

echo
echo "##### PO2: visit exactly one of A, B, C, D, F first; B > A, D > B, F > C, B ~ C"
show "PO2 outcome A: A is the first region visited" '!(b | c | d | f) U a'
show "PO2 outcome B | C (indifferent, merged by disjunction)" \
  '(!(a | c | d | f) U b) | (!(a | b | d | f) U c)'
show "PO2 outcome D" '!(a | b | c | f) U d'
show "PO2 outcome F" '!(a | b | c | d) U f'

echo
echo "=== The same automaton in HOA v1 (for Spot's autfilt and other tools)"
"$opportune" dfa '!(b | c | d | f) U a' --format hoa
