#!/bin/bash
# Alternating A/B of the threads inside one run: BASE (another shpb build) against SHPB, 2 threads
# then 1, 200 steps on the ~1/8 specimen tiled 2 x 2 x 2 (50,864 particles), ROUNDS rounds.
# OMP_WAIT_POLICY (passive unless set) matters only to a BASE built with OpenMP threads (before the
# task pool): on an oversubscribed machine its spinning waits collapse.
SHPB=${SHPB:-build/api/shpb}; BASE=${BASE:?set BASE to the binary to compare with}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}
for rep in $(seq 1 ${ROUNDS:-2}); do
  for t in 2 1; do
    for b in base new; do
      bin=$BASE; [ $b = new ] && bin=$SHPB
      "$bin" bench --particles 4100 --tile 2 --steps 200 --threads $t --json > ab_${b}_t${t}_r${rep}.json 2>&1
      python3 -c "import json; j=json.load(open('ab_${b}_t${t}_r${rep}.json')); print('$b t$t r$rep', j['particles'], round(j['ns_per_contact_step'],1), round(j['peak_rss_MB'],1), j.get('state_bytes_per_particle'), flush=True)"
    done
  done
done
