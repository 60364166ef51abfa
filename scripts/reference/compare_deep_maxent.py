#!/usr/bin/env python3
"""fairl's `deep-maxent` method against an independent numpy Deep MaxEnt on the same objectworlds.

    cargo build --release
    python3 scripts/reference/compare_deep_maxent.py     # writes scripts/results/reference/deep-maxent/

For each feature encoding (continuous, discrete) and seed (0, 1, 2 by default) it generates an
objectworld as `scripts/reference/compare_maxent.py` does (10 x 10, 15 objects, 20 trajectories of 8
steps), then

1. exports fairl's initial network: `fairl train --config configs/deep-maxent.toml` with one epoch
   at `train.learning_rate = 1e-30` (an Adam step of at most 1e-30 per weight, which no f32
   weight of the network's size can feel), then `fairl export RUN --out init.safetensors`;
2. trains fairl from the same seed, so from the same network, for `--epochs` full-data steps;
3. runs `scripts/reference/deep_maxent_reference.py` from `init.safetensors` with the config's learning
   rate and weight decay for as many steps.

Both train one network on every trajectory for a fixed number of epochs: the comparison runs
with `train.ensemble = 1`, `train.early_stopping.folds = 0`, `train.validation_fraction = 0`,
`train.early_stopping.patience = 0` and `restore_best = false` (the shipped config averages ten
networks whose epoch count 5-fold cross-validation chooses; each of them is trained as here).
The first epoch's loss of the two sides (before any step) checks that they start from the same
network. Exits with status 1 when the mean Pearson difference (fairl - reference) is larger than
--tolerance (0.02) in absolute value.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no scripts/__pycache__ in the tree
import compare_maxent as cm  # noqa: E402
import deep_maxent_reference as deep  # noqa: E402

FIXED = ["train.ensemble=1", "train.early_stopping.folds=0", "train.validation_fraction=0",
         "train.early_stopping.patience=0", "train.early_stopping.restore_best=false"]


def export_initial_network(fairl, config, data, out):
    """fairl's initial network for `data`: one epoch at learning rate 1e-30 (no f32 weight moves),
    exported to OUT.safetensors, whose path is returned."""
    cm.train_and_read(fairl, config, FIXED + ["train.epochs=1", "train.learning_rate=1e-30"],
                      data, out)
    subprocess.run([fairl, "export", out, "--out", out + ".safetensors"], check=True,
                   stdout=subprocess.DEVNULL)
    return out + ".safetensors"


def settings(config_path, overrides):
    """learning rate and weight decay of the config with `overrides` (fairl's defaults else)."""
    with open(config_path, "rb") as f:
        table = tomllib.load(f)
    for o in overrides:
        cm.apply_override(table, o)
    if table.get("method", {}).get("name") != "deep-maxent":
        raise SystemExit(f"{config_path}: method.name is not deep-maxent")
    train = {**cm.TRAIN_DEFAULTS, **table.get("train", {})}
    if train["optimizer"] != "adam" or train.get("grad_clip") is not None:
        raise SystemExit(f"{config_path}: the reference has Adam without gradient clipping")
    return (float(train["learning_rate"]), float(train["weight_decay"]),
            int(train.get("weight_decay_pairs", 0)))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fairl", default=os.path.join(ROOT, "target", "release", "fairl"))
    p.add_argument("--config", default=os.path.join(ROOT, "configs", "deep-maxent.toml"))
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--features", default="continuous,discrete")
    p.add_argument("--epochs", type=int, default=50,
                   help="full-data steps on both sides (50; the shipped config's cross-validation "
                        "chooses a few dozen)")
    p.add_argument("--tolerance", type=float, default=0.02)
    p.add_argument("--work", help="directory for the datasets and runs (default: a temporary one)")
    p.add_argument("--results", default=os.path.join(ROOT, "scripts", "results", "reference",
                                                     "deep-maxent", "results.md"),
                   help="markdown file to write ('' to skip)")
    args = p.parse_args()
    grid = argparse.Namespace(grid=10, objects=15, trajectories=20, length=8)
    overrides = FIXED + [f"train.epochs={args.epochs}"]
    lr, weight_decay, decay_pairs = settings(args.config, overrides)
    work = args.work or tempfile.mkdtemp(prefix="compare-deep-maxent-")
    rows = []
    for name, data_dir in cm.worlds(args.fairl, work, args.features, args.seeds, grid):
        init = export_initial_network(args.fairl, args.config, data_dir,
                                      os.path.join(work, "runs", name + "-init"))
        summary, f_reward, f_nll = cm.train_and_read(args.fairl, args.config, overrides,
                                                     data_dir, os.path.join(work, "runs", name))
        if len(f_nll) != args.epochs:
            raise SystemExit(f"{name}: fairl trained {len(f_nll)} epochs, not {args.epochs}")
        pairs = sum(len(t) for t in cm.ref.Dataset(data_dir).trajectories)
        decay = cm.scaled_weight_decay(weight_decay, decay_pairs, pairs)
        data, r_reward, r_nll = deep.run(data_dir, init, args.epochs, lr, decay)
        row = {
            **cm.compared(name, summary, f_reward, data, r_reward),
            "start_gap": abs(f_nll[0] - r_nll[0]),
            "nll_gap": max(abs(a - b) for a, b in zip(f_nll, r_nll)),
        }
        rows.append(row)
        print(f"{name}: fairl {row['fairl_pearson']:.4f} reference {row['ref_pearson']:.4f} "
              f"(r between them {row['agreement']:.6f})", file=sys.stderr)

    cols = [("fairl_pearson", "fairl pearson"), ("ref_pearson", "reference pearson"),
            ("diff", "difference"), ("fairl_evd", "fairl evd"), ("ref_evd", "reference evd"),
            ("agreement", "r(fairl, reference)"), ("start_gap", "first-epoch loss gap"),
            ("nll_gap", "max abs train_nll gap")]
    formats = {"diff": "+.1e", "start_gap": ".1e", "nll_gap": ".1e", "agreement": ".6f"}
    table, verdict, ok = cm.summary_table(rows, cols, formats, args.tolerance)
    print(table + "\n\n" + verdict)
    if args.results:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True).stdout.strip() or "unknown"
        version = subprocess.run([args.fairl, "--version"], capture_output=True,
                                 text=True).stdout.strip()
        config = os.path.relpath(os.path.abspath(args.config), ROOT)
        text = f"""# fairl deep-maxent against an independent numpy Deep MaxEnt

Produced by `{" ".join(["python3", "scripts/reference/compare_deep_maxent.py"] + sys.argv[1:])}`
on {time.strftime("%Y-%m-%d")} at commit {head} with the binary `{os.path.abspath(args.fairl)}`
({version}) and the config `{config}` (learning rate {lr:g}, weight decay {weight_decay:g}, its
network and features), each side {args.epochs} full-data steps of one network on every trajectory
from the same initial network (the script's header says how), fairl with
{", ".join(f"`--set {o}`" for o in overrides)}.

Worlds: `fairl generate objectworld --grid 10 --objects 15 --colours 2 --wind 0.3 --gamma 0.9
--trajectories 20 --length 8 --features F --seed S` for F in {args.features} and S in
{args.seeds}. Reference: `scripts/reference/deep_maxent_reference.py` (numpy, f64: the MaxEnt objective and
gradient of `scripts/reference/maxent_reference.py` back-propagated by hand through the network, Adam with
burn's coupled weight decay). Pearson and evd as in fairl (docs/method.md#metrics); "r(fairl, reference)"
is the correlation of the two learned rewards, the loss gaps compare the two metrics.csv
columns train_nll (the first epoch's: before any step, the same network on both sides).

{table}

{verdict}
"""
        os.makedirs(os.path.dirname(args.results), exist_ok=True)
        with open(args.results, "w") as f:
            f.write(text)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
