"""FrozenLake-8x8 end to end: a value-iteration expert, epsilon-greedy demonstrations, and the
reward fairl learns from them with the default config."""

from pathlib import Path

import numpy as np
import pytest

import fairl

gym = pytest.importorskip("gymnasium")
CONFIG = Path(__file__).resolve().parents[3] / "configs" / "objectworld.toml"


def expert_q(table, states, actions, gamma):
    """Optimal Q of the environment's own (episodic) rewards, by value iteration."""
    v = np.zeros(states)
    for _ in range(1000):
        q = np.array([[sum(p * (r + gamma * v[n] * (not done)) for p, n, r, done in table[s][a])
                       for a in range(actions)] for s in range(states)])
        v = q.max(axis=1)
    return q


def rollouts(env, q, episodes, epsilon, seed):
    """(trajectory, step, state, action) rows of an epsilon-greedy expert."""
    rng = np.random.default_rng(seed)
    rows = []
    for episode in range(episodes):
        s, _ = env.reset(seed=int(rng.integers(1 << 30)))
        for step in range(200):
            a = int(rng.integers(q.shape[1])) if rng.random() < epsilon else int(q[s].argmax())
            rows.append((episode, step, s, a))
            s, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
    return np.array(rows)


def test_the_goal_is_the_state_with_the_highest_learned_reward(tmp_path):
    env = gym.make("FrozenLake-v1", map_name="8x8")
    gamma = 0.99
    q = expert_q(env.unwrapped.P, 64, 4, gamma)
    ds = fairl.Dataset.from_gymnasium(env, rollouts(env, q, 60, 0.1, seed=1), gamma=gamma)
    desc = env.unwrapped.desc.flatten()
    expected_terminal = [s for s in range(64) if desc[s] in (b"H", b"G")]
    np.testing.assert_array_equal(ds.terminal, expected_terminal)
    assert ds.grid == (8, 8)
    run = fairl.train(data=ds, config=CONFIG, out=tmp_path / "run")
    reward = run.reward
    assert int(np.argmax(reward)) == 63, np.argsort(-reward)[:5]
    # Terminal states end the episode: their value is 0 and their reward is f itself (of the
    # f + f_shift whose reward has the least norm).
    assert np.all(run.value[ds.terminal] == 0.0)
    # The default's value head also reads each row's cell (model.value_coordinates).
    f = run.vr(ds.features, states=np.arange(64)) + run.summary["f_shift"]
    np.testing.assert_allclose(f[ds.terminal], reward[ds.terminal], rtol=1e-4, atol=1e-4)
    assert -1 <= run.summary["pearson"] <= 1 and run.summary["evd"] >= 0
    svg = (tmp_path / "run" / "reward.svg").read_text()
    assert "learned reward" in svg and "true reward" in svg
