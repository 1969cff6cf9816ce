#!/usr/bin/env python3
"""The bonded model's scalings: the static UCS and Brazilian tests of one packing over a grid of
ks/kn (a) and sb/nb (r), each point's E, nu and strengths made dimensionless by the contact values
and the mean particle radius (what the calibration's start reads, solver/calibrate_start.cpp):

    E_n = E r / kn,   UCS_n = UCS r^2 / nb,   TS_n = TS r^2 / nb   (r, kn, nb at the run's scale)

With the genesis pressure in proportion to kn (a fixed genesis overlap 4 sigma_0 r / kn) the packing
is the same at every kn, so E is kn E_n(a, r) and both strengths are nb times theirs.

    studies/calibration/make_scalings.py build/api/shpb > studies/calibration/scalings.csv
    studies/calibration/make_scalings.py --inc studies/calibration/scalings.csv solver/calibrate_scalings.inc

(the second embeds the table in the solver; tests/test_calibrate.cpp checks the two agree). 12.7 x
12.7 mm at resolution scale 3 (2,052 particles), platens 0.05 m/s, the scale-3 contact defaults' kn
and nb with ks = a kn, sb = r nb, friction 0.5, genesis 4.28 GPa; two runs at a time.
"""
import concurrent.futures, json, os, subprocess, sys, tempfile

A = [0.02, 0.1, 0.25, 0.5, 1.0]
R = [0.5, 1.5, 4.0, 10.0, 25.0]
KN, NB = 7.0, 0.95            # MN/m, N at the scene's scale (the scale-3 defaults)
SCALE = 3.0                   # 12.7 x 12.7 mm at resolution scale 3: 2,052 particles
R_MEAN = 0.5 * (0.15 + 0.225) * 1e-3 * SCALE  # the paper's radii 0.15-0.225 mm, scaled (m)
KEYS = ["E_GPa", "nu", "E_elastic_GPa", "nu_elastic", "E_secant50_GPa", "nu_secant50",
        "E_gauge_GPa", "nu_gauge", "E_elastic_gauge_GPa", "nu_elastic_gauge",
        "E_secant50_gauge_GPa", "nu_secant50_gauge", "UCS_MPa", "TS_MPa"]


def point(exe, a, r):
    scene = {"type": "static_ucs",
             "specimen": {"preset": "paper", "resolution_scale": SCALE},
             "contact": {"kn_MN_per_m": KN, "ks_MN_per_m": a * KN, "nb_N": NB, "sb_N": r * NB},
             "loading": {"platen_speed_m_per_s": 0.05}}
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(scene, f)
    try:
        out = subprocess.run(["nice", exe, "calibrate", f.name, "--json"], check=True,
                             capture_output=True, text=True).stdout
    finally:
        os.unlink(f.name)
    j = json.loads(out)
    kn_eff, nb_eff = KN * 1e6 * SCALE, NB * SCALE * SCALE
    row = [a, r]
    for k in KEYS:
        v = j.get(k)
        if v is None:
            row.append(float("nan"))
        elif k.startswith("E_"):
            row.append(v * 1e9 * R_MEAN / kn_eff)
        elif k in ("UCS_MPa", "TS_MPa"):
            row.append(v * 1e6 * R_MEAN ** 2 / nb_eff)
        else:
            row.append(v)
    return row


def main():
    if sys.argv[1] == "--inc":
        text = open(sys.argv[2]).read()
        with open(sys.argv[3], "w") as f:
            f.write("// studies/calibration/scalings.csv (studies/calibration/make_scalings.py --inc)\n")
            f.write('R"csv(' + text + ')csv"\n')
        return
    exe = sys.argv[1]
    grid = [(a, r) for a in A for r in R]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        rows = list(pool.map(lambda p: point(exe, *p), grid))
    names = ["a", "r"] + [k.replace("_GPa", "_n").replace("_MPa", "_n") for k in KEYS]
    print(",".join(names))
    for row in rows:
        print(",".join(f"{v:.6g}" for v in row))


if __name__ == "__main__":
    main()
