"""The Python module against the library and the command line: `pip install ./crates/python`,
then `python3 -m pytest crates/python/tests` (the CLI tests use target/release/fairl)."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fairl

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "configs" / "objectworld.toml"
FAIRL = ROOT / "target" / "release" / "fairl"
# (min_fold_pairs = 0: the folds cross-validate even these 40 pairs, 13 held out per fold.)
SHORT = {"train.epochs": 15, "train.early_stopping.folds": 3, "train.early_stopping.min_fold_pairs": 0}


def small_world(seed=1):
    return fairl.generate("objectworld", grid=6, objects=5, trajectories=8, length=5, seed=seed)


def test_generate_save_and_load_round_trip(tmp_path):
    ds = small_world()
    assert (ds.states, ds.actions, ds.gamma) == (36, 5, 0.9)
    assert ds.features.shape == (36, len(ds.feature_names))
    assert ds.reward.shape == (36,)
    ds.save(tmp_path / "ow")
    back = fairl.Dataset.load(tmp_path / "ow")
    np.testing.assert_array_equal(back.features, ds.features)
    np.testing.assert_array_equal(back.reward, ds.reward)
    # The command line reads what Python wrote.
    out = subprocess.run([FAIRL, "inspect", tmp_path / "ow"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "36" in out.stdout


def test_dense_and_sparse_transitions_give_the_same_dataset(tmp_path):
    S, A = 4, 2
    P = np.zeros((S, A, S))
    for s in range(S):
        P[s, 0, (s + 1) % S] = 0.75
        P[s, 0, s] = 0.25
        P[s, 1, s] = 1.0
    demos = np.array([[0, 0, 0, 0], [0, 1, 1, 0], [1, 0, 3, 1], [1, 1, 3, 1]])
    dense = fairl.Dataset(np.eye(S), P, demos, 0.8, reward=np.arange(S, dtype=float))
    s, a, n = np.nonzero(P)
    sparse = fairl.Dataset(np.eye(S), (s, a, n, P[s, a, n]), demos, 0.8, reward=np.arange(S))
    dense.save(tmp_path / "dense")
    sparse.save(tmp_path / "sparse")
    for name in ["transitions.csv", "demos.csv", "features.csv", "mdp.toml", "reward.csv"]:
        assert (tmp_path / "dense" / name).read_text() == (tmp_path / "sparse" / name).read_text()
    # (state, action) rows of one trajectory.
    one = fairl.Dataset(np.eye(S), P, np.array([[0, 0], [1, 0], [2, 1]]), 0.8)
    assert "trajectories=1, pairs=3" in repr(one)


def test_bad_input_is_a_value_error_naming_it():
    S = 3
    P = np.zeros((S, 1, S))
    P[:, 0, 0] = 1.0
    with pytest.raises(ValueError, match="gamma"):
        fairl.Dataset(np.eye(S), P, np.array([[0, 0]]), 1.5)
    P_bad = P.copy()
    P_bad[1, 0, 0] = 0.5
    with pytest.raises(ValueError, match="state 1 action 0"):
        fairl.Dataset(np.eye(S), P_bad, np.array([[0, 0]]), 0.9)
    with pytest.raises(ValueError, match="demos"):
        fairl.Dataset(np.eye(S), P, np.array([[0, -1]]), 0.9)
    with pytest.raises(ValueError, match="transitions"):
        fairl.Dataset(np.eye(S), np.zeros((S, 1, S + 1)), np.array([[0, 0]]), 0.9)
    with pytest.raises(ValueError, match="grid"):
        fairl.generate("objectworld", grid=0)
    with pytest.raises(ValueError, match="did you mean train.epochs"):
        fairl.train(data=small_world(), config=str(CONFIG), set={"train.epoch": 3})
    with pytest.raises(FileNotFoundError, match="no-such.toml"):
        fairl.train(data=small_world(), config="no-such.toml")
    with pytest.raises(FileNotFoundError, match="no such directory"):
        fairl.Dataset.load("no-such-dataset")


def test_python_and_the_command_line_give_the_same_run(tmp_path):
    ds = small_world(seed=3)
    ds.save(tmp_path / "data")
    args = [f"--set={k}={v}" for k, v in SHORT.items()]
    cli = subprocess.run(
        [FAIRL, "train", "--config", CONFIG, "--data", tmp_path / "data", "--out",
         tmp_path / "cli", "--quiet", *args],
        capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    for data in [tmp_path / "data", ds]:
        run = fairl.train(data=data, config=CONFIG, set=SHORT)
        np.testing.assert_array_equal(run.reward, fairl.Run.load(tmp_path / "cli").reward)
        assert run.summary["pearson"] == json.loads((tmp_path / "cli/summary.json").read_text())["pearson"]


def test_a_run_directory_from_python_is_one_for_the_command_line(tmp_path):
    ds = small_world()
    run = fairl.train(data=ds, config=CONFIG, set=SHORT, out=tmp_path / "run")
    assert Path(run.dir) == tmp_path / "run"
    assert run.reward.shape == (36,) and run.value.shape == (36,) and run.q.shape == (36, 5)
    assert run.summary["epochs"] == len(run.metrics["epoch"])
    assert run.summary["cross_validation"]["folds"] == 3
    # The in-memory dataset lives in the run directory, so resume and evaluate find it.
    resumed = subprocess.run([FAIRL, "resume", tmp_path / "run"], capture_output=True, text=True)
    assert resumed.returncode == 0 and "already finished" in resumed.stdout, resumed.stderr
    other = small_world(seed=2)
    scores = run.evaluate(other)
    assert set(scores) >= {"pearson", "evd", "nll"} and -1 <= scores["pearson"] <= 1
    cli = subprocess.run([FAIRL, "evaluate", tmp_path / "run", "--json"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    # A second writer is refused.
    with pytest.raises(ValueError, match="not empty"):
        fairl.train(data=ds, config=CONFIG, set=SHORT, out=tmp_path / "run")


def test_vr_is_f_on_any_feature_rows():
    # The paper's single network: R = f - gamma V, so f = R + gamma V on the run's own states.
    ds = small_world()
    run = fairl.train(data=ds, config=CONFIG, set={
        **SHORT, "model.heads": "joint", "irl.consistency": 0.0, "model.reward_hidden": None,
        "model.value_coordinates": None})
    f = run.vr(ds.features)
    assert f.shape == (36,)
    np.testing.assert_allclose(f, run.reward + ds.gamma * run.value, rtol=1e-4, atol=1e-4)
    # Any rows: a subset gives the same values.
    np.testing.assert_allclose(run.vr(ds.features[5:9]), f[5:9], rtol=1e-6)
    with pytest.raises(ValueError, match="feature columns"):
        run.vr(np.zeros((2, ds.features.shape[1] + 1)))
    with pytest.raises(fairl.FairlError, match="model.value_coordinates"):
        run.vr(ds.features, states=np.arange(36))


def test_bad_input_is_a_fairl_error():
    assert issubclass(fairl.FairlError, ValueError)
    S = 3
    P = np.zeros((S, 1, S))
    P[:, 0, 0] = 1.0
    with pytest.raises(fairl.FairlError, match="gamma"):
        fairl.Dataset(np.eye(S), P, np.array([[0, 0]]), 1.5)
    features = np.eye(S)
    features[1, 2] = np.nan
    with pytest.raises(fairl.FairlError, match="state 1"):
        fairl.Dataset(features, P, np.array([[0, 0]]), 0.9)
    with pytest.raises(fairl.FairlError, match=r"shape \[3, 1, 4\]"):
        fairl.Dataset(np.eye(S), np.zeros((S, 1, S + 1)), np.array([[0, 0]]), 0.9)


def test_an_existing_out_is_refused_saying_what_to_pass_and_force_replaces_it(tmp_path):
    ds = small_world()
    sets = {**SHORT, "train.ensemble": 1, "train.epochs": 3}
    first = fairl.train(data=ds, config=CONFIG, set=sets, out=tmp_path / "run")
    with pytest.raises(fairl.FairlError, match=r"force=True"):
        fairl.train(data=ds, config=CONFIG, set=sets, out=tmp_path / "run")
    again = fairl.train(data=ds, config=CONFIG, set=sets, out=tmp_path / "run", force=True)
    np.testing.assert_array_equal(again.reward, first.reward)


gym = pytest.importorskip("gymnasium")


def test_frozen_lake_becomes_a_dataset_with_absorbing_terminals_and_its_reward():
    env = gym.make("FrozenLake-v1", map_name="8x8")
    table = env.unwrapped.P
    ds = fairl.Dataset.from_gymnasium(env, np.array([[0, 1], [8, 2]]), gamma=0.95)
    assert (ds.states, ds.actions, ds.gamma) == (64, 4, 0.95)
    np.testing.assert_array_equal(ds.features, np.eye(64, dtype=np.float32))
    # The reward of arriving: 1 at the goal only; holes and the goal are absorbing.
    assert ds.reward[63] == 1.0 and ds.reward.sum() == 1.0
    holes = {n for s in table for a in table[s] for p, n, r, done in table[s][a] if done}
    assert 63 in holes and len(holes) > 1
    import tempfile, pathlib
    with tempfile.TemporaryDirectory() as tmp:
        ds.save(pathlib.Path(tmp) / "lake")
        rows = np.loadtxt(pathlib.Path(tmp) / "lake" / "transitions.csv", delimiter=",", skiprows=1)
    for s in holes:
        mine = rows[rows[:, 0] == s]
        assert np.all(mine[:, 2] == s) and np.all(mine[:, 3] == 1.0), s
    # Elsewhere the table is the environment's (merged successors summed).
    mine = rows[(rows[:, 0] == 0) & (rows[:, 1] == 0)]
    expected = {}
    for p, n, r, done in table[0][0]:
        expected[n] = expected.get(n, 0.0) + p
    assert {int(n): round(p, 6) for n, p in mine[:, 2:]} == {n: round(p, 6) for n, p in expected.items()}


def test_a_reward_that_depends_on_more_than_the_next_state_is_left_out():
    env = gym.make("CliffWalking-v1" if "CliffWalking-v1" in gym.registry else "CliffWalking-v0")
    ds = fairl.Dataset.from_gymnasium(env, np.array([[36, 0]]))
    assert ds.states == 48 and ds.reward is None
    # Without a gamma, the discount of every other default of fairl (fairl generate, the configs).
    assert ds.gamma == 0.9


safetensors_numpy = pytest.importorskip("safetensors.numpy")


def numpy_f(tensors, meta, x, prefix="", inputs=None):
    act = {"tanh": np.tanh, "relu": lambda v: np.maximum(v, 0.0),
           "elu": lambda v: np.where(v > 0, v, np.expm1(v)), "none": lambda v: v}[meta["activation"]]
    z = x
    if "feature_mean" in tensors:
        z = (x - tensors["feature_mean"]) / tensors["feature_std"]
    z = z[:, :inputs]
    layers = len([k for k in tensors if k.startswith(prefix + "layer") and k.endswith(".weight")])
    for i in range(layers):
        z = z @ tensors[f"{prefix}layer{i}.weight"] + tensors[f"{prefix}layer{i}.bias"]
        if i < layers - 1:
            z = act(z)
    return z[:, 0]


@pytest.mark.parametrize("heads", ["split", "joint"])
def test_the_exported_vr_function_evaluates_in_numpy_as_vr(tmp_path, heads):
    from safetensors import safe_open
    ds = small_world()
    # The value head on the features alone (test_value_coordinates_... has it on the cell); the
    # split heads read standardised features (the shipped config's "except-indicators", on these
    # continuous features every column), the joint network raw ones, so that both ways of reading
    # the features are exported.
    one = {**SHORT, "train.ensemble": 1, "model.value_coordinates": None}
    sets = one if heads == "split" else {
        **one, "model.heads": "joint", "irl.consistency": 0.0, "model.reward_hidden": None,
        "model.normalize_features": False}
    run = fairl.train(data=ds, config=CONFIG, set=sets, out=tmp_path / "run")
    run.export_safetensors(tmp_path / "f.safetensors")
    tensors = safetensors_numpy.load_file(tmp_path / "f.safetensors")
    with safe_open(tmp_path / "f.safetensors", framework="numpy") as f:
        meta = f.metadata()
    assert (meta["kind"], meta["heads"], meta["activation"]) == ("mlp", heads, "tanh")
    assert json.loads(meta["hidden"]) == [32, 32]
    assert ("feature_mean" in tensors) == (heads == "split")
    if heads == "split":
        assert json.loads(meta["reward_hidden"]) == [8]
    x = ds.features.astype(np.float64)
    if heads == "split":
        f = numpy_f(tensors, meta, x, "reward.") + float(meta["gamma"]) * numpy_f(tensors, meta, x, "value.")
    else:
        f = numpy_f(tensors, meta, x)
    np.testing.assert_allclose(f, run.vr(ds.features), atol=1e-5, rtol=1e-5)
    # The command line writes the same file.
    cli = subprocess.run([FAIRL, "export", tmp_path / "run", "--out", tmp_path / "cli.safetensors"],
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    # (The same tensors and metadata; the header's metadata order is the safetensors crate's.)
    again = safetensors_numpy.load_file(tmp_path / "cli.safetensors")
    assert sorted(again) == sorted(tensors)
    for name in tensors:
        np.testing.assert_array_equal(again[name], tensors[name])
    with safe_open(tmp_path / "cli.safetensors", framework="numpy") as f:
        assert f.metadata() == meta


def test_a_gp_run_is_not_exported(tmp_path):
    run = fairl.train(data=small_world(), config=CONFIG, set={
        # Switching the family drops the MLP's keys (heads, layer sizes) of the config.
        **SHORT, "model.kind": "gp", "irl.consistency": 0.0, "model.inducing": 8})
    with pytest.raises(fairl.FairlError, match="GP"):
        run.export_safetensors(tmp_path / "gp.safetensors")


def test_an_ensemble_is_the_mean_of_its_members_and_exports_member_by_member(tmp_path):
    # Members 1.. are runs of one model with the next seeds; the reported f is the members' mean.
    ds = small_world()
    sets = {**SHORT, "train.early_stopping.folds": 0, "train.epochs": 8, "train.ensemble": 1,
            "model.value_coordinates": None}
    ens = fairl.train(data=ds, config=CONFIG, set={**sets, "train.ensemble": 2}, out=tmp_path / "e")
    one = fairl.train(data=ds, config=CONFIG, set=sets, out=tmp_path / "s0")
    two = fairl.train(data=ds, config=CONFIG, set={**sets, "train.seed": 1}, out=tmp_path / "s1")
    assert ens.summary["ensemble"] == 2 and "ensemble" not in one.summary
    np.testing.assert_allclose(ens.reward, (one.reward + two.reward) / 2, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ens.vr(ds.features), (one.vr(ds.features) + two.vr(ds.features)) / 2,
                               rtol=1e-5, atol=1e-5)
    from safetensors import safe_open
    ens.export_safetensors(tmp_path / "e.safetensors")
    tensors = safetensors_numpy.load_file(tmp_path / "e.safetensors")
    with safe_open(tmp_path / "e.safetensors", framework="numpy") as f:
        meta = f.metadata()
    assert meta["ensemble"] == "2" and meta["heads"] == "split"
    x = ds.features.astype(np.float64)
    gamma = float(meta["gamma"])
    f = [numpy_f(tensors, meta, x, f"member{i}.reward.") + gamma * numpy_f(tensors, meta, x, f"member{i}.value.")
         for i in range(2)]
    np.testing.assert_allclose((f[0] + f[1]) / 2, ens.vr(ds.features), atol=1e-5, rtol=1e-5)


def test_value_coordinates_append_the_cell_for_the_value_head_alone(tmp_path):
    ds = small_world()
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run", set={
        **SHORT, "train.ensemble": 1})
    assert "value_coordinates = true" in (tmp_path / "run" / "config.toml").read_text(), "the default"
    # f takes the features with each cell's grid_x and grid_y appended (state = x + 6 y).
    cells = np.arange(36)
    x = np.hstack([ds.features, np.stack([cells % 6, cells // 6], axis=1)]).astype(np.float64)
    with pytest.raises(ValueError, match="grid_x"):
        run.vr(ds.features)
    run.export_safetensors(tmp_path / "f.safetensors")
    tensors = safetensors_numpy.load_file(tmp_path / "f.safetensors")
    from safetensors import safe_open
    with safe_open(tmp_path / "f.safetensors", framework="numpy") as f:
        meta = f.metadata()
    d = ds.features.shape[1]
    assert meta["reward_inputs"] == str(d) and meta["features"].endswith(",grid_x,grid_y")
    f = (numpy_f(tensors, meta, x, "reward.", inputs=d)
         + float(meta["gamma"]) * numpy_f(tensors, meta, x, "value."))
    np.testing.assert_allclose(f, run.vr(x), atol=1e-5, rtol=1e-5)
    # states appends the same columns; refused with the wrong count or off the grid.
    np.testing.assert_array_equal(run.vr(ds.features, states=cells), run.vr(x))
    np.testing.assert_array_equal(run.vr(ds.features[3:5], states=[3, 4]), run.vr(x[3:5]))
    with pytest.raises(fairl.FairlError, match="one state per feature row"):
        run.vr(ds.features, states=[0, 1])
    with pytest.raises(fairl.FairlError, match="not on the run's 6 x 6 grid"):
        run.vr(ds.features[:1], states=[36])
    # The reward head reads the features alone.
    np.testing.assert_allclose(run.reward, numpy_f(tensors, meta, x, "reward.", inputs=d),
                               atol=1e-5, rtol=1e-5)


def test_a_consistency_choice_from_python_is_the_command_lines(tmp_path):
    # irl.consistency_choices as a Python list: the same choice and reward as the command line's.
    ds = small_world()
    ds.save(tmp_path / "ow")
    choice = {**SHORT, "irl.consistency_choices": [0.3, 3.0]}
    run = fairl.train(data=tmp_path / "ow", config=CONFIG, set=choice, out=tmp_path / "py")
    picked = run.summary["consistency_choice"]
    assert picked["candidates"] == [0.3, 3.0] and picked["chosen"] in (0.3, 3.0)
    # The default's irl.consistency_pairs = 160 scales the chosen weight below 160 pairs, as it
    # scales irl.consistency; summary.json states the weight applied.
    scale = max(1.0, 160 / run.summary["train_pairs"])
    assert abs(run.summary["consistency"] - picked["chosen"] * scale) < 1e-12
    cli = subprocess.run(
        [FAIRL, "train", "--config", CONFIG, "--data", tmp_path / "ow", "--out", tmp_path / "cli", "-q"]
        + [a for k, v in SHORT.items() for a in ("--set", f"{k}={v}")]
        + ["--set", "irl.consistency_choices=[0.3, 3.0]"],
        capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    assert json.loads((tmp_path / "cli/summary.json").read_text())["consistency_choice"] == picked
    assert (tmp_path / "cli/reward.csv").read_text() == (tmp_path / "py/reward.csv").read_text()
