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

Round 29 (the baselines' settings of rounds 18-23 and 29 together, round29/choice-rule.txt): several
results.csv files, each named by its round (`--rounds`, a column of the tables), and only some methods
(`--methods`):

    python3 scripts/tables/few_choice.py scripts/results/tuning/5x5/round18/results.csv \
        scripts/results/tuning/5x5/round29/results.csv --rounds 18-23,29 \
        --methods maxent,deep-maxent > scripts/results/tuning/5x5/round29/choice.md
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


def main(paths, eligible, rounds=None, methods=None):
    cells = defaultdict(lambda: defaultdict(list))  # setting -> trajectories -> [(p, e)]
    round_of = {}  # setting -> the round of the first file that has it
    again = defaultdict(list)  # setting -> the later rounds that ran it again
    seen = {}  # (setting, cell) -> (pearson, evd), as written
    for i, path in enumerate(paths):
        for row in csv.DictReader(open(path)):
            setting, key = row["method"], (row["method"], row["cell"])
            value = (row["pearson"], row["evd"])
            if setting in round_of and round_of[setting] != i:
                # The same setting run again by a later round counts once, from the first
                # round that ran it, and only if every cell gave the same figures.
                if seen.get(key) != value:
                    raise ValueError(f"setting {setting!r} is in two files with other figures")
                if i not in again[setting]:
                    again[setting].append(i)
                continue
            round_of[setting] = i
            seen[key] = value
            cells[setting][int(row["data.generate.trajectories"])].append(
                (float(row["pearson"]), float(row["evd"])))
    counts = sorted({t for per in cells.values() for t in per})
    if rounds is None:
        print("# Tuning rounds 18-23: few demonstrations (5 x 5, tuning seeds 1001-1034)\n")
        print("Each cell: mean pearson / mean evd over the tuning worlds (their number in the "
              "header's n). M_p, M_e: the means over the trajectory counts. The pick (bold): the "
              "highest M_p; among the settings within 0.005 of it, the lowest M_e "
              "(round18/choice-rule.txt, each round written before its cells ran).\n")
    else:
        print(f"# Tuning rounds {', '.join(rounds)}: few demonstrations (5 x 5, tuning seeds "
              "1001-1034)\n")
        print("Each cell: mean pearson / mean evd over the tuning worlds (their number in the "
              "header's n). M_p, M_e: the means over the trajectory counts. The pick (bold): the "
              "highest M_p over the settings of every round together; among the settings within "
              "0.005 of it, the lowest M_e, ties to the earlier round (round29/choice-rule.txt, "
              "written before round 29's cells ran). The settings are sorted by M_p.\n")
    for name, prefix in METHODS:
        if methods is not None and prefix not in methods:
            continue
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
        pick = min(near, key=lambda s: (scores[s][3], s != prefix, round_of[s]))
        n = min(len(cells[s][t]) for s in settings for t in counts)
        print(f"## {name}\n")
        if rounds is None:
            print("| setting | " + " | ".join(f"{t} traj." for t in counts)
                  + f" | M_p | M_e | (n = {n}) |")
            print("|---" * (len(counts) + 4) + "|")
        else:
            settings.sort(key=lambda s: (-scores[s][2], scores[s][3], round_of[s], s))
            print("| setting | round | " + " | ".join(f"{t} traj." for t in counts)
                  + f" | M_p | M_e | (n = {n}) |")
            print("|---" * (len(counts) + 5) + "|")
        for s in settings:
            ps, es, mp, me = scores[s]
            label = f"**{s}**" if s == pick else s
            if rounds is not None:
                label += f" | {rounds[round_of[s]]}" + "".join(
                    f" (run again in {rounds[i]}, the same figures)" for i in again[s])
            row = " | ".join(f"{p:.3f} / {e:.3f}" for p, e in zip(ps, es))
            print(f"| {label} | {row} | {mp:.4f} | {me:.4f} | |")
        print(f"\nPick: **{pick}**" + (" (the shipped config)" if pick == prefix else "")
              + (f", round {rounds[round_of[pick]]}" if rounds is not None else "")
              + (f"; within 0.005 of the best M_p ({best:.4f}): {len(near)} of "
                 f"{len(settings)} settings" if rounds is not None else "") + "\n")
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

    def option(flag):
        if flag not in args:
            return None
        i = args.index(flag)
        value = args[i + 1].split(",")
        del args[i:i + 2]
        return value

    eligible = option("--eligible") or []
    rounds = option("--rounds")
    methods = option("--methods")
    if rounds is not None and len(rounds) != len(args):
        sys.exit("--rounds names one round per results.csv")
    if rounds is None and len(args) != 1:
        sys.exit("several results.csv files need --rounds")
    main(args, eligible, rounds, methods)
