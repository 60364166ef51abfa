#!/usr/bin/env python3
"""Mean pearson and evd of every setting of configs/sweeps/tuning.toml, over all its worlds and
seeds (1000-1009), grouped by method, and each method's pick (best mean pearson; ties: lower evd).

    python3 scripts/tuning_summary.py runs/tuning/results.csv > scripts/results/tuning/summary.md
"""
import csv
import statistics as st
import sys
from collections import defaultdict

FAMILIES = [("split", "FAIRL, split heads"), ("joint", "FAIRL, one network (the paper)"),
            ("deep-maxent", "Deep MaxEnt"), ("maxent", "MaxEnt")]


def family(setting):
    for prefix, _ in FAMILIES:
        if setting.startswith(prefix):
            return prefix
    raise ValueError(setting)


def main(path):
    values = defaultdict(lambda: ([], []))
    for row in csv.DictReader(open(path)):
        pearson, evd = values[row["method"]]
        pearson.append(float(row["pearson"]))
        evd.append(float(row["evd"]))
    print("# Tuning summary\n")
    print(f"From `{path}` (configs/sweeps/tuning.toml: five world families x seeds 1000-1009).")
    print("Mean ± sd over every world and seed of each setting; each method's pick in bold.\n")
    for prefix, title in FAMILIES:
        rows = sorted((s for s in values if family(s) == prefix),
                      key=lambda s: (-st.mean(values[s][0]), st.mean(values[s][1])))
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
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/tuning/results.csv")
