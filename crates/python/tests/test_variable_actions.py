"""Variable action sets (issue #34) through Python: the dense transitions take an `available`
[S, A] bool array, the four-array form may leave pairs out, bad input raises an error naming
the argument, and a trained run gives an unavailable action no probability (Q = -inf)."""

from pathlib import Path

import numpy as np
import pytest

import fairl

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "configs" / "objectworld.toml"

# A corridor of 5 cells: action 0 moves right, action 1 left, action 2 stays. The left end has
# no "left", the right end (the goal) is a dead end: terminal, without any action.
S, A = 5, 3
GOAL = S - 1


def corridor():
    P = np.zeros((S, A, S))
    available = np.ones((S, A), dtype=bool)
    for s in range(S - 1):
        P[s, 0, s + 1] = 0.9
        P[s, 0, s] = 0.1
        P[s, 2, s] = 1.0
        if s > 0:
            P[s, 1, s - 1] = 1.0
    available[0, 1] = False
    available[GOAL, :] = False
    return P, available


def demos():
    # Four walks to the right; each stops before the goal, where no step can be taken.
    rows = []
    for t in range(4):
        for step, s in enumerate(range(GOAL)):
            rows.append([t, step, s, 0])
    return np.array(rows)


def features():
    x = np.arange(S, dtype=float)
    return np.stack([x / (S - 1), (x == GOAL).astype(float)], axis=1)


def test_dense_transitions_with_available_and_the_four_arrays_without_the_pairs_agree(tmp_path):
    P, available = corridor()
    dense = fairl.Dataset(features(), P, demos(), 0.9, terminal=[GOAL], available=available)
    np.testing.assert_array_equal(dense.available, available)
    assert dense.actions == A
    s, a, n = np.nonzero(P)
    sparse = fairl.Dataset(features(), (s, a, n, P[s, a, n]), demos(), 0.9, terminal=[GOAL])
    np.testing.assert_array_equal(sparse.available, available)
    # The four arrays with `available` too: the same dataset.
    both = fairl.Dataset(
        features(), (s, a, n, P[s, a, n]), demos(), 0.9, terminal=[GOAL], available=available
    )
    for name, ds in [("dense", dense), ("sparse", sparse), ("both", both)]:
        ds.save(tmp_path / name)
    for name in ["transitions.csv", "demos.csv", "features.csv", "mdp.toml"]:
        text = (tmp_path / "dense" / name).read_text()
        assert text == (tmp_path / "sparse" / name).read_text() == (tmp_path / "both" / name).read_text()
    back = fairl.Dataset.load(tmp_path / "dense")
    np.testing.assert_array_equal(back.available, available)
    # A fully-available dataset reports every action.
    assert fairl.generate("gridworld", grid=3, trajectories=2, length=3).available.all()


def test_bad_availability_raises_an_error_naming_the_argument():
    P, available = corridor()
    f, d = features(), demos()
    # Without `available`, an all-zero row of the dense array is refused, pointing at it.
    with pytest.raises(fairl.FairlError, match=r"available\[0, 1\] = False"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL])
    # `available` and the transitions disagree.
    wrong = available.copy()
    wrong[2, 1] = False
    with pytest.raises(fairl.FairlError, match=r"available\[2, 1\] is False"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL], available=wrong)
    wrong = available.copy()
    wrong[0, 1] = True
    with pytest.raises(fairl.FairlError, match=r"available\[0, 1\] is True"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL], available=wrong)
    with pytest.raises(fairl.FairlError, match="available: shape"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL], available=available[:2])
    with pytest.raises(fairl.FairlError, match="available: 2 columns"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL], available=available[:, :2])
    with pytest.raises(fairl.FairlError, match="available: expected a bool array"):
        fairl.Dataset(f, P, d, 0.9, terminal=[GOAL], available=np.ones(S, dtype=bool))
    s, a, n = np.nonzero(P)
    with pytest.raises(fairl.FairlError, match="names action 2 but available has 2 columns"):
        fairl.Dataset(f, (s, a, n, P[s, a, n]), d, 0.9, terminal=[GOAL], available=available[:, :2])
    # A dead end that is not terminal, and a demonstration of an unavailable action.
    with pytest.raises(fairl.FairlError, match="state 4 has no available action"):
        fairl.Dataset(f, P, d, 0.9, available=available)
    with pytest.raises(fairl.FairlError, match="action 1 is not available in state 0"):
        fairl.Dataset(f, P, np.array([[0, 1], [1, 0]]), 0.9, terminal=[GOAL], available=available)


def test_a_run_gives_an_unavailable_action_no_probability(tmp_path):
    P, available = corridor()
    ds = fairl.Dataset(features(), P, demos(), 0.9, terminal=[GOAL], available=available)
    short = {"train.epochs": 10, "train.early_stopping.folds": 2, "train.early_stopping.min_fold_pairs": 0}
    run = fairl.train(data=ds, config=str(CONFIG), set=short, out=tmp_path / "run")
    q = run.q
    assert q.shape == (S, A)
    np.testing.assert_array_equal(np.isneginf(q), ~available)
    assert np.isfinite(q[available]).all()
    assert np.isfinite(run.reward).all() and np.isfinite(run.value).all()
    # The Boltzmann policy of Q: probability exactly 0 where the action is unavailable.
    rows = q[:GOAL]
    policy = np.exp(rows - rows.max(axis=1, keepdims=True))
    policy /= policy.sum(axis=1, keepdims=True)
    assert (policy[~available[:GOAL]] == 0.0).all()


def test_demos_with_a_goal_column_train_and_a_step_in_the_goal_is_refused(tmp_path):
    # Destinations (issue #34): [N, 5] rows add each trip's goal. Trips on the corridor toward
    # cell 3 and toward cell 0 (the goal is absorbing for its own trip only).
    P, available = corridor()
    rows = [[0, 0, 0, 0, 3], [0, 1, 1, 0, 3], [0, 2, 2, 0, 3], [1, 0, 3, 1, 0], [1, 1, 2, 1, 0],
            [1, 2, 1, 1, 0], [2, 0, 1, 0, 3], [2, 1, 2, 0, 3], [3, 0, 2, 1, 0], [3, 1, 1, 1, 0]]
    ds = fairl.Dataset(features(), P, np.array(rows), 0.9, terminal=[GOAL], available=available)
    ds.save(tmp_path / "data")
    assert (tmp_path / "data" / "demos.csv").read_text().startswith("trajectory,step,state,action,goal\n")
    short = {"train.epochs": 5, "train.early_stopping.folds": 2, "train.early_stopping.min_fold_pairs": 0}
    run = fairl.train(data=ds, config=str(CONFIG), set=short, out=tmp_path / "run")
    assert np.isfinite(run.reward).all()
    # A step taken in the trip's own goal, and a goal that changes within a trip.
    with pytest.raises(fairl.FairlError, match="goal"):
        fairl.Dataset(features(), P, np.array([[0, 0, 3, 1, 3]]), 0.9, terminal=[GOAL], available=available)
    with pytest.raises(fairl.FairlError, match="different goals"):
        fairl.Dataset(features(), P, np.array([[0, 0, 0, 0, 3], [0, 1, 1, 0, 2]]), 0.9,
                      terminal=[GOAL], available=available)


def test_a_generated_city_has_landmark_columns_for_the_value_head():
    # fairl.generate("city") (issue #34): the landmark columns that configs/road.toml gives its
    # value head come last; landmarks=0 leaves them out and changes nothing else.
    ds = fairl.generate("city", blocks=5, trips=6, heldout=0, destinations=2, seed=1)
    names = ds.feature_names
    assert names[-2:] == ["lm7_from", "lm7_to"]
    assert names.index("y") == len(names) - 17
    lm = ds.features[:, -16:]
    assert lm.min() == 0.0 and lm.max() == 1.0
    plain = fairl.generate("city", blocks=5, trips=6, heldout=0, destinations=2, seed=1, landmarks=0)
    assert plain.feature_names[-1] == "y"
    np.testing.assert_array_equal(plain.features, ds.features[:, :-16])
    np.testing.assert_array_equal(plain.reward, ds.reward)
