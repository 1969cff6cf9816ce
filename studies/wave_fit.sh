#!/bin/bash
# wave_fit.sh NAME 'EXPR' DURATION_US [SEED]: one beta' = 0 Brazilian SHPB run at resolution scale 3
# with an incident wave sigma(t) = EXPR (MPa, Python expression in t in us, math imported), sampled
# every 0.5 us into NAME.csv; prints the strength, rates (1) and (2), their ratio and the
# equilibrium error (docs/scenes.md, fitting the presets). SHPB=path/to/shpb overrides the
# binary; runs go to NAME/ beside NAME.json, packings to ./packings.
# e.g. studies/wave_fit.sh w1_toe 'min(298*0.03*t/37, 298) if t < 37 else min(298, 298*0.03 + 298*0.97*(t-37)/80) if t < 177 else 298*max(0, (237-t)/60)' 237
set -euo pipefail
name=$1 expr=$2 duration=$3 seed=${4:-1}
shpb=${SHPB:-$(dirname "$0")/../build/api/shpb}
python3 -c "
import math
f = lambda t: $expr
print('time_us,stress_MPa')
for i in range(int($duration / 0.5) + 1):
    print('%g,%g' % (0.5 * i, max(0.0, f(0.5 * i))))" > "$name.csv"
cat > "$name.json" <<JSON
{"type": "shpb_brazilian", "specimen": {"preset": "paper", "resolution_scale": 3, "seed": $seed},
 "contact": {"beta_n": 0, "beta_s": 0}, "wave": {"shape": "csv", "file": "$PWD/$name.csv"}}
JSON
"$shpb" run "$name.json" --out "$name" --packing-cache packings > "$name.log" 2>&1
python3 -c "
import json
r = json.load(open('$name/result.json'))
r1, r2 = r['strain_rate_1_per_s'], r['strain_rate_2_per_s']
print('$name seed $seed: strength %.2f MPa, rate (1) %.2f 1/s, rate (2) %.2f 1/s, ratio %.3f, equilibrium error %.2f'
      % (r['dynamic_strength_MPa'], r1, r2, r2 / r1, r['equilibrium_error']))"
