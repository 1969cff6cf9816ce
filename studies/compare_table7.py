#!/usr/bin/env python3
"""Writes the comparison of an exported DIF table (shpb study export ID --format csv) with the
paper's Table 7 (../shared/reference/paper_table7_dif.csv) as Markdown: for every Table 7 row our
dynamic strength, three strain rates and DIF next to the paper's, and the ratio ours / paper.
Rows with several seeds are averaged (mean, and the sample standard deviation of the DIF).
Standard library only.  Usage: compare_table7.py OURS.csv PAPER.csv > comparison.md"""
import csv
import statistics
import sys


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def col(row, prefix):
    for key in row:
        if key.startswith(prefix):
            return row[key]
    raise KeyError(prefix)


def main(ours_path, paper_path):
    ours = {}
    for r in rows(ours_path):
        if col(r, "state") != "done":
            continue
        key = (col(r, "wave").replace("wave", ""), float(col(r, "beta_n")), float(col(r, "beta_s")))
        ours.setdefault(key, []).append(r)
    print("| wave | beta'_n | beta'_s | quantity | ours | paper | ours / paper |")
    print("|---|---:|---:|---|---:|---:|---:|")
    fields = [("dynamic strength (MPa)", "dynamic_strength", "dynamic_tensile_strength_MPa"),
              ("strain rate 1 (1/s)", "strain_rate_1", "strain_rate_1_per_s"),
              ("strain rate 2 (1/s)", "strain_rate_2", "strain_rate_2_per_s"),
              ("strain rate 3 (1/s)", "strain_rate_3", "strain_rate_3_per_s"),
              ("DIF", "DIF", "DIF")]
    for p in rows(paper_path):
        key = (p["wave"], float(p["beta_n"]), float(p["beta_s"]))
        runs = ours.get(key, [])
        for label, ours_col, paper_col in fields:
            paper = float(p[paper_col])
            values = [float(col(r, ours_col)) for r in runs if col(r, ours_col) != ""]
            if not values:
                print(f"| {key[0]} | {key[1]:.0f} | {key[2]:.0f} | {label} | (missing) | {paper:g} | |")
                continue
            mean = statistics.fmean(values)
            spread = f" ± {statistics.stdev(values):.2f}" if len(values) > 1 else ""
            print(f"| {key[0]} | {key[1]:.0f} | {key[2]:.0f} | {label} | {mean:.3g}{spread} | {paper:g} | {mean / paper:.2f} |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
