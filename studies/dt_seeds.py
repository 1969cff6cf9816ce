#!/usr/bin/env python3
"""The time-step convergence of one Table 7 row over packing seeds (docs/results.md, "The time step at
the paper's resolution"). For every seed and every solver.dt_safety it writes the scene (the base of
studies/paper-table7.json with the row's wave and beta' pair, specimen.seed and solver.dt_safety
set), runs it with `shpb run --packing-cache`, JOBS at a time, and then prints one CSV line per run
and a summary: the seed means at each step and the change per halving, both as the change of the
means and as the mean of the seeds' own (paired) changes, each with its standard error.
A run whose DIR/result.json exists is not run again, so the script resumes and can add seeds.
Standard library only.
Usage: dt_seeds.py OUT --wave wave2 --beta 318000,318000 --seeds 1-7 --dt 0.8,0.4,0.2,0.1
                   [--jobs 2] [--shpb build/api/shpb] [--packings OUT/packings]"""
import argparse
import concurrent.futures
import json
import math
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def seed_list(text):
    seeds = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            sys.exit(f"dt_seeds.py: --seeds: '{text}' is not a list of seeds or ranges (e.g. 1-7 or 1,3,5)")
        if a < 0 or b < a:
            sys.exit(f"dt_seeds.py: --seeds: range '{part}' is empty or negative")
        seeds.extend(range(a, b + 1))
    return seeds


def number_list(text, name):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        sys.exit(f"dt_seeds.py: --{name}: '{text}' is not a comma-separated list of numbers")
    return values


def scene(base, wave, beta_n, beta_s, seed, dt):
    s = json.loads(json.dumps(base))
    s["specimen"]["seed"] = seed
    s["wave"] = {"preset": wave}
    s["contact"] = {"beta_n": beta_n, "beta_s": beta_s}
    s["solver"] = {"dt_safety": dt}
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--wave", required=True, choices=["wave1", "wave2", "wave3"])
    ap.add_argument("--beta", required=True, help="beta_n,beta_s (s/m)")
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--dt", required=True, help="solver.dt_safety values, coarsest first")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--shpb", default=os.path.join(HERE, "..", "build", "api", "shpb"))
    ap.add_argument("--packings")
    a = ap.parse_args()
    beta = number_list(a.beta, "beta")
    if len(beta) != 2 or min(beta) < 0:
        sys.exit(f"dt_seeds.py: --beta: '{a.beta}' must be two non-negative numbers beta_n,beta_s")
    dts = number_list(a.dt, "dt")
    if any(not 0 < d <= 1 for d in dts):
        sys.exit(f"dt_seeds.py: --dt: '{a.dt}': each dt_safety must be in (0, 1]")
    if a.jobs < 1:
        sys.exit(f"dt_seeds.py: --jobs: {a.jobs}: expected at least 1")
    seeds = seed_list(a.seeds)
    base = json.load(open(os.path.join(HERE, "paper-table7.json")))["base"]
    packings = a.packings or os.path.join(a.out, "packings")
    os.makedirs(os.path.join(a.out, "scenes"), exist_ok=True)
    os.makedirs(packings, exist_ok=True)

    def name(seed, dt):
        return f"{a.wave}_s{seed}_dt{dt:g}"

    def run(seed, dt):
        n = name(seed, dt)
        result = os.path.join(a.out, "runs", n, "result.json")
        if os.path.exists(result):
            return n, 0
        path = os.path.join(a.out, "scenes", n + ".json")
        with open(path, "w") as f:
            json.dump(scene(base, a.wave, beta[0], beta[1], seed, dt), f, indent=1)
        with open(os.path.join(a.out, n + ".log"), "w") as log:
            rc = subprocess.call([a.shpb, "run", path, "--out", os.path.join(a.out, "runs", n),
                                  "--packing-cache", packings], stdout=log, stderr=subprocess.STDOUT)
        return n, rc

    # The finest step of each seed first: the longest runs start at once and each seed's packing is
    # made by one run only (seeds differ between the runs in flight whenever jobs <= seeds).
    order = [(s, d) for d in sorted(dts) for s in seeds]
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
        for n, rc in pool.map(lambda p: run(*p), order):
            if rc != 0:
                print(f"dt_seeds.py: {n} failed (exit {rc}); see {os.path.join(a.out, n + '.log')}", file=sys.stderr)

    strength = {}
    print("wave,beta_n,beta_s,seed,dt_safety,steps,wall_s,dynamic_strength_MPa")
    for s in seeds:
        for d in dts:
            result = os.path.join(a.out, "runs", name(s, d), "result.json")
            if not os.path.exists(result):
                continue
            r = json.load(open(result))
            strength[s, d] = r["dynamic_strength_MPa"]
            print(f"{a.wave},{beta[0]:g},{beta[1]:g},{s},{d:g},{r['steps']},{r['wall_s']:.1f},{r['dynamic_strength_MPa']:.4f}")

    def mean_se(values):
        m = statistics.mean(values)
        return m, (statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else float("nan"))

    print("# summary: dt_safety, seeds, mean strength (MPa) +- s.e.")
    for d in dts:
        v = [strength[s, d] for s in seeds if (s, d) in strength]
        if v:
            m, se = mean_se(v)
            print(f"# {d:g}, {len(v)}, {m:.2f} +- {se:.2f}")
    print("# change per step: seeds run at both; change of the means; mean of the paired changes +- s.e. (%)")
    for d0, d1 in zip(dts, dts[1:]):
        both = [s for s in seeds if (s, d0) in strength and (s, d1) in strength]
        if len(both) < 2:
            continue
        m0 = statistics.mean(strength[s, d0] for s in both)
        m1 = statistics.mean(strength[s, d1] for s in both)
        pm, pse = mean_se([100 * (strength[s, d1] / strength[s, d0] - 1) for s in both])
        print(f"# {d0:g} -> {d1:g}, {len(both)}, {100 * (m1 / m0 - 1):+.2f}, {pm:+.2f} +- {pse:.2f}")


if __name__ == "__main__":
    main()
