#!/usr/bin/env python3
"""The contact-bonded model's reach in nu at the particle counts users run: the static UCS of the
12.7 x 12.7 mm specimen at resolution scales 6, 4.5 and 3 (256, 608 and 2,052 particles) over small
ks/kn (kn 7.0 MN/m, ks = a kn, the other contact keys the defaults), per packing seed; one line per
run: scale, seed, a, particles, elastic gauge nu, elastic gauge E (GPa), elastic platen nu.

    studies/calibration/nu_reach.py build/api/shpb 6,4.5 0.1,0.02,0.01,0.005,0.002,0.001 1,2,3
    studies/calibration/nu_reach.py build/api/shpb 3 0.1,0.02,0.005,0.001 1,2

solver/calibrate_start.cpp nu_offset() holds the seed means less the scalings table's nu.
"""
import json, os, subprocess, sys, tempfile


def main():
    exe = sys.argv[1]
    scales = [float(s) for s in sys.argv[2].split(",")]
    ratios = [float(a) for a in sys.argv[3].split(",")]
    seeds = [int(s) for s in sys.argv[4].split(",")]
    for scale in scales:
        for seed in seeds:
            for a in ratios:
                scene = {"type": "static_ucs",
                         "specimen": {"preset": "paper", "resolution_scale": scale, "seed": seed},
                         "contact": {"kn_MN_per_m": 7.0, "ks_MN_per_m": a * 7.0},
                         "loading": {"platen_speed_m_per_s": 0.05}}
                with tempfile.TemporaryDirectory() as d:
                    with open(os.path.join(d, "scene.json"), "w") as f:
                        json.dump(scene, f)
                    subprocess.run(["nice", exe, "run", os.path.join(d, "scene.json"), "--out", os.path.join(d, "out")],
                                   check=True, capture_output=True)
                    with open(os.path.join(d, "out", "result.json")) as f:
                        r = json.load(f)
                print(scale, seed, a, r["particles"], r["nu_elastic_gauge"], r["E_elastic_gauge_GPa"], r["nu_elastic"],
                      flush=True)


if __name__ == "__main__":
    main()
