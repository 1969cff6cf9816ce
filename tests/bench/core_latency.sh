#!/bin/bash
# Rounds of: the core-to-core round trip (core_latency.cpp), then `shpb bench` on the paper
# specimen at two threads for each binary given, and at one thread for the first; one line a round.
#   tests/bench/core_latency.sh [ROUNDS] [SHPB ...]      (default: 3 rounds of build/api/shpb)
# PACKING (default paper.h5 in the current folder) keeps the genesis packing between benches.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
rounds=${1:-3}; shift || true
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "$0: ROUNDS must be a positive integer, got '$rounds'" >&2; exit 2; }
bins=("$@"); [ ${#bins[@]} -gt 0 ] || bins=(build/api/shpb)
packing=${PACKING:-paper.h5}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
source "$here/bench_lib.sh"
require_executables "$0" "${bins[@]}"
build_core_latency "$tmp/core_latency"
for r in $(seq 1 "$rounds"); do
  line="$(date +%H:%M:%S) load $(cut -d' ' -f1 /proc/loadavg) round_trip_ns $("$tmp/core_latency" | awk '{print $3}')"
  for b in "${bins[@]}"; do line="$line | $(basename "$b") T2 $(bench_ns "$b" bench --packing "$packing" --steps 1000 --threads 2 --json)"; done
  line="$line | T1 $(bench_ns "${bins[0]}" bench --packing "$packing" --steps 1000 --json)"
  echo "$line round_trip_ns $("$tmp/core_latency" | awk '{print $3}')"
done
