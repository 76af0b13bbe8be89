#!/usr/bin/env bash
# The main job: the paper's running example end to end. The two preference objectives
# (PO1, PO2): their outcome formulas as minimal good-prefix DFAs, the specifications as
# preference automata and graphs (SVG in build/demo/ when Graphviz is installed); then
# an opportune-server started on a loopback port, the cleaning robot planned through
# it with the C++ client (sessions, decisions with their rationale, a robot reporting
# its steps, a simulated fleet, exports, the caches), and the server stopped with
# SIGTERM. Regions A-F are the propositions a-f (F is the eventually operator, so a
# region literally named F would be written "F" in quotes).
set -euo pipefail
build=${1:-build}
opportune="$build/tools/opportune/opportune"

# Runs a command, prints its output, and keeps the output's last line (an id) in $last.
# Not `| tee /dev/stderr`: when stdout and stderr are one file (`make demo > log 2>&1`),
# tee reopens it truncated and the log loses everything printed before.
keep_last() {
  local out
  out=$("$@")
  printf '%s\n' "$out"
  last=${out##*$'\n'}
}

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
echo "##### The running example, planned end to end through the planning service"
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
echo "=== Starting opportune-server on a loopback port (sessions in memory)"
server="$build/server/opportune-server"
rm -f "$build/demo/ports"
"$server" --listen 127.0.0.1:0 --port-file "$build/demo/ports" --store memory \
  --metrics-listen 127.0.0.1:0 2>"$build/demo/server.log" &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true' EXIT
for _ in $(seq 100); do [ -s "$build/demo/ports" ] && break; sleep 0.1; done
port=$(awk '/^grpc/ {print $2}' "$build/demo/ports")
metrics=$(awk '/^metrics/ {print $2}' "$build/demo/ports")
export OPPORTUNE_SERVER="127.0.0.1:$port"
echo "listening on $OPPORTUNE_SERVER (metrics on 127.0.0.1:$metrics/metrics)"

echo
echo "=== A session for PO1 (B > A, E > A): the server solves it and summarizes"
keep_last "$opportune" session create examples/cleaning-robot.grid --spec examples/po1.pref \
  --positive --name "cleaning robot, PO1"
po1=$last
echo
echo "=== PO1 from (2,1) with 4 and with 2 units of battery, asked of the server"
"$opportune" act "$po1" --state x=2,y=1,battery=4 --state x=2,y=1,battery=2 --positive

echo
echo "=== A session for PO2 (D > B~C > A, F > C) and its preference graph"
keep_last "$opportune" session create examples/cleaning-robot.grid --spec examples/po2.pref \
  --name "cleaning robot, PO2"
po2=$last
"$opportune" export "$po2" --format graph -o "$build/demo/po2-graph-from-server.dot"
echo "(exported: $build/demo/po2-graph-from-server.dot)"
echo
echo "=== A robot under PO2 reports each step; the server tracks what it has satisfied"
"$opportune" robot add "$po2" --id demo-robot --state x=2,y=3,battery=3
"$opportune" act "$po2" --robot demo-robot --seq 1 --state x=2,y=4,battery=2 --action north
"$opportune" act "$po2" --robot demo-robot --seq 2 --state x=3,y=4,battery=1 --action east
echo "--- the same update again (a client retrying) is answered from the store:"
"$opportune" act "$po2" --robot demo-robot --seq 2 --state x=3,y=4,battery=1 --action east \
  | head -2
echo "--- an update that skips a step is refused with where to resume:"
"$opportune" act "$po2" --robot demo-robot --seq 5 --state x=3,y=4,battery=0 || true

echo
echo "=== A simulated fleet of 8 robots streaming their observations (PO2, from (2,1))"
"$opportune" fleet "$po2" examples/cleaning-robot.grid --state x=2,y=1,battery=4 \
  --robots 8 --steps 6 --quiet

echo
echo "=== Quantitative opportunism (the paper's future work): the best odds of improving"
echo "At (0,0) with 2 units under PO2 no improvement is sure; SPI takes any action that"
echo "may improve (east), the max-probability mode the one most likely to (north):"
"$opportune" act "$po2" --state x=0,y=0,battery=2 --positive | grep -E "rule|do:"
keep_last "$opportune" session create examples/cleaning-robot.grid --spec examples/po2.pref \
  --opportunism max-probability --probabilities --name "cleaning robot, PO2, best odds"
best=$last
"$opportune" act "$best" --state x=0,y=0,battery=2 --probabilities

echo
echo "=== A second PO1 session: the automaton and the solution come from the caches"
"$opportune" session create examples/cleaning-robot.grid --spec examples/po1.pref \
  --positive | sed -n 3p
"$opportune" status

echo
echo "=== Stopping the server (SIGTERM: NOT_SERVING, drain, exit)"
kill -TERM $server_pid
wait $server_pid
trap - EXIT
tail -2 "$build/demo/server.log"

echo
echo "=== What opportunism buys: PO2 from (2,1) with 4 units, 10,000 seeded episodes"
"$opportune" simulate examples/cleaning-robot.grid --spec examples/po2.pref \
  --state x=2,y=1,battery=4 --episodes 10000 --seed 1
echo
echo "=== What the best odds buy: PO2 from (0,0) with 2 units, three policies, 10,000 episodes each"
"$opportune" simulate examples/cleaning-robot.grid --spec examples/po2.pref \
  --state x=0,y=0,battery=2 --episodes 10000 --seed 1 --opportunism max-probability
