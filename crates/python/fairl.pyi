"""Type stubs of the `fairl` extension module (crates/python/src)."""

from os import PathLike
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class FairlError(ValueError):
    """Bad input (a dataset, config, argument or run directory), with the CLI's message."""

_Path = Union[str, PathLike[str]]

class Dataset:
    """An MDP with sparse transitions, a feature row per state, demonstrations and an optional
    true reward: the dataset directory of the command line."""

    def __init__(
        self,
        features: npt.ArrayLike,
        transitions: Union[npt.ArrayLike, Tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]],
        demos: npt.ArrayLike,
        gamma: float,
        reward: Optional[npt.ArrayLike] = None,
        grid: Optional[Tuple[int, int]] = None,
        terminal: Optional[Sequence[int]] = None,
        available: Optional[npt.ArrayLike] = None,
    ) -> None:
        """features [S, d]; transitions a dense [S, A, S] array or (state, action, next_state,
        prob) 1-D arrays; demos [N, 2] (state, action) of one trajectory, [N, 4] (trajectory,
        step, state, action) or [N, 5] (trajectory, step, state, action, goal: the trip's
        destination, absorbing for that trip alone); reward [S] (collected on arriving in a
        state); grid (width,
        height), state index x + y * width; terminal: states where an episode ends (value 0).

        Variable action sets: available [S, A] bool marks the actions each state has. An
        unavailable (state, action) pair has no successors: an all-zero row of the dense array,
        which is refused unless `available` says False there, or a pair the four arrays leave
        out (then `available` is optional; given, it must agree and fixes A). A state without
        any action (a dead end) must be listed in `terminal`; demos never take an unavailable
        action. Q of an unavailable pair is -inf in every run (`Run.q`)."""
    @staticmethod
    def from_gymnasium(
        env: Any, demos: npt.ArrayLike, features: Optional[npt.ArrayLike] = None, gamma: float = 0.9
    ) -> "Dataset":
        """A toy-text environment (FrozenLake, CliffWalking, Taxi) from `env.unwrapped.P`:
        states entered with `terminated` are terminal (value 0, absorbing), one-hot features by
        default, `grid` from FrozenLake's nrow x ncol or CliffWalking's shape, `reward` (of
        arriving in a state) filled only when the environment's reward depends on the next
        state alone (FrozenLake), else None (CliffWalking's cliff, Taxi)."""
    @staticmethod
    def load(path: _Path) -> "Dataset": ...
    def save(self, path: _Path) -> None: ...
    @property
    def states(self) -> int: ...
    @property
    def actions(self) -> int: ...
    @property
    def gamma(self) -> float: ...
    @property
    def features(self) -> np.ndarray: ...
    @property
    def feature_names(self) -> list[str]: ...
    @property
    def reward(self) -> Optional[np.ndarray]: ...
    @property
    def available(self) -> np.ndarray:
        """Which actions each state has: bool [S, A], all True without variable action sets."""
    @property
    def terminal(self) -> np.ndarray:
        """The terminal states, ascending (empty for a continuing MDP)."""
    @property
    def grid(self) -> Optional[Tuple[int, int]]: ...

def generate(env: str, **flags: Any) -> Dataset:
    """A benchmark dataset with the flags of `fairl generate` (env: "objectworld", "gridworld",
    "terrain", "road" (osm="FILE.osm.pbf") or "city"). For road and city the dataset holds the
    training trips; `fairl generate road|city` also writes heldout.csv and geometry.csv."""

def train(
    data: Union[Dataset, _Path, None] = None,
    config: Union[_Path, Mapping[str, Any], None] = None,
    set: Optional[Mapping[str, Any]] = None,
    out: Optional[_Path] = None,
    progress: bool = False,
    force: bool = False,
) -> "Run":
    """Trains as `fairl train` does. data: a Dataset, a dataset directory, or None (the config's
    [data]); config: a TOML path, a dict of the TOML's structure, or None (library defaults);
    set: the command line's --set overrides; out: a run directory to create, or None for a
    temporary one that lives as long as the Run; progress: the command line's progress bar;
    force: replace the files of an existing non-empty out, as --force does.

    Training runs without the GIL. Ctrl-C stops it at the next epoch boundary with a
    checkpoint and raises KeyboardInterrupt; `fairl resume OUT` continues the run. With a grid,
    OUT/reward.svg shows the learned reward beside the true one."""

class Run:
    """A finished run directory."""

    @staticmethod
    def load(path: _Path) -> "Run": ...
    @property
    def dir(self) -> str: ...
    @property
    def reward(self) -> np.ndarray: ...
    @property
    def value(self) -> np.ndarray: ...
    @property
    def q(self) -> np.ndarray:
        """Q [S, A] (`q.csv`); -inf where an action is unavailable in a state."""
    @property
    def summary(self) -> dict[str, Any]: ...
    @property
    def metrics(self) -> dict[str, np.ndarray]: ...
    def vr(self, features: npt.ArrayLike, states: Optional[npt.ArrayLike] = None) -> np.ndarray:
        """f of the trained VR function on feature rows [n, d] -> [n] (of an ensemble,
        train.ensemble > 1: the members' mean f). With model.value_coordinates (the default
        config's) the value head also reads each row's cell: give states [n] (states of the
        run's grid, state = x + y * width), or rows that end with their grid_x and grid_y (the
        run's last two feature columns); states is refused for any other run, and rows of the
        features alone raise FairlError saying so. On a dataset without a grid the default's
        value head reads the features alone (summary["fallbacks"] says so) and no states are
        needed. With terminal states the run's reward, value and q are those of
        f + summary["f_shift"] (the least-norm reward of the family f + c that the data cannot
        tell apart)."""
    def reward_of(self, features: npt.ArrayLike) -> np.ndarray:
        """The reward head of a split-heads run (the default config's) on feature rows [n, d] ->
        [n]: the features alone, in the dataset's units; the value head's cell coordinates are
        not needed (of an ensemble: the members' mean reward). A run of one network for f (the
        paper's joint heads, linear, GP) has no reward head, since its reward
        R = f - gamma V(next state) needs the MDP: FairlError, pointing to reward and evaluate."""
    def export_safetensors(self, path: _Path) -> None:
        """The VR function as safetensors (as `fairl export`): layer{i}.weight [in, out],
        layer{i}.bias [out] (split heads: reward./value. prefixes, f = r + gamma V),
        feature_mean/feature_std [d], metadata kind, heads, activation, hidden, gamma; an ensemble
        (train.ensemble = n) has each member behind member{i}. and metadata ensemble = n (f is
        the members' mean). Raises FairlError for a GP run, which is not layers."""
    def evaluate(self, data: Dataset) -> dict[str, Any]:
        """pearson, evd, nll, states and pairs on another dataset with the same features."""
