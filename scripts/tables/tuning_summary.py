#!/usr/bin/env python3
"""Mean pearson and evd of every setting of a tuning sweep (configs/sweeps/tuning.toml, or
tuning-5x5.toml), over all its worlds and seeds, grouped by method, and each method's pick: the
best mean pearson to three digits; ties go to the lower mean evd (to three digits), then to the
fewer ensemble members (train.ensemble, the name's -eN), then to the setting of the earlier round.
A setting's name may start with its round's label (tuning-5x5.toml: `A-split-e1`, `P3-deep-wd0.1`).

    python3 scripts/tables/tuning_summary.py runs/tuning/results.csv > scripts/results/tuning/families/summary.md
    python3 scripts/tables/tuning_summary.py scripts/results/tuning/5x5/results.csv \
        scripts/results/tuning/5x5/round4/results.csv \
        "configs/sweeps/tuning-5x5.toml: the 5 x 5 setting x seeds 1001-1034" \
        > scripts/results/tuning/5x5/summary.md

Several results.csv files (say the rounds of one tuning run separately with `fairl sweep --only`)
are read as one; an argument that does not end in .csv names the source.
"""
import csv
import re
import statistics as st
import sys
from collections import defaultdict

FAMILIES = [("split", "FAIRL, split heads"), ("joint", "FAIRL, one network (the paper)"),
            ("gp-split", "FAIRL-GP, a GP reward head beside an MLP value head"),
            ("gp-joint", "FAIRL-GP, one GP for f (the paper)"),
            ("deep-maxent", "Deep MaxEnt"), ("maxent", "MaxEnt")]
# Short spellings of a family in round-labelled names.
ALIASES = {"deep": "deep-maxent", "gp26": "gp-split", "gp27": "gp-split"}
DEFAULT_SOURCE = "configs/sweeps/tuning.toml: five world families x seeds 1000-1009"


def family(setting):
    name = re.sub(r"^[A-Z]\d*-", "", setting)
    for alias, prefix in ALIASES.items():
        if name.startswith(alias + "-") and not name.startswith(prefix):
            name = prefix + name[len(alias):]
    for prefix, _ in FAMILIES:
        if name.startswith(prefix):
            return prefix
    raise ValueError(setting)


def members(setting):
    """The ensemble size of a setting named ...-eN (1 without the suffix)."""
    match = re.search(r"-e(\d+)$", setting)
    return int(match.group(1)) if match else 1


def main(paths, source=DEFAULT_SOURCE):
    values = defaultdict(lambda: ([], []))
    for path in paths:
        for row in csv.DictReader(open(path)):
            pearson, evd = values[row["method"]]
            pearson.append(float(row["pearson"]))
            evd.append(float(row["evd"]))
    print("# Tuning summary\n")
    print(f"From {', '.join(f'`{p}`' for p in paths)} ({source}).")
    print("Mean ± sd over every world and seed of each setting; each method's pick in bold.\n")
    for prefix, title in FAMILIES:
        # values keeps the settings in the order of their first row: the earlier round first.
        rows = sorted((s for s in values if family(s) == prefix),
                      key=lambda s: (-round(st.mean(values[s][0]), 3),
                                     round(st.mean(values[s][1]), 3), members(s)))
        if not rows:
            continue
        print(f"## {title}\n")
        print("| setting | n | pearson | evd |")
        print("| --- | --- | --- | --- |")
        for i, s in enumerate(rows):
            p, e = values[s]
            name = f"**{s}**" if i == 0 else s
            print(f"| {name} | {len(p)} | {st.mean(p):.3f} ± {st.stdev(p):.3f} | "
                  f"{st.mean(e):.3f} ± {st.stdev(e):.3f} |")
        print()


if __name__ == "__main__":
    csvs = [a for a in sys.argv[1:] if a.endswith(".csv")] or ["runs/tuning/results.csv"]
    main(csvs, *[a for a in sys.argv[1:] if not a.endswith(".csv")][:1])
