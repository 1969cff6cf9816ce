#!/bin/sh
# The paper refit at resolution scale 3: beta'_n (beta'_s tied) fitted to the paper's wave 2 DIF at
# each Table 7 row with beta'_n = beta'_s, waves 1 and 3 of the row predicted; filtered law, then the
# paper's instantaneous law. Usage: studies/fit/run_paper_refit.sh DATA_DIR OUT_DIR [LAW...]
set -e
data=${1:?data folder}; out=${2:?output folder}; shift 2
laws=${*:-filtered instantaneous}
here=$(dirname "$0")
for law in $laws; do
  for row in 1270 2540 3180; do
    name=paper-wave2-$law-$row
    ./build/api/shpb fit "$here/$name.json" --data "$data" --out "$out/$name" --workers 2 > "$out/$name.log" 2>&1 || true
  done
done
