#!/usr/bin/env python3
"""Markdown table of the per-fault figures of a `teleswarm sweep` CSV (docs/experiments.md).

    python3 tools/recovery_table.py SWEEP.csv COLUMN... [--fault N] [--label TEXT]...

One row per combination of the COLUMNs' values (swept `--set` keys, as the CSV header names them),
in the CSV's order; every figure is the median over the seeds of that value, with the range (min..max) beside it.
`faults.N.*` are the figures of fault N (default 0) in summary.json (docs/summary.md, "faults").
A recovery time that is empty in a row (the error never got back under 0.1 m) is counted as
"never" and left out of the median. Standard library only.
"""

import argparse
import csv
import statistics
import sys

FIGURES = [
    ("detection_latency_s", "detection (s)", 3),
    ("time_to_topology_s", "new topology (s)", 3),
    ("topology_links", "links", 0),
    ("peak_formation_error_m", "peak error (m)", 3),
    ("recovery_time_s", "recovery < 0.1 m (s)", 2),
    ("messages.sent", "messages sent", 0),
    ("messages.undelivered", "undelivered", 0),
]


def cell(values, digits):
    if not values:
        return "-"
    fmt = lambda x: f"{x:.{digits}f}"
    med = statistics.median(values)
    lo, hi = min(values), max(values)
    return fmt(med) if lo == hi else f"{fmt(med)} ({fmt(lo)}..{fmt(hi)})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("column", nargs="+")
    ap.add_argument("--fault", type=int, default=0)
    ap.add_argument("--label", action="append", default=[], help="a header per COLUMN, in order")
    args = ap.parse_args()
    with open(args.csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{args.csv}: no runs")
    for c in args.column:
        if c not in rows[0]:
            sys.exit(f"{args.csv}: no column `{c}` (swept keys come right after `seed`)")
    if len(args.label) > len(args.column):
        sys.exit("more --label than COLUMNs")
    prefix = f"faults.{args.fault}."
    if prefix + "peak_formation_error_m" not in rows[0]:
        sys.exit(f"{args.csv}: no fault {args.fault} in the summaries")
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[c] for c in args.column), []).append(r)
    labels = args.label + args.column[len(args.label):]
    head = labels + ["seeds"] + [h for _, h, _ in FIGURES] + ["never recovered"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join(" --- " for _ in head) + "|")
    for value, rs in groups.items():
        cells = list(value) + [str(len(rs))]
        for key, _, digits in FIGURES:
            vals = [float(r[prefix + key]) for r in rs if r.get(prefix + key, "") != ""]
            cells.append(cell(vals, digits))
        never = sum(1 for r in rs if r[prefix + "recovery_time_s"] == "")
        cells.append(str(never))
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
