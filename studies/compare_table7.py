#!/usr/bin/env python3
"""Writes the comparison of exported DIF tables (shpb study export ID --format csv) with the paper's
Table 7 (studies/reference/paper_table7_dif.csv) as Markdown: for every Table 7 row our dynamic
strength, three strain rates and DIF next to the paper's, and the ratio ours / paper, one pair of
columns per table (e.g. one per rate law). Rows with several seeds are averaged (mean, and the
sample standard deviation). A strength or DIF that is a lower bound (the export's dif_is_lower_bound:
the pulse or the particle window set the peak, not the specimen's failure) is marked ">=", or "(k/n
bounds)" when only some of a row's seeds are; an export without that column is not marked. Standard
library only.
Usage: compare_table7.py OURS.csv PAPER.csv > comparison.md
       compare_table7.py PAPER.csv LABEL=OURS.csv [LABEL=OURS.csv ...] > comparison.md"""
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


def load(path):
    ours = {}
    for r in rows(path):
        if col(r, "state") != "done":
            continue
        key = (col(r, "wave").replace("wave", ""), float(col(r, "beta_n")), float(col(r, "beta_s")))
        ours.setdefault(key, []).append(r)
    return ours


# (quantity, our column's prefix, the paper's column, whether a lower bound of the peak bounds it)
FIELDS = [("dynamic strength (MPa)", "dynamic_strength", "dynamic_tensile_strength_MPa", True),
          ("strain rate 1 (1/s)", "strain_rate_1", "strain_rate_1_per_s", False),
          ("strain rate 2 (1/s)", "strain_rate_2", "strain_rate_2_per_s", False),
          ("strain rate 3 (1/s)", "strain_rate_3", "strain_rate_3_per_s", False),
          ("DIF", "DIF", "DIF", True)]


def bound_mark(runs):
    """">= " when every run is a lower bound, " (k/n bounds)" suffix text when some are; "" otherwise
    or when the export has no dif_is_lower_bound column."""
    flags = [r["dif_is_lower_bound"] for r in runs if "dif_is_lower_bound" in r]
    if not flags:
        return "", ""
    bounds = sum(1 for f in flags if f.strip().lower() in ("true", "yes", "1"))
    if bounds == len(flags):
        return ">= ", ""
    if bounds:
        return "", f" ({bounds}/{len(flags)} bounds)"
    return "", ""


def main(paper_path, tables):
    loaded = [(label, load(path)) for label, path in tables]
    marked = False  # whether any value was marked as a lower bound
    head = "| wave | beta'_n | beta'_s | quantity | paper |"
    rule = "|---|---:|---:|---|---:|"
    for label, _ in loaded:
        head += f" {label} | {label} / paper |"
        rule += "---:|---:|"
    print(head)
    print(rule)
    for p in rows(paper_path):
        key = (p["wave"], float(p["beta_n"]), float(p["beta_s"]))
        for name, ours_col, paper_col, bounded in FIELDS:
            paper = float(p[paper_col])
            line = f"| {key[0]} | {key[1]:.0f} | {key[2]:.0f} | {name} | {paper:g} |"
            for _, ours in loaded:
                runs = ours.get(key, [])
                values = [float(col(r, ours_col)) for r in runs if col(r, ours_col) != ""]
                if not values:
                    line += " (missing) | |"
                    continue
                mean = statistics.fmean(values)
                spread = f" ± {statistics.stdev(values):.2f}" if len(values) > 1 else ""
                before, after = bound_mark(runs) if bounded else ("", "")
                marked = marked or bool(before or after)
                line += f" {before}{mean:.3g}{spread}{after} | {before}{mean / paper:.2f} |"
            print(line)
    if marked:
        print()
        print(">=: a lower bound: the incident pulse or the particle window set the peak, not the specimen's "
              "failure (the export's dif_is_lower_bound); a table whose export has no such column is not marked.")


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) == 2 and "=" not in args[0] and "=" not in args[1]:
        main(args[1], [("ours", args[0])])
    elif len(args) >= 2 and all("=" in a for a in args[1:]):
        main(args[0], [tuple(a.split("=", 1)) for a in args[1:]])
    else:
        sys.exit(__doc__)
