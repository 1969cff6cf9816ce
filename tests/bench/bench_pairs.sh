#!/bin/bash
# The contact loop of two builds in alternating pairs (OLD NEW, then NEW OLD, ...), one line per
# round with each build's ns per contact-step and the round's ratio NEW / OLD, then the ratios'
# median and mean with its standard error:
#   tests/bench/bench_pairs.sh ROUNDS OLD_SHPB NEW_SHPB [shpb bench options...]
# The options go to both builds' `shpb bench --json` (default: --packing paper.h5 --steps 500, the
# paper specimen's genesis packing in the current folder, written by the first run that asks for
# it). A round's two runs follow each other, so the VM's drifts between rounds fall out of its ratio;
# what is left in the spread of the ratios is the noise within a round. OLD_ARGS and NEW_ARGS add
# options to one side only: `NEW_ARGS="--threads 2" tests/bench/bench_pairs.sh 8 build/api/shpb
# build/api/shpb` gives two threads' time over one thread's, round by round.
set -euo pipefail
source "$(cd "$(dirname "$0")" && pwd)/bench_lib.sh"
[ $# -ge 3 ] || { echo "usage: $0 ROUNDS OLD_SHPB NEW_SHPB [shpb bench options...]" >&2; exit 2; }
rounds=$1; old=$2; new=$3; shift 3
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "$0: ROUNDS must be a positive integer, got '$rounds'" >&2; exit 2; }
require_executables "$0" "$old" "$new"
options=("$@")
[ ${#options[@]} -gt 0 ] || options=(--packing paper.h5 --steps 500)
read -r -a old_args <<< "${OLD_ARGS:-}"
read -r -a new_args <<< "${NEW_ARGS:-}"
# ns BINARY [extra options...]: one bench's ns per contact-step (bench_lib.sh).
ns() {
  local bin=$1; shift
  bench_ns "$bin" bench "${options[@]}" "$@" --json
}
ratios=()
for r in $(seq 1 "$rounds"); do
  if (( r % 2 )); then
    a=$(ns "$old" "${old_args[@]}"); b=$(ns "$new" "${new_args[@]}")
  else
    b=$(ns "$new" "${new_args[@]}"); a=$(ns "$old" "${old_args[@]}")
  fi
  ratio=$(python3 -c "print(f'{$b / $a:.4f}')")
  ratios+=("$ratio")
  printf 'round %d  old %.2f ns  new %.2f ns  new/old %s\n' "$r" "$a" "$b" "$ratio"
done
python3 - "${ratios[@]}" <<'EOF'
import statistics as st, sys
x = [float(v) for v in sys.argv[1:]]
# One round has no spread to give: its mean is printed without a standard error.
se = f" +- {st.stdev(x) / len(x) ** 0.5:.3f}" if len(x) > 1 else " (one round: no standard error)"
print(f"new/old over {len(x)} rounds: median {st.median(x):.3f}, mean {st.mean(x):.3f}{se}, "
      f"range {min(x):.3f}-{max(x):.3f}")
EOF
