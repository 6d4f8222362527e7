#!/usr/bin/env python3
"""Markdown table of the minimum inter-UAV distance of `teleswarm sweep` CSVs, side by side.

    python3 tools/min_distance_table.py COLUMN... --sweep LABEL=SWEEP.csv... [--label TEXT]

One row per combination of the COLUMNs' values (swept `--set` keys, as the CSV header names
them), in the first CSV's order; one column per --sweep: the smallest `min_inter_uav_distance_m`
over the seeds of that combination (docs/summary.md), with the number of seeds when there are
several. Every CSV must have run the same combinations. Standard library only.
"""

import argparse
import csv
import sys


def read(path, columns):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{path}: no runs")
    for c in columns + ["min_inter_uav_distance_m"]:
        if c not in rows[0]:
            sys.exit(f"{path}: no column `{c}`")
    out = {}
    for r in rows:
        out.setdefault(" ".join(r[c] for c in columns), []).append(float(r["min_inter_uav_distance_m"]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("column", nargs="+")
    ap.add_argument("--sweep", action="append", required=True, help="LABEL=SWEEP.csv, repeatable")
    ap.add_argument("--label", help="the header of the COLUMNs' values")
    args = ap.parse_args()
    sweeps = []
    for s in args.sweep:
        label, sep, path = s.partition("=")
        if not sep:
            sys.exit(f"--sweep {s}: expected LABEL=SWEEP.csv")
        sweeps.append((label, read(path, args.column)))
    values = list(sweeps[0][1])
    for label, by_value in sweeps[1:]:
        if list(by_value) != values:
            sys.exit(f"--sweep {label}: not the same values of {' '.join(args.column)} as {sweeps[0][0]}")
    print("| " + " | ".join([args.label or " ".join(args.column)] + [f"{l}: min distance (m)" for l, _ in sweeps]) + " |")
    print("| --- |" + " ---: |" * len(sweeps))
    for v in values:
        cells = []
        for _, by_value in sweeps:
            d = by_value[v]
            cells.append(f"{min(d):.3f}" + (f" ({len(d)} seeds)" if len(d) > 1 else ""))
        print(f"| `{v}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
