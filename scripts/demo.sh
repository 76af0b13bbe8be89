#!/usr/bin/env bash
# The main job, at this stage of the pipeline: the paper's two preference objectives
# (PO1, PO2): their outcome formulas as minimal good-prefix DFAs, the specifications as
# preference automata and preference graphs (rendered to SVG in build/demo/ when
# Graphviz is installed), then the cleaning robot planned offline: pictures of the
# executor's actions, answers with their rationale, and a simulation. Regions A-F are the propositions a-f (F is the eventually operator, so a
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

echo
echo "##### The preferences themselves: examples/po1.pref and examples/po2.pref"
mkdir -p "$build/demo"
for po in po1 po2; do
  printf '\n=== %s\n' "examples/$po.pref"
  sed -n '/^[^#]/p' "examples/$po.pref"
  echo "---"
  "$opportune" pref "examples/$po.pref"
  if command -v dot >/dev/null 2>&1; then
    "$opportune" pref "examples/$po.pref" --svg "$build/demo/$po-graph.svg" >/dev/null
    "$opportune" pref "examples/$po.pref" --format dot | dot -Tsvg -o "$build/demo/$po-automaton.svg"
    echo "(drawn: $build/demo/$po-graph.svg, $build/demo/$po-automaton.svg)"
  fi
done
echo
echo "The same PO1 in the authors' exchange format has the same hash:"
"$opportune" pref examples/po1.prefscltl | grep hash

echo
echo "##### The running example, planned end to end (offline; the service comes next)"
echo "=== The world: examples/cleaning-robot.grid"
sed -n '/^#   y=4/,/^#       x=0/p' examples/cleaning-robot.grid
"$opportune" mdp examples/cleaning-robot.grid
for b in 4 2; do
  "$opportune" draw examples/cleaning-robot.grid --spec examples/po1.pref --battery $b \
    --positive -o "$build/demo/robot-po1-$b.svg"
done
"$opportune" draw examples/cleaning-robot.grid --spec examples/po2.pref --battery 4 \
  -o "$build/demo/robot-po2-4.svg"
echo "(drawn with the executor's actions: $build/demo/robot-po1-4.svg, robot-po1-2.svg,"
echo " robot-po2-4.svg)"
echo
echo "=== PO1 (B > A, E > A) from (2,1) with 4 and with 2 units of battery"
"$opportune" plan examples/cleaning-robot.grid --spec examples/po1.pref \
  --state x=2,y=1,battery=4 --state x=2,y=1,battery=2 --positive
echo
echo "=== PO2 (D > B~C > A, F > C) from (2,1) with 4 units, and from (2,3) with 3"
"$opportune" plan examples/cleaning-robot.grid --spec examples/po2.pref \
  --state x=2,y=1,battery=4 --state x=2,y=3,battery=3
echo
echo "=== What opportunism buys: PO2 from (2,1) with 4 units, 10,000 seeded episodes"
"$opportune" simulate examples/cleaning-robot.grid --spec examples/po2.pref \
  --state x=2,y=1,battery=4 --episodes 10000 --seed 1
