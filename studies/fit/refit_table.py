#!/usr/bin/env python3
"""The paper refit's table and figure from the fits of studies/fit/run_paper_refit.sh.

Usage: studies/fit/refit_table.py OUT_DIR
Reads OUT_DIR/paper-wave2-LAW-ROW/fit.json (LAW filtered or instantaneous, ROW 1270, 2540, 3180),
prints a Markdown table (per law and Table 7 row: the fitted beta' with its interval, then waves 1-3:
the paper's DIF, the model's seed mean at the fitted beta' with its range over the interval, strain
rate (2) and how many seeds were lower bounds) and writes OUT_DIR/refit.svg (gnuplot): DIF against
strain rate (2), the paper's points and both laws' fitted predictions.
"""
import csv
import json
import os
import subprocess
import sys

PAPER = os.path.join(os.path.dirname(__file__), "..", "reference", "paper_table7_dif.csv")


def paper_rows():
    rows = {}
    with open(PAPER) as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):
            rows[(int(r["wave"]), int(r["beta_n"]), int(r["beta_s"]))] = r
    return rows


def main(out):
    paper = paper_rows()
    print("| law | Table 7 row beta' | fitted beta'_n = beta'_s (95 % interval) | wave | paper DIF | paper rate (2), 1/s "
          "| model DIF at the fit, seed mean +- s.e. (over the interval) | model rate (2), 1/s | lower bounds | model / paper |")
    print("|---|---:|---|---:|---:|---:|---|---:|---:|---:|")
    series = {}
    for law in ("filtered", "instantaneous"):
        for row in (1270, 2540, 3180):
            path = os.path.join(out, f"paper-wave2-{law}-{row}", "fit.json")
            if not os.path.exists(path):
                continue
            j = json.load(open(path))
            p = j["parameters"][0]
            lo, hi = p["interval"]
            fit_text = f"{p['value']:.4g} ({lo:.4g} to {hi:.4g})" if lo is not None else f"{p['value']:.4g}"
            entries = [(t, "fitted") for t in j["fitted"]] + [(t, "held out") for t in j["held_out"]]
            entries.sort(key=lambda e: e[0]["label"])
            for t, role in entries:
                wave = int(t["label"].split("wave ")[1][0])
                ref = paper[(wave, row * 100, row * 100)]
                s = t["at_answer"]
                ends = t.get("at_interval_ends")
                model = f"{s['mean']:.3g} +- {s['se']:.2g}" + (f" ({ends[0]:.3g} to {ends[1]:.3g})" if ends else "") + \
                    (" (fitted)" if role == "fitted" else "")
                rate = s.get("strain_rate_2_per_s")
                print(f"| {law} | {row / 100:g}e4 | {fit_text} | {wave} | {ref['DIF']} | {ref['strain_rate_2_per_s']} | {model} | "
                      f"{rate:.3g} | {s['n_lower_bound']} of {s['n']} | {s['mean'] / float(ref['DIF']):.2f} |"
                      if rate is not None else
                      f"| {law} | {row / 100:g}e4 | {fit_text} | {wave} | {ref['DIF']} | {ref['strain_rate_2_per_s']} | {model} | "
                      f" | {s['n_lower_bound']} of {s['n']} | {s['mean'] / float(ref['DIF']):.2f} |")
                if rate is not None:
                    series.setdefault(law, []).append((rate, s["mean"], s["se"], s["n_lower_bound"] > 0))
    dat = os.path.join(out, "refit.dat")
    with open(dat, "w") as f:
        for r in sorted(paper.values(), key=lambda r: float(r["strain_rate_2_per_s"])):
            if r["beta_n"] == r["beta_s"] and int(r["beta_n"]) in (127000, 254000, 318000):
                f.write(f"{r['strain_rate_2_per_s']} {r['DIF']}\n")
        f.write("\n\n")
        for law in ("filtered", "instantaneous"):
            for x, y, e, b in series.get(law, []):
                f.write(f"{x} {y} {e} {1 if b else 0}\n")
            f.write("\n\n")
    gp = os.path.join(out, "refit.gp")
    with open(gp, "w") as f:
        f.write(f"set terminal svg size 800,560 dynamic font 'Helvetica,12'\nset output '{os.path.join(out, 'refit.svg')}'\n"
                "set logscale xy\nset grid\nset key top left noenhanced\n"
                "set xlabel 'strain rate, method (2) [1/s]'\nset ylabel 'DIF [-]'\n"
                "set title 'beta'' fitted to the paper''s wave 2 DIF (scale 3, seeds 1-3); waves 1 and 3 predicted' noenhanced\n"
                f"plot '{dat}' index 0 with points pt 6 ps 1.5 lc rgb '#555555' title 'Table 7 (paper), rows 12.7-31.8e4', "
                f"'{dat}' index 1 using 1:2:3 with yerrorbars pt 7 lc rgb '#1f77b4' title 'filtered law (default), fitted', "
                f"'{dat}' index 2 using 1:2:3 with yerrorbars pt 5 lc rgb '#d62728' title 'instantaneous law (paper), fitted', "
                f"'{dat}' index 1 using 1:($4 > 0 ? $2 : 1/0) with points pt 8 ps 2.2 lc rgb '#000000' title 'lower bound in some seed', "
                f"'{dat}' index 2 using 1:($4 > 0 ? $2 : 1/0) with points pt 8 ps 2.2 lc rgb '#000000' notitle\n")
    subprocess.run(["gnuplot", gp], check=False)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fits")
