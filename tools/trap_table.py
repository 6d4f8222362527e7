#!/usr/bin/env python3
"""The success-rate tables of the trap study from `teleswarm sweep` directories.

    python3 tools/trap_table.py SWEEP_DIR...

Each SWEEP_DIR holds a `sweep.csv` and its `sweep.json` (docs/experiments.md). A run succeeds
when `passed_obstacles` is `true`: every UAV ended beyond the obstacle along the pass axis and
none ever went inside it (docs/summary.md). Prints two Markdown tables:

1. one row per geometry (the `scenario` column), field and parameter setting (the values of the
   sweep's `--set` keys other than `obstacles.field`): runs, successes, the success rate, runs
   that went inside the obstacle (`min_obstacle_clearance_m` < 0), the median passage time
   (`all_passed_at_s`) and the median leader path length to the pass (`leader_path_to_pass_m`)
   over the successful runs, with their range in brackets when they differ, and the smallest
   clearance over all runs;
2. one row per geometry: for each field, the best success rate over its settings and how many of
   its settings reach it.

Standard library only.
"""

import csv
import json
import os
import statistics
import sys

SHORT = {
    "obstacles.potential_field.eta": "eta",
    "obstacles.potential_field.influence_m": "rho_0",
    "obstacles.potential_field.min_clearance_m": "rho_min",
    "obstacles.list[0].flux": "W",
}


def read_sweep(directory):
    """The rows of one sweep and the keys it swept (other than the field)."""
    with open(os.path.join(directory, "sweep.json")) as f:
        axes = [a["key"] for a in json.load(f)["axes"]]
    with open(os.path.join(directory, "sweep.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{directory}: no runs")
    for c in ["scenario", "field", "passed_obstacles", "all_passed_at_s", "leader_path_to_pass_m", "min_obstacle_clearance_m"]:
        if c not in rows[0]:
            sys.exit(f"{directory}/sweep.csv: no column `{c}` (a sweep from before leader_path_to_pass_m?)")
    return rows, [k for k in axes if k != "obstacles.field"]


def median_range(values, digits):
    """`median (lo..hi)`, or `-` without values."""
    if not values:
        return "-"
    m = f"{statistics.median(values):.{digits}f}"
    lo, hi = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return m if lo == hi else f"{m} ({lo}..{hi})"


def groups(directories):
    """(geometry, field, setting) -> rows, in the order first met."""
    out = {}
    for d in directories:
        rows, keys = read_sweep(d)
        for r in rows:
            setting = " ".join(f"{SHORT.get(k, k)}={r[k]}" for k in keys) or "defaults"
            out.setdefault((r["scenario"], r["field"], setting), []).append(r)
    # Geometry by geometry (in the order first met), the potential field first.
    geometries = list(dict.fromkeys(g for g, _, _ in out))
    order = {k: i for i, k in enumerate(out)}
    keys = sorted(out, key=lambda k: (geometries.index(k[0]), k[1] != "potential", order[k]))
    return {k: out[k] for k in keys}


def success(r):
    return r["passed_obstacles"] == "true"


def detail_table(by_group):
    print("| geometry | field | setting | runs | passed | success | inside | passage time (s) | leader path to pass (m) | min clearance (m) |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for (geometry, field, setting), rows in by_group.items():
        ok = [r for r in rows if success(r)]
        inside = sum(1 for r in rows if r["min_obstacle_clearance_m"] and float(r["min_obstacle_clearance_m"]) < 0)
        times = [float(r["all_passed_at_s"]) for r in ok]
        paths = [float(r["leader_path_to_pass_m"]) for r in ok]
        clearance = min(float(r["min_obstacle_clearance_m"]) for r in rows)
        print(
            f"| {geometry} | {field} | {setting} | {len(rows)} | {len(ok)} | {len(ok) / len(rows):.2f} | {inside} | "
            f"{median_range(times, 1)} | {median_range(paths, 1)} | {clearance:.3f} |"
        )


def best_table(by_group):
    best = {}
    for (geometry, field, _), rows in by_group.items():
        rate = sum(1 for r in rows if success(r)) / len(rows)
        b = best.setdefault(geometry, {}).setdefault(field, [0.0, 0, 0])
        if rate > b[0]:
            b[0], b[1] = rate, 0
        b[1] += rate == b[0]
        b[2] += 1
    fields = sorted({f for g in best.values() for f in g}, key=lambda f: (f != "potential", f))
    print("| geometry | " + " | ".join(f"{f}: best success (settings reaching it)" for f in fields) + " |")
    print("| --- |" + " ---: |" * len(fields))
    for geometry, by_field in best.items():
        cells = [f"{by_field[f][0]:.2f} ({by_field[f][1]} of {by_field[f][2]})" if f in by_field else "-" for f in fields]
        print(f"| {geometry} | " + " | ".join(cells) + " |")


def main():
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        sys.exit(__doc__)
    by_group = groups(sys.argv[1:])
    detail_table(by_group)
    print()
    best_table(by_group)


if __name__ == "__main__":
    main()
