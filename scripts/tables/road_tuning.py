#!/usr/bin/env python3
"""The table of a road tuning round (configs/sweeps/tuning-road.toml) from its results.csv.

Every candidate's mean ± sd over the seeds of held-out NLL, route jaccard, route match, pearson,
trips' EVD and wall time, and each method's pick by the round's rule: the lowest mean held-out NLL
(heldout.csv's trips). pearson and evd are printed, never used. A candidate's method is the part
of its name before the first setting (`fairl-...`, `maxent-...`, `deep-maxent-...`).

    python3 scripts/tables/road_tuning.py runs/tuning-road/results.csv

Standard library only.
"""

import csv
import statistics
import sys
from collections import defaultdict

COLUMNS = [
    ("heldout_nll", "held-out nll", 4),
    ("route_jaccard", "route jaccard", 3),
    ("route_match", "route match", 3),
    ("pearson", "pearson", 3),
    ("evd", "evd (trips)", 1),
    ("wall_seconds", "wall s", 1),
]


def method_of(candidate):
    return "deep-maxent" if candidate.startswith("deep-maxent") else candidate.split("-")[0]


def cell(values, digits):
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.mean(values):.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    rows = defaultdict(list)
    order = []
    with open(sys.argv[1], newline="") as f:
        for r in csv.DictReader(f):
            if r["candidate"] not in rows:
                order.append(r["candidate"])
            rows[r["candidate"]].append(r)
    missing = [k for k, _, _ in COLUMNS if k not in next(iter(rows.values()))[0]]
    if missing:
        raise SystemExit(f"{sys.argv[1]}: no column {', '.join(missing)} (not a road sweep)")
    nll = {c: statistics.mean(float(r["heldout_nll"]) for r in rows[c]) for c in order}
    picks = {}
    for c in order:
        m = method_of(c)
        if m not in picks or nll[c] < nll[picks[m]]:
            picks[m] = c
    print("| candidate | seeds | " + " | ".join(h for _, h, _ in COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    for c in order:
        values = [cell([float(r[k]) for r in rows[c]], d) for k, _, d in COLUMNS]
        name = f"**{c}** (pick)" if picks[method_of(c)] == c else c
        print(f"| {name} | {len(rows[c])} | " + " | ".join(values) + " |")


if __name__ == "__main__":
    main()
