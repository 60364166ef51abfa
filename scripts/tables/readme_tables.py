#!/usr/bin/env python3
"""The accuracy tables of docs/results-defaults.md and docs/results-5x5.md (pearson and evd, mean
± sd) from the sweeps' results.csv files (they were the README's; the name stayed).

    python3 scripts/tables/readme_tables.py defaults scripts/results/defaults/r11/results.csv
    python3 scripts/tables/readme_tables.py second-family scripts/results/second-family/r11/results.csv
    python3 scripts/tables/readme_tables.py accuracy scripts/results/accuracy/full-grid/results.csv \
        scripts/results/accuracy/r10/results.csv scripts/results/accuracy/r11/results.csv
    python3 scripts/tables/readme_tables.py accuracy-tuned scripts/results/accuracy/r9-default/results.csv \
        scripts/results/accuracy/r10/results.csv scripts/results/accuracy/5x5-r5/results.csv \
        scripts/results/accuracy/5x5-r7/results.csv scripts/results/accuracy/r11/results.csv
    python3 scripts/tables/readme_tables.py accuracy-few scripts/results/accuracy/r20-few/results.csv \
        scripts/results/accuracy/r22-default/results.csv
    python3 scripts/tables/readme_tables.py accuracy-choice scripts/results/accuracy/r26-gp/results.csv \
        scripts/results/accuracy/r28-few/results.csv
    python3 scripts/tables/readme_tables.py accuracy-r30 scripts/results/accuracy/r26-gp/results.csv \
        scripts/results/accuracy/r28-few/results.csv scripts/results/accuracy/r30-default/results.csv
    python3 scripts/tables/readme_tables.py accuracy-gp scripts/results/accuracy/r26-gp/results.csv \
        scripts/results/accuracy/r27-gp/results.csv scripts/results/accuracy/nll-gp/results.csv
    python3 scripts/tables/readme_tables.py accuracy-baselines scripts/results/accuracy/r20-few/results.csv \
        scripts/results/accuracy/r26-gp/results.csv scripts/results/accuracy/r28-few/results.csv \
        scripts/results/accuracy/r30-default/results.csv scripts/results/accuracy/r29-baselines/results.csv

    python3 scripts/tables/readme_tables.py paired fairl maxent scripts/results/defaults/r11/results.csv

Several results.csv files of one sweep (say a run of the whole grid and one of `--only` rows
added later) are read as one; a cell in more than one of them is read from the last.
`paired A B CSV...` prints A - B over the worlds both ran (the same family and seed; in the
5 x 5 sweep each world's mean over 16, 32 and 64 trajectories): mean
± standard error of the difference in pearson and in evd, and on how many worlds A is better
(higher pearson, lower evd).
"""

import csv
import statistics as st
import sys
from collections import defaultdict

METHODS = {
    "defaults": [
        ("fairl", "FAIRL, split heads + value head on the cell + 5-fold epochs + ensemble of 5 (default)"),
        ("fairl-single", "the same, one model"),
        ("fairl-paper", "FAIRL, the paper's VR function"),
        ("fairl-paper-gamma0.5", "the same, reported at γ = 0.5 (option)"),
        ("maxent", "MaxEnt"),
        ("deep-maxent", "Deep MaxEnt, ensemble of 10 (tuned)"),
        ("deep-maxent-single", "Deep MaxEnt, one model"),
    ],
    "accuracy": [
        ("fairl-nn", "FAIRL-NN"),
        ("fairl-nn-short", "FAIRL-NN at γ = 0.5"),
        ("fairl-split-cells-32-raw", "FAIRL split (default)"),
        ("fairl-gp", "FAIRL-GP"),
        ("maxent-raw-r11", "MaxEnt"),
        ("deep-maxent-raw-r11", "Deep MaxEnt"),
        ("bgi-pnorm", "BGI pnorm"),
        ("bgi-gsoft", "BGI gsoft"),
    ],
    # The same sweep's rows of the option and of each method tuned on the 5 x 5 setting.
    "accuracy-tuned": [
        ("fairl-split-cells-32-raw", "FAIRL split (default)"),
        ("fairl-split-cells-32", "FAIRL split, round 9's default"),
        ("fairl-5x5-r5", "FAIRL tuned on 5×5, 5 rounds"),
        ("fairl-5x5-r7", "FAIRL tuned on 5×5, 7 rounds"),
        ("maxent-raw-r11", "MaxEnt (shipped)"),
        ("maxent-5x5-r5", "MaxEnt tuned on 5×5, 5 and 7 rounds"),
        ("deep-maxent-raw-r11", "Deep MaxEnt (shipped)"),
        ("deep-maxent-5x5-r5", "Deep MaxEnt tuned on 5×5, 5 rounds"),
        ("deep-maxent-5x5-r7", "Deep MaxEnt tuned on 5×5, 7 rounds"),
    ],
    # Round 20 (few demonstrations): the shipped configs of round 17 and each method's pick of
    # tuning rounds 18-20 (configs/sweeps/tuning-few.toml).
    "accuracy-few": [
        ("fairl-default-r22", "FAIRL (default, round 22)"),
        ("fairl-default-r17", "FAIRL, round 17's default"),
        ("fairl-few-r20", "FAIRL, planned objective + time-block folds (not shipped)"),
        ("maxent-shipped-r17", "MaxEnt (shipped)"),
        ("maxent-few-r20", "MaxEnt, every-size weight decay (tuned on few)"),
        ("deep-maxent-shipped-r17", "Deep MaxEnt (shipped)"),
        ("deep-maxent-few-r20", "Deep MaxEnt, one layer of 4 (tuned on few)"),
    ],
    # Rounds 26-27 (FAIRL-GP): the GP rows beside the shipped configs, rerun at one commit.
    "accuracy-gp": [
        ("fairl-default-r22", "FAIRL (default)"),
        ("fairl-gp-split-nll", "FAIRL-GP, split heads (shipped: held-out NLL pick)"),
        ("fairl-gp-split-r27", "FAIRL-GP, split heads (round 27's pearson pick)"),
        ("fairl-gp", "FAIRL-GP, the paper's joint GP"),
        ("maxent-shipped-r17", "MaxEnt (shipped)"),
        ("deep-maxent-shipped-r17", "Deep MaxEnt (shipped)"),
    ],
    # Round 28 (the consistency weight chosen by the data): configs/objectworld-few.toml beside
    # the shipped configs of the GP table's rerun.
    "accuracy-choice": [
        ("fairl-default-r22", "FAIRL (default)"),
        ("fairl-few-r28", "FAIRL, consistency chosen by the data (configs/objectworld-few.toml)"),
        ("maxent-shipped-r17", "MaxEnt (shipped)"),
        ("deep-maxent-shipped-r17", "Deep MaxEnt (shipped)"),
    ],
    # Round 30 (the consistency penalty as a prior over 160 pairs): the new default beside the
    # round-22 default, the option of round 28 and the shipped baselines.
    "accuracy-r30": [
        ("fairl-default-r30", "FAIRL (default since round 30)"),
        ("fairl-default-r22", "FAIRL (default of rounds 22-29)"),
        ("fairl-few-r28", "FAIRL, consistency chosen by the data (configs/objectworld-few.toml)"),
        ("maxent-shipped-r17", "MaxEnt (shipped)"),
        ("deep-maxent-shipped-r17", "Deep MaxEnt (shipped)"),
    ],
    # Round 29 (the baselines' budget made equal): each baseline's pick of rounds 18-23 and of
    # rounds 18-23 and 29 beside its shipped config and FAIRL's two rows of few demonstrations.
    "accuracy-baselines": [
        ("fairl-default-r30", "FAIRL (default since round 30)"),
        ("fairl-few-r28", "FAIRL, configs/objectworld-few.toml"),
        ("maxent-shipped-r17", "MaxEnt (shipped)"),
        ("maxent-few-r20", "MaxEnt, tuned on few (rounds 18-23)"),
        ("maxent-few-r29", "MaxEnt, tuned on few (rounds 18-23 and 29)"),
        ("deep-maxent-shipped-r17", "Deep MaxEnt (shipped)"),
        ("deep-maxent-few-r20", "Deep MaxEnt, tuned on few (rounds 18-23)"),
        ("deep-maxent-few-r29", "Deep MaxEnt, tuned on few (rounds 18-23 and 29)"),
    ],
}
WORLDS = [
    ("10-continuous", "10×10 continuous"),
    ("10-discrete", "10×10 discrete"),
    ("16-continuous", "16×16 continuous"),
    ("16-discrete", "16×16 discrete"),
    ("16-continuous-long", "16×16 continuous, 32 × 48 steps"),
]

# The trajectory-count column of the 5 x 5 sweep, by its name in newer and older results.csv.
TRAJECTORY_COLUMNS = ("data.generate.trajectories", "trajectories")


def cell(values):
    if not values:
        return "-"
    sd = st.stdev(values) if len(values) > 1 else 0.0
    return f"{st.mean(values):.3f} ± {sd:.3f}"


def table(first, rows, methods):
    print(f"| {first} | " + " | ".join(title for _, title in methods) + " |")
    print("|---|" + "---|" * len(methods))
    for label, pick in rows:
        print(f"| {label} | " + " | ".join(cell(pick(m)) for m, _ in methods) + " |")
    print()


def read_rows(paths):
    """Every row of the results.csv files, read as one; a cell that several files hold (a row
    rerun at a later commit) is read once, from the last file that has it."""
    rows = {}
    for path in paths:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                rows[r["cell"]] = r
    return list(rows.values())


def main(kind, paths):
    rows = read_rows(paths)
    by = defaultdict(list)
    for r in rows:
        by[r["method"]].append(r)
    methods = METHODS[kind if kind.startswith("accuracy") else "defaults"]
    for metric in ("pearson", "evd"):
        def values(method, keep=lambda r: True):
            return [float(r[metric]) for r in by[method] if keep(r) and r[metric] not in ("", "nan")]

        if kind == "defaults":
            print(f"{metric} (mean ± sd over 20 seeds per family):\n")
            lines = [(title, lambda m, w=w: values(m, lambda r: r["world"] == w)) for w, title in WORLDS]
            lines.append(("all 100 worlds", lambda m: values(m)))
            table("worlds", lines, methods)
        elif kind == "second-family":
            if metric == "pearson":
                print("| metric | " + " | ".join(t for _, t in methods) + " |")
                print("|---|" + "---|" * len(methods))
            print(f"| {metric} | " + " | ".join(cell(values(m)) for m, _ in methods) + " |")
        else:
            key = next(k for k in TRAJECTORY_COLUMNS if k in rows[0])
            counts = sorted({int(r[key]) for r in rows})
            print(f"5×5 {metric}:\n")
            lines = [(str(n), lambda m, n=n: values(m, lambda r: int(r[key]) == n)) for n in counts]
            if kind in ("accuracy-few", "accuracy-gp", "accuracy-choice", "accuracy-r30",
                        "accuracy-baselines"):
                lines.append(("2-8", lambda m: values(m, lambda r: int(r[key]) <= 8)))
            lines.append(("16-64", lambda m: values(m, lambda r: int(r[key]) >= 16)))
            table("trajectories", lines, methods)
    if kind == "second-family":
        print()


def world_key(r):
    """What identifies one world of a sweep: its family, data and seeds (not the method, not the
    metrics)."""
    return tuple(r.get(k, "") for k in ("world", "data.dir", "data.generate.seed", "train.seed"))


def paired(a, b, paths):
    """A - B per world; a world of the 5 x 5 sweep is its seed, averaged over 16-64 trajectories
    (as the docs' tables from 16 trajectories on)."""
    rows = read_rows(paths)
    side = {a: defaultdict(list), b: defaultdict(list)}
    for r in rows:
        counts = [int(r[k]) for k in TRAJECTORY_COLUMNS if r.get(k)]
        if r["method"] in side and all(n >= 16 for n in counts):
            side[r["method"]][world_key(r)].append(r)
    common = sorted(set(side[a]) & set(side[b]))
    if not common:
        sys.exit(f"no world has both {a} and {b} in {', '.join(paths)}")
    for metric, better in (("pearson", lambda d: d > 0), ("evd", lambda d: d < 0)):
        def mean(method, key):
            return st.mean(float(r[metric]) for r in side[method][key])

        diffs = [mean(a, k) - mean(b, k) for k in common]
        se = st.stdev(diffs) / len(diffs) ** 0.5 if len(diffs) > 1 else 0.0
        wins = sum(1 for d in diffs if better(d))
        print(f"{a} - {b}, {metric}: {st.mean(diffs):+.3f} ± {se:.3f} (mean ± standard error over "
              f"{len(diffs)} worlds; {a} better on {wins})")


if __name__ == "__main__":
    args = sys.argv[1:]
    kinds = ("defaults", "second-family", "accuracy", "accuracy-tuned", "accuracy-few", "accuracy-gp",
             "accuracy-choice", "accuracy-r30", "accuracy-baselines")
    if len(args) >= 4 and args[0] == "paired":
        paired(args[1], args[2], args[3:])
    elif len(args) >= 2 and args[0] in kinds:
        main(args[0], args[1:])
    else:
        sys.exit(f"usage: readme_tables.py {{{'|'.join(kinds)}}} CSV... | paired A B CSV... "
                 "(see the docstring)")
