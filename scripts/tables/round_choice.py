#!/usr/bin/env python3
"""A tuning round's choice (scripts/results/tuning/scale/round17/spec.toml says which cells): for
every method, its current pick and the round's settings on the cells all of them ran, pearson /
evd / wall seconds per scale world, the small families' means, and the two means of two
(M_p, M_e) that the round's written rule (the spec's `rule`) compares.

A setting's small-family cells are its own where the spec lists a results file that has them;
on a family it did not run it takes the pick's cells, which the spec must justify (`same_as_pick`:
e.g. a rule that changes nothing below 1,600 pairs, on families of at most 1,536).

    python3 scripts/tables/round_choice.py scripts/results/tuning/scale/round17/spec.toml \
        > scripts/results/tuning/scale/round17/choice.md
"""
import csv
import statistics as st
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

FAMILIES = ["10-continuous", "10-discrete", "16-continuous", "16-discrete", "16-continuous-long"]


def cells(paths, root):
    """(setting, world) -> {seed: (pearson, evd, wall)} over every results.csv of `paths`."""
    out = defaultdict(dict)
    for path in paths:
        for row in csv.DictReader(open(root / path)):
            out[(row["method"], row["world"])][int(row["data.generate.seed"])] = (
                float(row["pearson"]), float(row["evd"]), float(row["wall_seconds"]))
    return out


def mean(values):
    return st.mean(values) if values else float("nan")


def main(spec_path):
    spec_path = Path(spec_path)
    spec = tomllib.loads(spec_path.read_text())
    root = Path(spec.get("root", "."))
    print(f"# {spec['title']}\n")
    print(spec["rule"].strip() + "\n")
    for method in spec["method"]:
        scale = cells(method["scale_results"], root)
        small = cells(method["small_results"], root)
        settings = [method["pick"]] + method["settings"]
        small_names = dict(zip(settings, [method["small_pick"]] + method["small_settings"]))
        worlds = list(spec["scale_worlds"])
        # The seeds every setting ran, per world.
        seeds = {w: set.intersection(*[set(scale[(s, w)]) for s in settings]) for w in worlds}
        worlds = [w for w in worlds if seeds[w]]
        print(f"## {method['name']}\n")
        print(method.get("note", "").strip() + "\n")
        head = "| setting | " + " | ".join(
            f"{w} (seeds {min(seeds[w])}-{max(seeds[w])})" for w in worlds)
        print(head + " | scale mean | small families | M_p | M_e |")
        print("|---" * (len(worlds) + 5) + "|")
        for s in settings:
            row, sp, se = [], [], []
            for w in worlds:
                v = [scale[(s, w)][k] for k in sorted(seeds[w])]
                p, e, t = (mean([x[i] for x in v]) for i in range(3))
                sp.append(p)
                se.append(e)
                row.append(f"{p:.3f} / {e:.3f} / {t:.1f} s")
            fp, fe = [], []
            for fam in FAMILIES:
                own = small.get((small_names[s], fam))
                v = own if own else small[(method["small_pick"], fam)]
                fp.append(mean([x[0] for x in v.values()]))
                fe.append(mean([x[1] for x in v.values()]))
            mp = (mean(sp) + mean(fp)) / 2
            me = (mean(se) + mean(fe)) / 2
            label = f"`{s}`" + (" (pick)" if s == method["pick"] else "")
            print(f"| {label} | " + " | ".join(row) +
                  f" | {mean(sp):.4f} / {mean(se):.4f} | {mean(fp):.4f} / {mean(fe):.4f} |"
                  f" {mp:.4f} | {me:.4f} |")
        print()


if __name__ == "__main__":
    main(sys.argv[1])
