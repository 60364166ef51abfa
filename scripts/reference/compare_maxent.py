#!/usr/bin/env python3
"""fairl's `maxent` method against an independent numpy MaxEnt IRL on the same objectworlds.

    cargo build --release
    python3 scripts/reference/compare_maxent.py            # writes scripts/results/reference/maxent/results.md

For each feature encoding (continuous, discrete) and seed (0, 1, 2 by default) it generates an
objectworld with `fairl generate objectworld` (10 x 10, 15 objects, 20 trajectories of 8 steps),
trains fairl with the shipped config as it is,

    fairl train --config configs/maxent.toml --data DIR --out RUN

and runs `scripts/reference/maxent_reference.py` (imported) with the settings read from that config (with
`tomllib`, fairl's defaults for absent keys): `train.learning_rate`, `train.epochs`,
`train.weight_decay` (burn's coupled L2 decay, on the weight and the bias) and Adam, from the same
zero start, on the z-scored features (`model.normalize_features`) with every trajectory training.

The comparison needs `train.validation_fraction = 0` (every trajectory trains, a fixed number of
full-data steps, no early stopping). If the config has more, the script says so and falls back to
the overrides

    --set train.validation_fraction=0 --set train.early_stopping.patience=0
    --set train.early_stopping.restore_best=false

`--config FILE` compares another config; `--set KEY=VALUE` (repeatable) is passed to fairl as it
is and applied to the config the reference reads as well (e.g. `--set train.weight_decay=0.1`).
The settings are checked against the `config.toml` fairl writes into each run, and fairl's
`metrics.csv` must hold exactly `train.epochs` epochs.

It prints and writes a markdown table per world: the Pearson correlation of each learned reward
with the true one and their difference, each side's EVD, the correlation between the two learned
rewards, and the largest difference between the two per-epoch loss curves (fairl's metrics.csv
`train_nll`, which for maxent is the same trajectory objective as the reference's, without the
weight-decay penalty on either side), then mean and sample sd over worlds. Exits with status 1
when the mean Pearson difference (fairl - reference) is larger than --tolerance (0.02) in absolute
value.
"""
import argparse
import copy
import csv
import hashlib
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no scripts/__pycache__ in the tree
import maxent_reference as ref  # noqa: E402


def generate(fairl, out, features, seed, args):
    """An objectworld dataset at `out` (regenerated, so the binary's generator is the one used)."""
    subprocess.run(
        [fairl, "generate", "objectworld", "--grid", str(args.grid),
         "--objects", str(args.objects), "--colours", "2", "--wind", "0.3", "--gamma", "0.9",
         "--trajectories", str(args.trajectories), "--length", str(args.length),
         "--features", features, "--seed", str(seed), "--out", out, "--force"],
        check=True, stdout=subprocess.DEVNULL)


def worlds(fairl, work, features, seeds, grid):
    """The objectworlds of a comparison, generated under `work`: (name, dataset folder) for each
    of the comma-separated `features` and `seeds`, with `grid`'s size (grid, objects,
    trajectories, length)."""
    for kind in features.split(","):
        for seed in (int(s) for s in seeds.split(",")):
            name = f"{kind}-{seed}"
            data_dir = os.path.join(work, "data", name)
            generate(fairl, data_dir, kind, seed, grid)
            yield name, data_dir


# fairl's defaults for the keys the reference reads (crates/trainer/src/config.rs, `TrainConfig`
# and `ModelConfig`), used when the config leaves them out.
TRAIN_DEFAULTS = {"optimizer": "adam", "learning_rate": 0.01, "epochs": 100,
                  "validation_fraction": 0.2, "weight_decay": 0.0, "weight_decay_pairs": 0}
MODEL_DEFAULTS = {"kind": "mlp", "normalize_features": True}

# What replaces a validation split for the comparison, when the config has one.
NO_VALIDATION = ["train.validation_fraction=0", "train.early_stopping.patience=0",
                 "train.early_stopping.restore_best=false"]


def toml_value(text):
    """A --set value as fairl reads it: a TOML value, else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(table, override):
    """`section.key=value` into the nested dict `table`."""
    key, sep, value = override.partition("=")
    if not sep or not key.strip():
        raise SystemExit(f"--set {override}: expected SECTION.KEY=VALUE")
    *sections, last = key.strip().split(".")
    node = table
    for part in sections:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise SystemExit(f"--set {override}: {part} is not a table")
    node[last] = toml_value(value.strip())


def settings(config, overrides):
    """The reference's settings from a parsed config with `overrides` applied."""
    table = copy.deepcopy(config)
    for o in overrides:
        apply_override(table, o)
    method = table.get("method", {}).get("name")
    if method != "maxent":
        raise SystemExit(f"the config's method.name is {method!r}; the reference is maxent's")
    train = {**TRAIN_DEFAULTS, **table.get("train", {})}
    model = {**MODEL_DEFAULTS, **table.get("model", {})}
    if model["kind"] != "linear":
        raise SystemExit(f"model.kind = {model['kind']!r}: the reference learns a linear reward")
    if train["optimizer"] not in ("adam", "sgd"):
        raise SystemExit(f"train.optimizer = {train['optimizer']!r} is not adam or sgd")
    if train.get("grad_clip") is not None:
        raise SystemExit("train.grad_clip is set: the reference does not clip gradients")
    return {
        "optimizer": train["optimizer"],
        "learning_rate": float(train["learning_rate"]),
        "epochs": int(train["epochs"]),
        "weight_decay": float(train["weight_decay"]),
        "weight_decay_pairs": int(train["weight_decay_pairs"]),
        "validation_fraction": float(train["validation_fraction"]),
        # true, false or "except-indicators" (the 0/1 columns stay raw).
        "normalize_features": model["normalize_features"],
    }


def scaled_weight_decay(weight_decay, reference_pairs, pairs):
    """`train.weight_decay_pairs` (also used by compare_deep_maxent.py): past `reference_pairs`
    training pairs (0: never) the L2 penalty is scaled by reference_pairs / pairs."""
    if reference_pairs == 0 or pairs <= reference_pairs:
        return weight_decay
    return weight_decay * reference_pairs / pairs


def check_run(out, want):
    """The settings fairl used (its run's config.toml) against the reference's."""
    with open(os.path.join(out, "config.toml"), "rb") as f:
        used = settings(tomllib.load(f), [])
    for key, value in want.items():
        if used[key] != value and not (isinstance(value, float)
                                       and abs(used[key] - value) <= 1e-12 * max(1, abs(value))):
            raise SystemExit(f"{out}: fairl ran with {key} = {used[key]!r}, the reference with "
                             f"{value!r}")


def train_and_read(fairl, config_path, overrides, data, out):
    """`fairl train` on `data` into `out` (also used by compare_deep_maxent.py): its summary.json,
    reward [S] and train_nll per epoch."""
    command = [fairl, "train", "--config", config_path, "--data", data, "--out", out,
               "--force", "--quiet"]
    for o in overrides:
        command += ["--set", o]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    with open(os.path.join(out, "reward.csv")) as f:
        rows = list(csv.DictReader(f))
    reward = np.zeros(len(rows))
    for r in rows:
        reward[int(r["state"])] = float(r["reward"])
    with open(os.path.join(out, "metrics.csv")) as f:
        nll = [float(r["train_nll"]) for r in csv.DictReader(f)]
    return summary, reward, nll


def run_fairl(fairl, config_path, overrides, data, out, want):
    """fairl maxent on every trajectory: (summary, reward, train_nll)."""
    summary, reward, nll = train_and_read(fairl, config_path, overrides, data, out)
    check_run(out, want)
    if len(nll) != want["epochs"] or summary.get("valid_pairs", 0) != 0:
        raise SystemExit(f"{out}: fairl trained {len(nll)} epochs with "
                         f"{summary.get('valid_pairs')} validation pairs; the comparison needs "
                         f"{want['epochs']} epochs on every trajectory")
    return summary, reward, nll


def run_reference(data_dir, want, adam_eps):
    """The reference on the same data: (data, reward, loss per epoch)."""
    data = ref.Dataset(data_dir)
    objective = ref.MaxEntObjective(data.mdp, data.trajectories)
    decay = scaled_weight_decay(want["weight_decay"], want["weight_decay_pairs"],
                                sum(len(t) for t in data.trajectories))
    if want["optimizer"] == "adam":
        optimizer = ref.Adam(want["learning_rate"], eps=adam_eps, weight_decay=decay)
    else:
        optimizer = ref.Sgd(want["learning_rate"], weight_decay=decay)
    normalize = want["normalize_features"]
    if normalize == "except-indicators":
        x = ref.standardise(data.features, keep_indicators=True)
    else:
        x = ref.standardise(data.features) if normalize else data.features
    _, reward, history = ref.train(objective, x, want["epochs"], optimizer)
    return data, reward, history


def mean_sd(xs):
    return statistics.mean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def compared(world, summary, fairl_reward, data, ref_reward):
    """The columns every comparison table has (also used by compare_deep_maxent.py): fairl's
    pearson and evd (its summary.json), the reference's, their difference, and the correlation of
    the two learned rewards."""
    row = {
        "world": world,
        "fairl_pearson": summary["pearson"],
        "ref_pearson": ref.pearson(ref_reward, data.reward),
        "fairl_evd": summary["evd"],
        "ref_evd": ref.evd(data.mdp, data.reward, ref_reward),
        "agreement": ref.pearson(fairl_reward, ref_reward),
    }
    row["diff"] = row["fairl_pearson"] - row["ref_pearson"]
    return row


def summary_table(rows, cols, formats, tolerance):
    """(markdown table of `rows` per world with a mean ± sd row, verdict line, passed): the
    mean of the column `diff` against `tolerance` (also used by compare_deep_maxent.py)."""
    lines = ["| world | " + " | ".join(c[1] for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for r in rows:
        lines.append(f"| {r['world']} | " + " | ".join(
            format(r[k], formats.get(k, ".4f")) for k, _ in cols) + " |")
    stats = {k: mean_sd([r[k] for r in rows]) for k, _ in cols}
    lines.append("| **mean ± sd** | " + " | ".join(
        f"{format(m, formats.get(k, '.4f'))} ± {format(s, formats.get(k, '.4f').lstrip('+'))}"
        for k, (m, s) in stats.items()) + " |")
    mean_diff = stats["diff"][0]
    ok = abs(mean_diff) <= tolerance
    verdict = (f"Mean Pearson difference (fairl - reference): {mean_diff:+.1e}; tolerance "
               f"±{tolerance}: {'PASS' if ok else 'FAIL'}.")
    return "\n".join(lines), verdict, ok


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fairl", default=os.path.join(ROOT, "target", "release", "fairl"),
                   help="the fairl binary (default: target/release/fairl)")
    p.add_argument("--seeds", default="0,1,2", help="world seeds per feature encoding (0,1,2)")
    p.add_argument("--features", default="continuous,discrete", help="feature encodings")
    p.add_argument("--grid", type=int, default=10)
    p.add_argument("--objects", type=int, default=15)
    p.add_argument("--trajectories", type=int, default=20)
    p.add_argument("--length", type=int, default=8)
    p.add_argument("--config", default=os.path.join(ROOT, "configs", "maxent.toml"),
                   help="the fairl config to compare (default: configs/maxent.toml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="a fairl --set override, passed through and applied to the reference's "
                        "settings too (repeatable)")
    p.add_argument("--adam-eps", type=float, default=1e-5,
                   help="the reference's Adam epsilon (1e-5: burn's AdamConfig default)")
    p.add_argument("--tolerance", type=float, default=0.02,
                   help="largest accepted |mean pearson difference| (0.02)")
    p.add_argument("--work", help="directory for the datasets and runs (default: a temporary one)")
    p.add_argument("--results", default=os.path.join(ROOT, "scripts", "results", "reference",
                                                     "maxent", "results.md"),
                   help="markdown file to write ('' to skip)")
    args = p.parse_args()

    with open(args.config, "rb") as f:
        config = tomllib.load(f)
    overrides = list(args.overrides)
    want = settings(config, overrides)
    fallback = want["validation_fraction"] > 0
    if fallback:
        print(f"NOTE: the comparison requires train.validation_fraction = 0 (every trajectory "
              f"training, a fixed epoch count, no early stopping); {args.config} gives "
              f"{want['validation_fraction']:g}, so fairl runs with the overrides "
              + " ".join(f"--set {o}" for o in NO_VALIDATION), file=sys.stderr)
        overrides += NO_VALIDATION
        want = settings(config, overrides)
    print(f"settings: {json.dumps(want)}", file=sys.stderr)

    work = args.work or tempfile.mkdtemp(prefix="compare-maxent-")
    rows = []
    for name, data_dir in worlds(args.fairl, work, args.features, args.seeds, args):
        summary, f_reward, f_nll = run_fairl(args.fairl, args.config, overrides, data_dir,
                                             os.path.join(work, "runs", name), want)
        data, r_reward, r_nll = run_reference(data_dir, want, args.adam_eps)
        n = min(len(f_nll), len(r_nll))
        row = {
            **compared(name, summary, f_reward, data, r_reward),
            "nll_gap": max(abs(a - b) for a, b in zip(f_nll[:n], r_nll[:n])),
            "fairl_nll_last": f_nll[-1],
            "ref_nll_last": r_nll[-1],
            # fairl's own pearson, recomputed from its reward.csv (f32): a consistency check.
            "fairl_pearson_csv": ref.pearson(f_reward, data.reward),
        }
        rows.append(row)
        print(f"{name}: fairl {row['fairl_pearson']:.4f} reference {row['ref_pearson']:.4f} "
              f"(r between them {row['agreement']:.6f})", file=sys.stderr)

    cols = [("fairl_pearson", "fairl pearson"), ("ref_pearson", "reference pearson"),
            ("diff", "difference"), ("fairl_evd", "fairl evd"), ("ref_evd", "reference evd"),
            ("agreement", "r(fairl, reference)"), ("nll_gap", "max abs train_nll gap")]
    formats = {"diff": "+.1e", "nll_gap": ".1e", "agreement": ".6f"}
    table, verdict, ok = summary_table(rows, cols, formats, args.tolerance)
    print(table)
    print()
    print(verdict)

    if args.results:
        command = "python3 scripts/reference/compare_maxent.py " + " ".join(shlex.quote(a)
                                                                  for a in sys.argv[1:])
        version = subprocess.run([args.fairl, "--version"], capture_output=True,
                                 text=True).stdout.strip()
        csv_worst = max(abs(r["fairl_pearson"] - r["fairl_pearson_csv"]) for r in rows)
        binary = os.path.abspath(args.fairl)
        config_path = os.path.abspath(args.config)
        config_name = (os.path.relpath(config_path, ROOT)
                       if config_path.startswith(ROOT + os.sep) else config_path)
        with open(config_path, "rb") as f:
            config_bytes = f.read()
        # Read-only git look-ups: the commit, and whether the config differs from it.
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True).stdout.strip() or "unknown"
        committed = subprocess.run(["git", "-C", ROOT, "show", f"HEAD:{config_name}"],
                                   capture_output=True)
        config_state = ("as committed at" if committed.returncode == 0
                        and committed.stdout == config_bytes else "differs from the commit")
        fairl_command = (f"fairl train --config {config_name} --data DIR --out RUN"
                         + "".join(f" --set {o}" for o in overrides))
        provisional = []
        if binary != os.path.join(ROOT, "target", "release", "fairl"):
            provisional.append(f"the binary is `{binary}`, not `target/release/fairl`")
        if args.overrides:
            provisional.append("fairl and the reference ran with `--set` overrides of the "
                               "config: " + ", ".join(f"`{o}`" for o in args.overrides))
        if fallback:
            provisional.append(f"the config's train.validation_fraction is not 0, so the "
                               f"no-validation overrides were added: "
                               + ", ".join(f"`{o}`" for o in NO_VALIDATION))
        note = ""
        if provisional:
            note = ("\n**Not a run of the shipped binary and config as they are**: "
                    + "; ".join(provisional) + ".\n")
        def shown(v):
            return str(v).lower() if isinstance(v, bool) else format(v, "g") if isinstance(
                v, float) else str(v)
        settings_lines = "\n".join(
            f"- `{'model' if k == 'normalize_features' else 'train'}.{k}` = {shown(v)}"
            for k, v in want.items())
        text = f"""# fairl maxent against an independent numpy MaxEnt

Produced by

    {command.strip()}

on {time.strftime("%Y-%m-%d")} with

- the binary `{binary}` ({version});
- the config `{config_name}` (sha256 {hashlib.sha256(config_bytes).hexdigest()[:16]}, \
{config_state} {head}).
{note}
Worlds: `fairl generate objectworld --grid {args.grid} --objects {args.objects} --colours 2 \\
--wind 0.3 --gamma 0.9 --trajectories {args.trajectories} --length {args.length} \\
--features F --seed S` for F in {args.features} and S in {args.seeds}.

fairl, per world:

    {fairl_command}

Settings, read from the config with `tomllib` (fairl's defaults for absent keys, the `--set`
overrides applied), used by the reference and checked against the `config.toml` of every fairl
run:

{settings_lines}

That is a linear reward of the z-scored features (`normalize_features`) from zero, one
full-data optimiser step per epoch, every trajectory training, no early stopping. fairl's pearson
and evd are those of its `summary.json`.

Reference: `scripts/reference/maxent_reference.py` (numpy, f64): finite-horizon soft value iteration over
the demonstrations' horizon, expected visitation counts from the demonstrations' start states,
the same loss and the same steps (Adam: betas 0.9 / 0.999, epsilon {args.adam_eps:g}) from zero,
with burn 0.22's weight decay: coupled L2, `weight_decay * w` added to the gradient of every
parameter (the weights and the bias) before Adam's moment estimates (burn-optim 0.22.1
`src/optim/decay.rs`, `WeightDecay::transform`, called by `src/optim/adam.rs`, `Adam::step`),
not AdamW's decoupled decay.

`r(fairl, reference)` is the Pearson correlation between the two learned rewards; `max abs
train_nll gap` the largest difference, over epochs, between fairl's `metrics.csv` `train_nll` and
the reference's loss at the same epoch (both the loss before that epoch's step, without the
penalty).

{table}

{verdict}

fairl's summary pearson agrees with the Pearson recomputed here from its `reward.csv` to
{csv_worst:.1e}.
"""
        os.makedirs(os.path.dirname(args.results), exist_ok=True)
        with open(args.results, "w") as f:
            f.write(text)
        with open(os.path.splitext(args.results)[0] + ".csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
