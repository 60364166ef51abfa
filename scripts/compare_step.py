#!/usr/bin/env python3
"""fairl's training step against PyTorch's, side by side, in interleaved rounds.

    cargo build --release
    python3 scripts/compare_step.py --rounds 5 > step.md

For each round, activation (relu, tanh) and grid (32 x 32, 80 x 80): `fairl bench --kind step`
(batch 400, MLP [64, 64], its default threads) and `scripts/pytorch_step.py` (the same data, network
and batch, f once per distinct successor) with 1 and with 2 PyTorch threads. Interleaving keeps a
noisy machine's slow spells from favouring either side. Prints a markdown table of the medians
over rounds (PyTorch: the faster of its thread counts) and the ratio PyTorch / fairl.
"""
import argparse
import csv
import os
import re
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
GRIDS = (32, 80)


def world(fairl, grid, out):
    """The objectworld `fairl bench` builds for `grid` (see `bench::scaling_world`)."""
    path = os.path.join(out, f"ow{grid}")
    if not os.path.isdir(path):
        states = grid * grid
        subprocess.run(
            [fairl, "generate", "objectworld", "--grid", str(grid),
             "--objects", str(min(max(states // 6, 4), 400)),
             "--trajectories", str(max(states // 5, 4)), "--length", "10", "--out", path],
            check=True, stdout=subprocess.DEVNULL)
    return path


def fairl_step(fairl, activation, out):
    """Median seconds per step of `fairl bench --kind step` at both grids."""
    bench = os.path.join(out, "bench")
    subprocess.run(
        [fairl, "bench", "--kind", "step", "--states", ",".join(str(g * g) for g in GRIDS),
         "--repeats", "5", "--set", "model.hidden=[64,64]",
         "--set", f"model.activation={activation}", "--out", bench],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(os.path.join(bench, "bench.csv")) as f:
        return {int(r["states"]): float(r["seconds"]) for r in csv.DictReader(f)}


def pytorch_step(data, activation, threads):
    """Median seconds per step of the PyTorch step with distinct successors."""
    text = subprocess.run(
        [sys.executable, os.path.join(HERE, "pytorch_step.py"), "--data", data,
         "--hidden", "64,64", "--activation", activation, "--threads", str(threads)],
        check=True, capture_output=True, text=True).stdout
    return float(re.search(r"distinct: median ([0-9.]+) ms", text).group(1)) / 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--fairl", default=os.path.join(HERE, "..", "target", "release", "fairl"))
    ap.add_argument("--work", help="folder for the datasets (default: a temporary one)")
    args = ap.parse_args()
    out = args.work or tempfile.mkdtemp(prefix="fairl-compare-")
    data = {g: world(args.fairl, g, out) for g in GRIDS}
    times = {}  # (who, activation, grid) -> [seconds per round]
    for r in range(args.rounds):
        for activation in ("relu", "tanh"):
            for states, s in fairl_step(args.fairl, activation, out).items():
                times.setdefault(("fairl", activation, int(states ** 0.5)), []).append(s)
            for grid in GRIDS:
                for threads in (1, 2):
                    s = pytorch_step(data[grid], activation, threads)
                    times.setdefault((f"torch{threads}", activation, grid), []).append(s)
        print(f"round {r + 1} of {args.rounds} done", file=sys.stderr)
    med = {k: statistics.median(v) for k, v in times.items()}
    rng = {k: (min(v), max(v)) for k, v in times.items()}
    print("| activation | grid | fairl | PyTorch, 1 thread | PyTorch, 2 threads | PyTorch / fairl |")
    print("|---|---|---|---|---|---|")
    for activation in ("relu", "tanh"):
        for grid in GRIDS:
            f = med[("fairl", activation, grid)]
            t1, t2 = med[("torch1", activation, grid)], med[("torch2", activation, grid)]
            cell = lambda k: "{:.2f} ms ({:.2f}-{:.2f})".format(
                med[k] * 1e3, rng[k][0] * 1e3, rng[k][1] * 1e3)
            print(f"| {activation} | {grid} x {grid} | {cell(('fairl', activation, grid))} | "
                  f"{cell(('torch1', activation, grid))} | {cell(('torch2', activation, grid))} | "
                  f"{min(t1, t2) / f:.2f} |")
    print(f"\nmedians (min-max) over {args.rounds} interleaved rounds")


if __name__ == "__main__":
    main()
