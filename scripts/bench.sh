#!/usr/bin/env bash
# Runs every benchmark binary of the build and prints their tables. Benchmarks are not
# tests: nothing here asserts a time. Results are published in docs/benchmarks.md.
set -euo pipefail
build=${1:-build}
echo "opportune benchmarks: $(git rev-parse --short HEAD 2>/dev/null || echo unknown), $(date -u +%F), $(nproc) cores"
echo
echo "== scLTL -> minimal DFA (bench/dfa_bench)"
"$build/bench/dfa_bench" --benchmark_counters_tabular=true
echo
echo "== Preference automata (bench/preference_bench)"
"$build/bench/preference_bench" --benchmark_counters_tabular=true
echo
echo "== Qualitative reachability on the QVBS models (bench/reach_bench)"
"$build/bench/reach_bench" tests/data/qvbs
echo
echo "== Gridworld families: load, almost-sure region, product (bench/gridworld_bench)"
"$build/bench/gridworld_bench"
echo
echo "== The whole planning pipeline on the battery family, 5 outcomes (bench/pipeline_bench)"
"$build/bench/pipeline_bench"
echo
echo "== Quantitative opportunism: p* certified to 1e-6, against a pass and plain value iteration (bench/quantitative_bench)"
"$build/bench/quantitative_bench"
echo
echo "== The planning service on loopback: sessions, action latency, stream throughput (bench/service_bench)"
"$build/bench/service_bench"
echo
echo "== Scale-out: nginx, replicas on one Redis; throughput with 1 and 3 replicas, failover time (bench/cluster_bench)"
"$build/bench/cluster_bench"
