"""The default config (configs/objectworld.toml), unchanged, on every kind of dataset the Python
API accepts: no grid, demonstrations as (state, action) pairs, one long trajectory, terminal
states, and Gymnasium's Taxi. Where a setting cannot apply, summary["fallbacks"] names what the
run did instead. FrozenLake and Taxi are also saved and trained by `fairl train`, to the same
reward; the CLI's own tests of the other kinds: tests/every_dataset.rs."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fairl

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "configs" / "objectworld.toml"
FAIRL = ROOT / "target" / "release" / "fairl"


def same_from_the_command_line(ds, run, tmp_path):
    """`ds` saved and trained by `fairl train` with the default: the summary and reward of `run`."""
    ds.save(tmp_path / "saved")
    cli = subprocess.run([FAIRL, "train", "--config", CONFIG, "--data", tmp_path / "saved",
                          "--out", tmp_path / "cli", "--quiet"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert summary.get("fallbacks") == run.summary.get("fallbacks")
    np.testing.assert_array_equal(fairl.Run.load(tmp_path / "cli").reward, run.reward)


def fallback_keys(run):
    return [f["key"] for f in run.summary.get("fallbacks", [])]


def assert_scored(run):
    s = run.summary
    assert -1.0 <= s["pearson"] <= 1.0 and np.isfinite(s["evd"]) and s["evd"] >= 0.0, s


def gridless(ds, tmp_path):
    """`ds` saved and read back without its mdp.toml `grid` line."""
    path = tmp_path / "gridless"
    ds.save(path)
    mdp = path / "mdp.toml"
    mdp.write_text("".join(l for l in mdp.read_text().splitlines(True) if not l.startswith("grid")))
    (path / "objects.csv").unlink(missing_ok=True)  # objects are placed on a grid
    return fairl.Dataset.load(path)


def test_a_gridless_objectworld_trains_and_its_heads_take_feature_rows(tmp_path):
    ds = gridless(fairl.generate("objectworld", seed=4), tmp_path)
    assert ds.grid is None
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    assert_scored(run)
    assert fallback_keys(run) == ["model.value_coordinates"]
    # The value head reads the features alone: f and r take the dataset's rows as they are.
    f = run.vr(ds.features)
    r = run.reward_of(ds.features)
    assert f.shape == r.shape == (ds.states,) and np.all(np.isfinite(f))
    np.testing.assert_allclose(r, run.reward, rtol=1e-5, atol=1e-5)


def test_a_grid_run_says_what_vr_needs_and_its_reward_head_takes_the_features(tmp_path):
    ds = fairl.generate("objectworld", seed=4)
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    assert fallback_keys(run) == []
    with pytest.raises(fairl.FairlError, match=r"pass states .* 10 x 10 grid"):
        run.vr(ds.features)
    f = run.vr(ds.features, states=np.arange(ds.states))
    assert f.shape == (ds.states,)
    np.testing.assert_allclose(run.reward_of(ds.features), run.reward, rtol=1e-5, atol=1e-5)
    # The library's defaults: the paper's one network for f, which has no reward head.
    paper = fairl.train(data=ds, out=tmp_path / "paper", set={"train.epochs": 5})
    with pytest.raises(fairl.FairlError, match="no reward head"):
        paper.reward_of(ds.features)


def test_one_long_trajectory_is_cross_validated_over_time_blocks(tmp_path):
    ds = fairl.generate("objectworld", seed=4, trajectories=1, length=160)
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    assert_scored(run)
    assert fallback_keys(run) == ["train.early_stopping.folds"]
    assert run.summary["cross_validation"]["unit"] == "time-blocks"


gym = pytest.importorskip("gymnasium")


def test_frozen_lake_from_pairs_with_terminal_states(tmp_path):
    env = gym.make("FrozenLake-v1", map_name="8x8")
    rng = np.random.default_rng(3)
    pairs, s = [], 0
    env.reset(seed=3)
    for _ in range(300):
        a = int(rng.integers(4))
        pairs.append((s, a))
        s, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            s, _ = env.reset(seed=int(rng.integers(1 << 30)))
    ds = fairl.Dataset.from_gymnasium(env, np.array(pairs), gamma=0.95)
    assert len(ds.terminal) > 0 and ds.grid == (8, 8)
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    assert_scored(run)
    assert fallback_keys(run) == ["train.early_stopping.folds"]
    assert np.all(run.value[ds.terminal] == 0.0)
    same_from_the_command_line(ds, run, tmp_path)


def test_taxi_from_gymnasium_without_grid_or_reward(tmp_path):
    env = gym.make(next(v for v in ("Taxi-v4", "Taxi-v3") if v in gym.registry))
    rng = np.random.default_rng(5)
    rows = []
    for episode in range(6):
        s, _ = env.reset(seed=int(rng.integers(1 << 30)))
        for step in range(40):
            a = int(rng.integers(6))
            rows.append((episode, step, s, a))
            s, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
    ds = fairl.Dataset.from_gymnasium(env, np.array(rows))
    assert ds.grid is None and ds.reward is None and ds.states == 500
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    assert fallback_keys(run) == ["model.value_coordinates"]
    assert np.all(np.isfinite(run.reward)) and run.reward.shape == (500,)
    assert run.summary.get("pearson") is None
    same_from_the_command_line(ds, run, tmp_path)
