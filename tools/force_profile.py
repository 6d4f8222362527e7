#!/usr/bin/env python3
"""Markdown table of the feedback force |f_m| over a run's time windows, from its run directory.

    python3 tools/force_profile.py RUN_DIR [--limit 3.3]

The windows come from summary.json's `obstacle_passages` (docs/summary.md): before the first
obstacle's neighbourhood is entered, at each obstacle (from its `entered_at_s` to its `left_at_s`),
between two obstacles, and after the last. Per window, from the traces (trace/operator.csv and
every trace/uav<N>.csv, at time.trace_rate_hz): the largest |f_m| and when, the mean |f_m|, the
largest |F_e| = |sum_i f_i^e| (the environment's force on the whole swarm, the `fobs_*` columns) and
the largest stylus displacement from the hand's reference |q_m - p_ref| (how far the hand gives
way). Then the run's largest |f_m|, where it is, and its share of --limit. Standard library only.
"""

import argparse
import csv
import glob
import json
import math
import os
import sys


def norm(row, prefix):
    return math.sqrt(sum(float(row[prefix + a]) ** 2 for a in "xyz"))


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def windows(passages, end):
    """(label, start, stop) covering [0, end], from the passages sorted by entry."""
    spans = sorted((p["entered_at_s"], p["left_at_s"] or end, name) for name, p in passages.items() if p)
    out, t = [], 0.0
    for i, (a, b, name) in enumerate(spans):
        if a > t:
            out.append(("before " + name if i == 0 else "between", t, a))
        out.append(("at " + name, a, b))
        t = max(t, b)
    if t < end:
        out.append(("after", t, end))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--limit", type=float, default=3.3, help="the device's largest force, N")
    args = ap.parse_args()
    summary = json.load(open(os.path.join(args.run_dir, "summary.json")))
    op = read(os.path.join(args.run_dir, "trace", "operator.csv"))
    uavs = [read(p) for p in sorted(glob.glob(os.path.join(args.run_dir, "trace", "uav*.csv")))]
    if not op or not uavs:
        sys.exit(f"{args.run_dir}: no traces")
    rows = []
    for k, r in enumerate(op):
        env = [sum(float(u[k]["fobs_" + a]) for u in uavs if k < len(u)) for a in "xyz"]
        slip = math.sqrt(sum((float(r["qm_" + a]) - float(r["ref_" + a])) ** 2 for a in "xyz"))
        rows.append((float(r["t_s"]), norm(r, "fm_"), math.sqrt(sum(e * e for e in env)), slip))
    end = rows[-1][0]
    print("| window | from (s) | to (s) | max \\|f_m\\| (N) | at (s) | mean \\|f_m\\| (N) | max \\|F_e\\| (N) | max \\|q_m - p_ref\\| (mm) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    best = None
    for label, a, b in windows(summary["obstacle_passages"], end):
        w = [x for x in rows if a <= x[0] <= b]
        if not w:
            continue
        top = max(w, key=lambda x: x[1])
        mean = sum(x[1] for x in w) / len(w)
        print(f"| {label} | {a:.2f} | {b:.2f} | {top[1]:.3f} | {top[0]:.2f} | {mean:.3f} | "
              f"{max(x[2] for x in w):.3f} | {1000 * max(x[3] for x in w):.1f} |")
        if best is None or top[1] > best[1]:
            best = (label, top[1], top[0])
    print()
    print(f"largest |f_m| in the trace: {best[1]:.3f} N at {best[2]:.2f} s ({best[0]}), "
          f"{100 * best[1] / args.limit:.0f} % of {args.limit} N; summary.json max_feedback_force_n "
          f"(control rate): {summary['max_feedback_force_n']:.3f} N")


if __name__ == "__main__":
    main()
