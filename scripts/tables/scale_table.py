#!/usr/bin/env python3
"""The scale table of docs/results-scale.md (pearson / evd / wall seconds, mean ± sd per world and
method, and FAIRL's wall time over MaxEnt's) from the scale sweep's results.csv files:

    python3 scripts/tables/scale_table.py scripts/results/scale/shard-64-r16/results.csv \
        scripts/results/scale/shard-128-r16/results.csv

A world missing a method prints `-` there.
"""

import csv
import statistics as st
import sys
from collections import defaultdict

METHODS = ["fairl", "fairl-paper", "maxent", "deep-maxent"]


def mean_sd(xs):
    return f"{st.mean(xs):.3f} ± {st.stdev(xs):.3f}" if len(xs) > 1 else f"{xs[0]:.3f}"


def main(paths):
    runs = defaultdict(list)
    for path in paths:
        for r in csv.DictReader(open(path)):
            if r.get("pearson") in (None, ""):
                continue
            runs[(r["world"], r["method"])].append(
                (float(r["pearson"]), float(r["evd"]), float(r["wall_seconds"]))
            )
    worlds = sorted({w for w, _ in runs}, key=lambda w: (int(w.split("-")[1]), w))
    print("| worlds | n | FAIRL default | FAIRL, the paper's network | MaxEnt | Deep MaxEnt "
          "| FAIRL's time / MaxEnt's |")
    print("|---|---|---|---|---|---|---|")
    for w in worlds:
        cells = []
        for m in METHODS:
            xs = runs.get((w, m), [])
            cells.append(
                f"{mean_sd([x[0] for x in xs])} / {mean_sd([x[1] for x in xs])} / "
                f"{st.mean(x[2] for x in xs):.1f} s" if xs else "-"
            )
        f, m = runs.get((w, "fairl"), []), runs.get((w, "maxent"), [])
        ratio = f"{st.mean(x[2] for x in f) / st.mean(x[2] for x in m):.2f}" if f and m else "-"
        print(f"| {w} | {len(f)} | " + " | ".join(cells) + f" | {ratio} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
