#!/usr/bin/env python3
"""Seconds until each method's pearson is within a tolerance of the value its run reports, from a
sweep's cell folders (their metrics.csv with the per-epoch pearson of train.ground_truth_every
and their summary.json), mean over the seeds per world and method, beside the mean wall time.

    python3 scripts/tables/time_to_accuracy.py runs/scale/s64 [--tolerance 0.01]

Time is counted as the curve plots count it (crates/experiments/src/sweep/curves.rs): the time a
run spent outside its reported model's epochs first, then each epoch's seconds. A diagnostic that
reads the ground truth: nothing chooses anything from it.
"""

import argparse
import csv
import json
import statistics as st
from pathlib import Path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep", type=Path, help="a sweep's output folder (its cells/)")
    ap.add_argument("--tolerance", type=float, default=0.01)
    a = ap.parse_args()
    rows = {}
    for cell in sorted((a.sweep / "cells").iterdir()):
        cfg = dict(part.split("=", 1) for part in cell.name.split(","))
        summary = json.loads((cell / "summary.json").read_text())
        metrics = list(csv.DictReader((cell / "metrics.csv").open()))
        epochs = sum(float(r["seconds"]) for r in metrics)
        t = max(0.0, summary["wall_seconds"] - epochs)
        reached = summary["wall_seconds"]
        for r in metrics:
            t += float(r["seconds"])
            if r.get("pearson") and abs(float(r["pearson"]) - summary["pearson"]) <= a.tolerance:
                reached = t
                break
        key = (cfg.get("world", ""), cfg.get("method", summary["method"]))
        rows.setdefault(key, []).append((reached, summary["wall_seconds"]))
    print(f"| world | method | n | seconds to within {a.tolerance} of the reported pearson | wall seconds |")
    print("|---|---|---|---|---|")
    for (world, method), v in sorted(rows.items()):
        print(f"| {world} | {method} | {len(v)} | {st.mean(x for x, _ in v):.1f} | {st.mean(w for _, w in v):.1f} |")


if __name__ == "__main__":
    main()
