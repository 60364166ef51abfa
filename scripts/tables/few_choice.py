#!/usr/bin/env python3
"""Tuning round 18's choice (few demonstrations, configs/sweeps/tuning-few.toml): for every
method, each setting's mean pearson / evd over the tuning worlds at every trajectory count, and
M_p / M_e (the means over the counts) that the written rule compares
(scripts/results/tuning/5x5/round18/choice-rule.txt): the pick is the highest M_p, among the
settings within 0.005 of it the lowest M_e.

    python3 scripts/tables/few_choice.py scripts/results/tuning/5x5/round18/results.csv \
        --eligible fairl,fairl-minfold20,fairl-minfold10 > scripts/results/tuning/5x5/round18/choice.md

`--eligible` names FAIRL's settings that pass the shipping check (round 22's rule: the pick among
them ships; by construction for these three, which change no dataset of 100 pairs or more).
"""
import csv
import statistics as st
import sys
from collections import defaultdict

METHODS = [("FAIRL", "fairl"), ("MaxEnt", "maxent"), ("Deep MaxEnt", "deep-maxent")]


def family(setting):
    """The method a setting belongs to: its name's prefix before the change."""
    for _, prefix in reversed(METHODS):
        if setting == prefix or setting.startswith(prefix + "-"):
            return prefix
    raise ValueError(f"setting {setting!r} belongs to no method")


def main(path, eligible):
    cells = defaultdict(lambda: defaultdict(list))  # setting -> trajectories -> [(p, e)]
    for row in csv.DictReader(open(path)):
        cells[row["method"]][int(row["data.generate.trajectories"])].append(
            (float(row["pearson"]), float(row["evd"])))
    counts = sorted({t for per in cells.values() for t in per})
    print("# Tuning rounds 18-23: few demonstrations (5 x 5, tuning seeds 1001-1034)\n")
    print("Each cell: mean pearson / mean evd over the tuning worlds (their number in the header's "
          "n). M_p, M_e: the means over the trajectory counts. The pick (bold): the highest M_p; "
          "among the settings within 0.005 of it, the lowest M_e "
          "(round18/choice-rule.txt, each round written before its cells ran).\n")
    for name, prefix in METHODS:
        settings = [s for s in cells if family(s) == prefix]
        # The shipped config first, then the changes in the order of the sweep's grid.
        settings.sort(key=lambda s: (s != prefix, s))
        scores = {}
        for s in settings:
            ps = [st.mean(p for p, _ in cells[s][t]) for t in counts]
            es = [st.mean(e for _, e in cells[s][t]) for t in counts]
            scores[s] = (ps, es, st.mean(ps), st.mean(es))
        best = max(v[2] for v in scores.values())
        near = [s for s in settings if scores[s][2] >= best - 0.005]
        pick = min(near, key=lambda s: (scores[s][3], s != prefix))
        n = min(len(cells[s][t]) for s in settings for t in counts)
        print(f"## {name}\n")
        print("| setting | " + " | ".join(f"{t} traj." for t in counts) + f" | M_p | M_e | (n = {n}) |")
        print("|---" * (len(counts) + 4) + "|")
        for s in settings:
            ps, es, mp, me = scores[s]
            label = f"**{s}**" if s == pick else s
            row = " | ".join(f"{p:.3f} / {e:.3f}" for p, e in zip(ps, es))
            print(f"| {label} | {row} | {mp:.4f} | {me:.4f} | |")
        print(f"\nPick: **{pick}**" + (" (the shipped config)" if pick == prefix else "") + "\n")
        if prefix == "fairl" and eligible:
            passing = [s for s in settings if s in eligible]
            top = max(scores[s][2] for s in passing)
            near = [s for s in passing if scores[s][2] >= top - 0.005]
            ship = min(near, key=lambda s: (scores[s][3], s != prefix))
            print(f"Round 22's rule, among the settings that pass the shipping check "
                  f"({', '.join(passing)}): **{ship}** (M_p {scores[ship][2]:.4f}, "
                  f"M_e {scores[ship][3]:.4f}).\n")


if __name__ == "__main__":
    args = sys.argv[1:]
    eligible = []
    if "--eligible" in args:
        i = args.index("--eligible")
        eligible = args[i + 1].split(",")
        del args[i:i + 2]
    main(args[0], eligible)
