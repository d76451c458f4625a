"""Who points: the Sorter's instructors (optimal, noisy, oblivious, a person at a prompt).

Each instructor answers ``point(obs, rng) -> entity``: the entity a person would
point at in state ``obs`` (see :mod:`mlnlite.instruct.sorter.gestures` for how
the learner reads it). The deterministic part of an instructor depends on a
state only through :func:`domains.sorter.relational_key`, so
:meth:`SorterInstructor.table` compiles it into a lookup for the compiled
learner; the noise is drawn there with the learner's generator, exactly as
:meth:`point` draws it.

* :class:`OptimalInstructor` points so that the pi reading is the optimal option
  (:class:`domains.solvers.SorterPolicy`, the discounted optimum).
* ``noise = p`` makes any instructor give a wrong option with probability ``p``
  (uniform among the other seven options, pointed at as
  :func:`~mlnlite.instruct.sorter.gestures.gesture_for_option` says).
* :class:`ObliviousInstructor` ignores colour: it instructs as if every entity had
  the same colour, so it sends the robot to the nearest basket.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numba
import numpy as np
from numba import types
from numba.typed import Dict

from domains.solvers import SorterPolicy
from domains.sorter import BOTAT, COL, DROP, PICKUP, SorterEnv, reachable_states, relational_key
from mlnlite.errors import check_param
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.sorter.gestures import gesture_for_option, phi_reading, pi_reading


class SorterInstructor:
    """Base class: a deterministic pointing rule plus optional noise.

    Parameters
    ----------
    env : SorterEnv
        The domain (its rewards and discount define what is optimal).
    noise : float
        Probability of a wrong option at a decision point.
    """

    name = "instructor"

    def __init__(self, env: SorterEnv, noise: float = 0.0) -> None:
        ok = isinstance(noise, (int, float)) and 0.0 <= noise < 1.0
        check_param("noise", type(self).__name__, noise, ok, "a float in the range [0, 1)")
        self.env = env
        self.noise = float(noise)
        self._policy = SorterPolicy(env)

    def option(self, obs: np.ndarray) -> int:
        """Return the option the instructor means in ``obs`` (noise-free)."""
        return self._policy.policy(obs)

    def point(self, obs: np.ndarray, rng: np.random.Generator) -> int:
        """Return the entity pointed at in ``obs`` (noise drawn from ``rng``)."""
        a = self.option(obs)
        if self.noise > 0.0 and rng.random() < self.noise:
            k = min(int(rng.random() * 7), 6)
            a = k if k < a else k + 1
        return gesture_for_option(obs, a)

    def table(self, patterns: Iterable[Sequence[int]]) -> tuple[Dict, np.ndarray, np.ndarray]:
        """Compile the noise-free rule over every reachable state of the colour patterns.

        Returns ``(index, options, entities)``: ``index`` maps a relational key
        to a row of ``options`` (the meant option) and ``entities`` (where to point).
        """
        from mlnlite.instruct.sorter._kernels import fill_index

        rows: dict[int, int] = {}
        opts: list[int] = []
        ents: list[int] = []
        for p in patterns:
            for k, a, x in self._pattern_rule(tuple(int(c) for c in p)):
                if k in rows:
                    continue
                rows[k] = len(opts)
                opts.append(a)
                ents.append(x)
        index = Dict.empty(key_type=types.int64, value_type=types.int64)
        fill_index(index, np.fromiter(rows, np.int64, len(rows)),
                   np.fromiter(rows.values(), np.int64, len(rows)))  # fmt: skip
        return index, np.array(opts, dtype=np.int64), np.array(ents, dtype=np.int64)

    def _pattern_rule(self, pattern: tuple[int, ...]) -> list[tuple[int, int, int]]:
        """Return ``(relational key, option, entity)`` per reachable state of one colouring.

        Kept per process (``_RULES``): the rule is a function of the instructor's
        kind and the env's rewards and discount, and tabulating it costs one
        exact solve per state (experiment 2: 4,836 states, about 10 s), which
        every run of a worker would otherwise repeat.
        """
        env = self.env
        key = (type(self).__qualname__, env.kernels.params.tobytes(), float(env.gamma), pattern)
        # Only rules known to be functions of the key: a subclass may keep parameters.
        rule = _RULES.get(key) if type(self) in _CACHED_RULES else None
        if rule is None:
            rule = []
            for s in reachable_states(pattern):
                a = self.option(s)
                rule.append((int(relational_key(s)), int(a), int(gesture_for_option(s, a))))
            if len(_RULES) > 4096:
                _RULES.clear()
            if type(self) in _CACHED_RULES:
                _RULES[key] = rule
        return rule


# The noise-free rules per (instructor kind, env, colouring): see _pattern_rule.
_RULES: dict[tuple[Any, ...], list[tuple[int, int, int]]] = {}


class OptimalInstructor(SorterInstructor):
    """Points so that the gesture's pi reading is the optimal option."""

    name = "optimal"


class ObliviousInstructor(SorterInstructor):
    """Ignores colour: instructs as if every object and basket had one colour."""

    name = "oblivious"

    def option(self, obs: np.ndarray) -> int:
        """Return the option that is optimal when colours are ignored."""
        blind = np.asarray(obs, dtype=np.int64).copy()
        blind[COL : COL + 6] = 0
        return self._policy.policy(blind)


INSTRUCTORS = {"optimal": OptimalInstructor, "oblivious": ObliviousInstructor}
_CACHED_RULES = (OptimalInstructor, ObliviousInstructor)


# ------------------------------------------- the core protocol, with a schedule
@numba.njit(cache=True)
def _read_pointing(obs: np.ndarray, a: int) -> int:
    """Return the pi reading of the gesture that means option ``a``."""
    x = obs[BOTAT] if a in (PICKUP, DROP) else a - 2
    if obs[BOTAT] == x:
        return PICKUP if x < 3 else DROP
    return 2 + x


@numba.njit(cache=True)
def _scheduled_instruct(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
    """Kernel of :class:`ScheduledPointing` (the same draws as its ``instruct``)."""
    index, opts, par, used = ins
    if ep >= par[0]:
        if not asked or used[0] >= par[1]:
            return -1
        used[0] += 1
    rk = relational_key(obs)
    if rk not in index:
        raise ValueError("a Sorter state is missing from the compiled instructor")
    a = opts[index[rk]]
    if par[2] > 0.0 and rng.random() < par[2]:
        j = min(int(rng.random() * 7), 6)
        a = j if j < a else j + 1
    return _read_pointing(obs, a)


class ScheduledPointing:
    """A Sorter instructor in the framework's protocol, answering only within its schedule.

    It points at every decision point of episodes ``0 .. cutoff - 1`` and, after
    that, only when asked, at most ``ask_budget`` times; then it is exhausted
    (:meth:`exhausted`) and a learner lets go of it, so no learner can read the
    instructor's table after its instructed episodes. The instruction carries
    both readings of the gesture (pi: the option, Phi: attend to the thing).
    A wrong option (probability ``noise``, uniform among the other seven) is
    drawn from the instructor's generator, the one the learner keeps for it.

    Parameters
    ----------
    inner : SorterInstructor
        Whose rule it follows (tabulated over ``patterns`` for the compiled loop).
    patterns : iterable of colour patterns
        The colourings the episodes can have (``start_patterns``).
    cutoff : int
        First episode without unasked instructions.
    ask_budget : int
        Most instructions given on request after the cut-off.
    noise : float
        Probability of a wrong option.
    """

    def __init__(
        self,
        inner: SorterInstructor,
        patterns: Iterable[Sequence[int]],
        *,
        cutoff: int,
        ask_budget: int = 0,
        noise: float = 0.0,
    ) -> None:
        ok = isinstance(noise, (int, float)) and 0.0 <= noise < 1.0
        check_param("noise", "ScheduledPointing", noise, ok, "a float in the range [0, 1)")
        self.name = inner.name
        self.cutoff = int(cutoff)
        self.ask_budget = int(ask_budget)
        self._index, self._opts, _ = inner.table(patterns)
        self._par = np.array([float(cutoff), float(ask_budget), float(noise)])
        self._used = np.zeros(1, dtype=np.int64)

    def exhausted(self, episode: int) -> bool:
        """Return True when nothing will be answered from ``episode`` on."""
        return episode >= self.cutoff and int(self._used[0]) >= self.ask_budget

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return the pointing instruction at this decision point, or None (see the class)."""
        o = np.asarray(obs, dtype=np.int64)
        a = int(_scheduled_instruct((self._index, self._opts, self._par, self._used), o, 0,
                                    int(episode), int(decision), bool(asked), rng))  # fmt: skip
        if a < 0:
            return None
        x = gesture_for_option(o, a)
        return Instruction(self.name, int(episode), int(decision), tuple(o.tolist()),
                           option=pi_reading(o, x), projection=phi_reading(x))  # fmt: skip

    def compiled(self, space: Any) -> tuple[Any, tuple[Any, ...]]:
        """Return the kernel and its arrays (the table, the schedule, the requests answered)."""
        return _scheduled_instruct, (self._index, self._opts, self._par, self._used)

