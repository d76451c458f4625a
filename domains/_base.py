"""What the three domains share: a Gymnasium env over compiled kernels.

Each domain keeps its whole state in one ``int64`` vector whose first columns
are the observation, and its dynamics in two numba functions::

    reset_kernel(state, params, rng, start) -> None
    step_kernel(state, action, params, rng) -> (reward, tau, terminated)

``params`` is a ``float64`` vector (the domain's parameter table, packed) and
``rng`` a :class:`numpy.random.Generator`, which numba shares with Python: the
env passes ``self.np_random``, so a seeded env and the compiled learners of
:mod:`mlnlite.instruct` draw exactly the same numbers for the same seed and
follow exactly the same trajectories. ``start`` is an ``int64`` vector fixing
part of the start state (``-1`` entries mean "draw it").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from domains.features import FeatureSpace, Projection, feature_atoms
from mlnlite.errors import MLNValueError, check_param

Kernel = Callable[..., Any]


@dataclass(frozen=True)
class Kernels:
    """The compiled dynamics of one configured domain, as the fast learners need them.

    Parameters
    ----------
    reset : callable
        ``reset(state, params, rng, start)``, a numba function.
    step : callable
        ``step(state, action, params, rng) -> (reward, tau, terminated)``.
    params : numpy.ndarray
        The packed ``float64`` parameter vector.
    state_size : int
        Length of the state vector (observation first).
    n_actions : int
        Number of options.
    gamma : float
        Discount factor the kernels discount rewards within an option by.
    max_steps : int
        Options after which an episode is truncated.
    """

    reset: Kernel
    step: Kernel
    params: np.ndarray
    state_size: int
    n_actions: int
    gamma: float
    max_steps: int


def check_int(name: str, owner: str, value: object, low: int, high: int | None) -> int:
    """Check an integer parameter against ``[low, high]`` and return it."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if ok:
        ok = value >= low and (high is None or value <= high)
    hi = "inf)" if high is None else f"{high}]"
    check_param(name, owner, value, bool(ok), f"an int in the range [{low}, {hi}")
    return int(value)  # type: ignore[arg-type]


def check_float(
    name: str, owner: str, value: object, low: float, high: float, closed: str = "[]"
) -> float:
    """Check a float parameter against an interval (``closed`` like ``"[)"``) and return it."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v >= low if closed[0] == "[" else v > low) and (
            v <= high if closed[1] == "]" else v < high
        )
    check_param(
        name,
        owner,
        value,
        bool(ok),
        f"a float in the range {closed[0]}{low:g}, {high:g}{closed[1]}",
    )
    return float(value)  # type: ignore[arg-type]


class KernelEnv(gym.Env[np.ndarray, np.int64]):
    """A Gymnasium env whose dynamics are a domain's compiled kernels.

    Subclasses set ``owner``, ``option_names``, ``observation_space``,
    ``feature_space`` and ``kernels``, and implement ``_render_text`` and
    ``_render_rgb``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}
    owner: ClassVar[str] = "Env"
    option_names: ClassVar[tuple[str, ...]] = ()
    feature_space: FeatureSpace
    kernels: Kernels

    def _init_common(self, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise MLNValueError(
                f"The 'render_mode' parameter of {self.owner} must be None, 'ansi' or "
                f"'rgb_array'. Got {render_mode!r} instead."
            )
        self.render_mode = render_mode
        self.action_space = gym.spaces.Discrete(len(self.option_names))
        self._state = np.zeros(self.kernels.state_size, dtype=np.int64)
        self._n_obs = int(self.observation_space.shape[0])  # type: ignore[index]
        self._done = True

    @property
    def gamma(self) -> float:
        """Discount factor used within options and by the learners."""
        return self.kernels.gamma

    @property
    def state(self) -> np.ndarray:
        """A copy of the full state vector (observation columns first, then hidden ones)."""
        return self._state.copy()

    def set_state(self, state: np.ndarray | list[int]) -> None:
        """Put the env into a full state (as returned by :attr:`state`), e.g. for scripted tests.

        The episode continues from there as if that state had been reached.
        """
        vec = np.asarray(state, dtype=np.int64)
        if vec.shape != self._state.shape:
            raise MLNValueError(
                f"A {self.owner} state is a vector of {self._state.shape[0]} ints. "
                f"Got shape {vec.shape} instead."
            )
        if not self.observation_space.contains(vec[: self._n_obs]):
            raise MLNValueError(
                f"The observation part of {vec.tolist()} is outside {self.observation_space}."
            )
        self._state[:] = vec
        self._done = False
        self._steps = 0

    def projection(self, names: list[str] | tuple[str, ...] | None = None) -> Projection:
        """Return the projection onto the named features (all features when None)."""
        return self.feature_space.projection(names)

    def features(self, obs: np.ndarray | None = None) -> dict[str, int | tuple[int, ...]]:
        """Return the (current) state as ``{feature name: value}``."""
        return self.feature_space.as_dict(self._obs() if obs is None else obs)

    def evidence(self, obs: np.ndarray | None = None) -> list[str]:
        """Return the (current) state as Alchemy ``.db`` lines (see :func:`feature_atoms`)."""
        return feature_atoms(self.feature_space, self._obs() if obs is None else obs)

    def _obs(self) -> np.ndarray:
        return self._state[: self._n_obs].copy()

    def _start_vector(self, options: dict[str, Any] | None) -> np.ndarray:
        """Translate ``reset(options=...)`` into the kernel's start vector."""
        if options:
            raise MLNValueError(f"{self.owner}.reset() takes no options; got {sorted(options)}.")
        return np.full(1, -1, dtype=np.int64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``seed`` reseeds ``self.np_random`` (the only randomness)."""
        super().reset(seed=seed)
        start = self._start_vector(options)
        self._on_seed(seed)
        self.kernels.reset(self._state, self.kernels.params, self.np_random, start)
        self._done = False
        self._steps = 0
        self._last: dict[str, Any] = {}
        return self._obs(), {}

    def _on_seed(self, seed: int | None) -> None:
        """Redraw what a domain keeps across episodes (called on every reset)."""

    def step(
        self, action: np.int64 | int
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Run one option to completion; ``info["tau"]`` is its duration."""
        if not (
            isinstance(action, (int, np.integer))
            and not isinstance(action, bool)
            and 0 <= int(action) < self.action_space.n
        ):
            names = ", ".join(f"{i}={n}" for i, n in enumerate(self.option_names))
            shown = int(action) if isinstance(action, np.integer) else action
            raise MLNValueError(
                f"The action of {self.owner} must be an int in the range "
                f"[0, {self.action_space.n - 1}] ({names}). Got {shown!r} instead."
            )
        if self._done:
            raise MLNValueError(f"{self.owner}.step() called before reset() or after the end.")
        a = int(action)
        reward, tau, terminated = self.kernels.step(
            self._state, a, self.kernels.params, self.np_random
        )
        self._steps += 1
        # Truncation lives in the env, not a TimeLimit wrapper, so that the compiled
        # learners (which run the kernels directly) truncate at the same step.
        truncated = not terminated and self._steps >= self.kernels.max_steps
        self._done = bool(terminated) or truncated
        self._last = {"option": self.option_names[a], "reward": float(reward)}
        return self._obs(), float(reward), bool(terminated), truncated, {"tau": int(tau)}

    def render(self) -> str | np.ndarray | None:  # type: ignore[override]
        """Return the text picture (``"ansi"``) or an RGB image (``"rgb_array"``)."""
        if self.render_mode == "ansi":
            return self._render_text()
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        return None

    def _render_text(self) -> str:
        raise NotImplementedError

    def _render_rgb(self) -> np.ndarray:
        raise NotImplementedError


def discounted_cost(tau: int, gamma: float) -> float:
    """Return ``sum_{k<tau} gamma**k``: the discounted cost of ``tau`` steps of reward -1."""
    if gamma == 1.0:
        return float(tau)
    return (1.0 - gamma**tau) / (1.0 - gamma)
