#!/bin/bash
# The performance targets of docs/performance.md for two builds, alternately (OLD NEW, NEW OLD, ...),
# one line per build and round:
#   tests/bench/targets_ab.sh ROUNDS OLD_SHPB NEW_SHPB
# Each line: the contact loop on the paper specimen at one and two threads (`shpb bench`, ns per
# contact-step) and their ratio, the core-to-core round trip measured between them (core_latency.cpp),
# the quick study's wall and user CPU seconds (`shpb study run studies/quick.json --workers 1`, a
# fresh data folder), a static UCS at resolution scale 3 (`shpb run --threads 1`, its wall_s; the
# packing cached beforehand) and the 8x tile (`shpb bench --tile 2 --steps 400`).
# PACKING (default paper.h5 in the current folder) is the paper specimen's genesis packing
# (`shpb bench --packing FILE` writes it on the first run); a build whose `shpb bench --help` lists
# no --packing (the targets' baseline) makes its own genesis in each bench run instead (the same
# specimen; the genesis is not in the timed steps). WORK (default a temporary folder; it
# must not exist or be empty) keeps each run's data folder and result, so that the numbers of the
# two builds can be compared after. Needs g++ and GNU time (/usr/bin/time).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
[ $# -eq 3 ] || { echo "usage: $0 ROUNDS OLD_SHPB NEW_SHPB" >&2; exit 2; }
rounds=$1; bins=("$2" "$3"); names=(old new)
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "$0: ROUNDS must be a positive integer, got '$rounds'" >&2; exit 2; }
source "$here/bench_lib.sh"
require_executables "$0" "${bins[@]}"
packing=${PACKING:-paper.h5}
has_packing=()  # per build: 1 if its bench takes --packing, empty if not
for k in 0 1; do
  help=$("${bins[$k]}" bench --help 2>&1 || true)
  if [[ $help == *--packing* ]]; then has_packing[$k]=1; fi
done
# bench K ARGS...: build K's `shpb bench` on the paper specimen, its ns per contact-step.
bench() { local k=$1; shift; bench_ns "${bins[$k]}" bench ${has_packing[$k]:+--packing "$packing"} "$@"; }
work=${WORK:-$(mktemp -d)}
if [ -d "$work" ] && [ -n "$(ls -A "$work")" ]; then
  echo "$0: WORK $work is not empty (each study needs a fresh data folder)" >&2; exit 2
fi
mkdir -p "$work"
build_core_latency "$work/core_latency"
printf '{"type": "static_ucs", "specimen": {"preset": "paper", "resolution_scale": 3, "seed": 1}}\n' > "$work/ucs3.json"
for k in 0 1; do  # cache each build's packing of the UCS scene (not timed)
  "${bins[$k]}" run "$work/ucs3.json" --out "$work/ucs-warm-${names[$k]}" --threads 1 \
    --packing-cache "$work/packings-${names[$k]}" > /dev/null
done
one() {
  local k=$1 r=$2 b=${bins[$1]} n=${names[$1]}
  local t1 t2 trip quick ucs tile
  t1=$(bench "$k" --steps 2000 --json)
  trip=$("$work/core_latency" | awk '{print $3}')
  t2=$(bench "$k" --steps 1000 --threads 2 --json)
  /usr/bin/time -o "$work/quick-$n-$r.time" -f '%e %U' "$b" study run "$repo/studies/quick.json" \
    --data "$work/quick-$n-$r" --workers 1 > "$work/quick-$n-$r.out" 2>&1 ||
    { cat "$work/quick-$n-$r.out" >&2; exit 1; }
  quick=$(cat "$work/quick-$n-$r.time")
  "$b" run "$work/ucs3.json" --out "$work/ucs-$n-$r" --threads 1 --packing-cache "$work/packings-$n" > /dev/null
  ucs=$(python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['wall_s'], 3))" "$work/ucs-$n-$r/result.json")
  tile=$(bench "$k" --tile 2 --steps 400 --json)
  echo "$(date +%H:%M:%S) $n round $r: T1 $t1 T2 $t2 ratio $(python3 -c "print(round($t1 / $t2, 3))")" \
    "round_trip_ns $trip | quick wall/user $quick s | ucs3 $ucs s | 8x $tile"
}
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) -eq 1 ]; then one 0 "$r"; one 1 "$r"; else one 1 "$r"; one 0 "$r"; fi
done
echo "data folders and results in $work"
