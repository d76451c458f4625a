"""Instructors: who gives instructions, when, and how good they are (thesis 3.5.2, 5.1).

The protocol is one method::

    instruct(obs, episode, decision, rng, asked=False) -> Instruction | None

called by the learner loop at every decision point, before the controller
chooses. ``rng`` is a generator the learner keeps for its instructor (separate
from its exploration, so that an instructor's draws never shift the learner's).
``asked`` is True when the controller requested help at this decision (see
:mod:`mlnlite.instruct.control`); an instructor may answer or not.

Shipped instructors (all answer from a policy, a callable ``policy(obs) -> option``
defined on *every* state, such as the exact solvers' ``best_option``):

* :class:`OptimalInstructor` -- the thesis's: an instruction with probability
  ``zeta`` per decision point, only in episodes ``< cutoff``.
* :class:`NoisyInstructor` -- the same, but the option is a uniformly drawn
  *wrong* one with probability ``p``.
* :class:`ObliviousInstructor` -- answers as if one feature had a fixed value
  (it ignores that feature), or from a policy that ignores part of the task
  (e.g. the Transporter's slope: :func:`domains.solvers.transporter_slope_blind_policy`).
* :class:`ScriptedInstructor` -- replays given instructions at given
  ``(episode, decision)`` points (e.g. a recorded :class:`InstructionSet`).

Schedule. An instructor answers only within its schedule (the cut-off, and
for the Sorter's :class:`~mlnlite.instruct.sorter.instructors.ScheduledPointing`
a budget of answered requests). ``exhausted(episode)`` says when nothing more
will be answered; the learner then lets go of the instructor (and of the
optimal policy's table it holds), so nothing can read the oracle after its
instructed episodes.

Compiled form. An instructor with a ``compiled(space)`` method returning
``(kernel, state)`` can run inside the compiled learner loop. ``kernel`` is a
numba function ``kernel(state, obs_vec, obs_key, episode, decision, asked, rng)
-> option or -1`` and ``state`` a tuple of numpy arrays it reads; ``obs_key`` is
the mixed-radix key of the full observation (``space.projection().key``). The
Python ``instruct`` and the kernel draw the same random numbers in the same
order, so both paths give the same instructions (a test checks it).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numba
import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct.instructions import Instruction

Policy = Callable[[np.ndarray], int]
MAX_TABLE = 1 << 22  # largest observation space a compiled instructor tabulates


@runtime_checkable
class Instructor(Protocol):
    """Anything that can give (or withhold) an instruction at a decision point."""

    name: str

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return the instruction given at this decision point, or None."""
        ...


# ----------------------------------------------------------------- kernels
@numba.njit(cache=True)
def _policy_instruct(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
    """Kernel of :class:`PolicyInstructor` (the same draws as its ``instruct``)."""
    table, par, answered = ins
    zeta, cutoff, noise, answers, n_act = par[0], par[1], par[2], par[3], int(par[4])
    if ep >= cutoff:
        return -1
    # A request is answered without a draw (within the budget); otherwise one draw decides.
    request = asked and answers > 0.0 and answered[0] < par[5]
    if not request and (zeta <= 0.0 or rng.random() >= zeta):
        return -1
    if request:
        answered[0] += 1
    a = table[key]
    if noise > 0.0 and rng.random() < noise:
        j = min(int(rng.random() * (n_act - 1)), n_act - 2)
        a = j if j < a else j + 1
    return a


@numba.njit(cache=True)
def _scripted_instruct(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
    """Kernel of :class:`ScriptedInstructor`: binary search of ``(episode, decision)``."""
    when, opts, stride = ins
    if k >= stride[0]:
        return -1
    t = ep * stride[0] + k
    i = np.searchsorted(when, t)
    if i < when.shape[0] and when[i] == t:
        return opts[i]
    return -1


# --------------------------------------------------------------- instructors
class PolicyInstructor:
    """Instructions from a policy, with probability ``zeta``, until episode ``cutoff``.

    Parameters
    ----------
    policy : callable
        ``policy(obs) -> option``, defined on every state.
    zeta : float
        Probability of an instruction at a decision point (thesis 3.5.2).
    cutoff : int or None
        Instructions are given only in episodes ``0 .. cutoff - 1`` (None: never cut).
    noise : float
        Probability that an instruction names a uniformly drawn wrong option.
    answers_requests : bool
        Whether a request for help (``asked=True``) is always answered (before
        the cut-off); with ``zeta = 0`` the instructor then speaks only when asked.
    ask_budget : int, optional
        Most requests answered over the instructor's life (None: no limit);
        once it is spent a request is treated as no request.
    n_options : int
        Number of options (needed to draw a wrong one).
    name : str
        Source name recorded in each instruction.
    """

    def __init__(
        self,
        policy: Policy,
        *,
        zeta: float,
        cutoff: int | None = None,
        noise: float = 0.0,
        answers_requests: bool = True,
        ask_budget: int | None = None,
        n_options: int,
        name: str = "policy",
    ) -> None:
        o = type(self).__name__
        ok = isinstance(zeta, (int, float)) and 0.0 <= zeta <= 1.0
        check_param("zeta", o, zeta, ok, "a float in the range [0, 1]")
        ok = cutoff is None or (isinstance(cutoff, (int, np.integer)) and cutoff >= 0)
        check_param("cutoff", o, cutoff, ok, "None or an int in the range [0, inf)")
        ok = isinstance(noise, (int, float)) and 0.0 <= noise <= 1.0
        check_param("noise", o, noise, ok, "a float in the range [0, 1]")
        ok = isinstance(n_options, (int, np.integer)) and n_options >= 1
        check_param("n_options", o, n_options, ok, "an int in the range [1, inf)")
        ok = ask_budget is None or (isinstance(ask_budget, (int, np.integer)) and ask_budget >= 0)
        check_param("ask_budget", o, ask_budget, ok, "None or an int in the range [0, inf)")
        if noise > 0 and n_options < 2:
            raise MLNValueError(f"A noisy {o} needs at least two options.")
        self.policy = policy
        self.zeta = float(zeta)
        self.cutoff = cutoff
        self.noise = float(noise)
        self.answers_requests = bool(answers_requests)
        self.n_options = int(n_options)
        self.name = name
        self.ask_budget = ask_budget
        # Requests answered so far: shared by the Python and the compiled form.
        self._answered = np.zeros(1, dtype=np.int64)

    def _answers_request(self) -> bool:
        budget = math.inf if self.ask_budget is None else self.ask_budget
        return self.answers_requests and int(self._answered[0]) < budget

    def exhausted(self, episode: int) -> bool:
        """Return True when nothing more will be said.

        From the cut-off on, or when it never speaks unasked (``zeta = 0``) and
        has no request left to answer.
        """
        if self.cutoff is not None and episode >= self.cutoff:
            return True
        return self.zeta <= 0.0 and not self._answers_request()

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return an instruction (see the class docstring for when), or None."""
        if self.cutoff is not None and episode >= self.cutoff:
            return None
        request = asked and self._answers_request()
        if not request and (self.zeta <= 0.0 or rng.random() >= self.zeta):
            return None
        if request:
            self._answered[0] += 1
        a = int(self.policy(obs))
        if self.noise > 0.0 and rng.random() < self.noise:
            j = min(int(rng.random() * (self.n_options - 1)), self.n_options - 2)
            a = j if j < a else j + 1
        return Instruction(self.name, episode, decision, tuple(np.asarray(obs).tolist()), a)

    def compiled(self, space: Any) -> tuple[Callable[..., int], tuple[np.ndarray, ...]] | None:
        """Return the kernel and its arrays: the policy tabulated over every observation.

        ``space`` is the env's :class:`~domains.features.FeatureSpace`; None is
        returned when the observation space is too large to tabulate.
        """
        table = tabulate_policy(space, self.policy)
        if table is None:
            return None
        cut = math.inf if self.cutoff is None else float(self.cutoff)
        budget = math.inf if self.ask_budget is None else float(self.ask_budget)
        par = np.array(
            [self.zeta, cut, self.noise, float(self.answers_requests), float(self.n_options),
             budget]
        )  # fmt: skip
        return _policy_instruct, (table, par, self._answered)


class OptimalInstructor(PolicyInstructor):
    """The thesis's instructor: the optimal option with probability ``zeta`` per decision point.

    Parameters
    ----------
    policy : callable
        The optimal policy, ``policy(obs) -> option`` on every state (e.g.
        ``transporter_value_iteration(params).best_option``).
    zeta, cutoff, answers_requests, n_options
        As in :class:`PolicyInstructor`.
    """

    def __init__(
        self,
        policy: Policy,
        *,
        zeta: float,
        cutoff: int | None = None,
        answers_requests: bool = True,
        n_options: int,
    ) -> None:
        super().__init__(
            policy,
            zeta=zeta,
            cutoff=cutoff,
            answers_requests=answers_requests,
            n_options=n_options,
            name="optimal",
        )


class NoisyInstructor(PolicyInstructor):
    """An instructor who names a uniformly drawn wrong option with probability ``p``."""

    def __init__(
        self,
        policy: Policy,
        *,
        p: float,
        zeta: float,
        cutoff: int | None = None,
        answers_requests: bool = True,
        n_options: int,
    ) -> None:
        super().__init__(
            policy,
            zeta=zeta,
            cutoff=cutoff,
            noise=p,
            answers_requests=answers_requests,
            n_options=n_options,
            name=f"noisy(p={p:g})",
        )


class ObliviousInstructor(PolicyInstructor):
    """An instructor who ignores one feature: it answers as if the feature had a fixed value.

    Parameters
    ----------
    policy : callable
        The policy it would follow if it saw everything.
    space : FeatureSpace
        The env's features (to find the feature's columns).
    feature : str
        The feature it ignores.
    value : int or tuple of int
        The value it assumes for that feature.
    zeta, cutoff, answers_requests, n_options
        As in :class:`PolicyInstructor`.
    """

    def __init__(
        self,
        policy: Policy,
        *,
        space: Any,
        feature: str,
        value: int | Sequence[int],
        zeta: float,
        cutoff: int | None = None,
        answers_requests: bool = True,
        n_options: int,
    ) -> None:
        cols = list(space[feature].columns)
        vals = [int(value)] if np.ndim(value) == 0 else [int(v) for v in value]  # type: ignore[arg-type]
        if len(vals) != len(cols):
            raise MLNValueError(
                f"Feature {feature!r} has {len(cols)} column(s); the value {value!r} has "
                f"{len(vals)}."
            )

        def blind(obs: np.ndarray) -> int:
            o = np.array(obs, dtype=np.int64, copy=True)
            o[cols] = vals
            return int(policy(o))

        super().__init__(
            blind,
            zeta=zeta,
            cutoff=cutoff,
            answers_requests=answers_requests,
            n_options=n_options,
            name=f"oblivious({feature})",
        )


class ScriptedInstructor:
    """Replays instructions at fixed ``(episode, decision)`` points, whatever the state.

    Parameters
    ----------
    script : iterable of Instruction or of (episode, decision, option)
        What to say and when; an :class:`InstructionSet` replays a recorded run.
    name : str
        Source name recorded in each replayed instruction.
    """

    def __init__(self, script: Any, name: str = "scripted") -> None:
        rows = []
        for item in script:
            if isinstance(item, Instruction):
                if item.option is None:
                    raise MLNValueError("ScriptedInstructor replays pi readings (options) only.")
                rows.append((item.episode, item.decision, item.option))
            else:
                e, d, a = item
                rows.append((int(e), int(d), int(a)))
        self._by_time = {(e, d): a for e, d, a in rows}
        if len(self._by_time) != len(rows):
            raise MLNValueError("ScriptedInstructor: two instructions at the same decision point.")
        self.name = name
        self._last = max((e for e, _ in self._by_time), default=-1)

    def exhausted(self, episode: int) -> bool:
        """Return True after the last scripted episode."""
        return episode > self._last

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return the scripted instruction of this decision point, if any."""
        a = self._by_time.get((episode, decision))
        if a is None:
            return None
        return Instruction(self.name, episode, decision, tuple(np.asarray(obs).tolist()), a)

    def compiled(self, space: Any) -> tuple[Callable[..., int], tuple[np.ndarray, ...]]:
        """Return the replay kernel and its sorted ``(episode, decision)`` table."""
        stride = 1 + max((d for _, d in self._by_time), default=0)
        items = sorted((e * stride + d, a) for (e, d), a in self._by_time.items())
        when = np.array([t for t, _ in items], dtype=np.int64)
        opts = np.array([a for _, a in items], dtype=np.int64)
        return _scripted_instruct, (when, opts, np.array([stride], dtype=np.int64))


def tabulate_policy(space: Any, policy: Policy) -> np.ndarray | None:
    """Return ``policy`` on every observation, indexed by the full-projection key.

    None when the space has more than ``MAX_TABLE`` states.
    """
    proj = space.projection()
    if proj.size > MAX_TABLE:
        return None
    sizes = [s for f in space.features for s in f.sizes]
    table = np.zeros(proj.size, dtype=np.int64)
    obs = np.zeros(int(max(proj.columns)) + 1, dtype=np.int64)
    for vals in itertools.product(*(range(s) for s in sizes)):
        obs[proj.columns] = vals
        table[proj.key(obs)] = int(policy(obs))
    return table


__all__ = [
    "Instructor",
    "NoisyInstructor",
    "ObliviousInstructor",
    "OptimalInstructor",
    "PolicyInstructor",
    "ScriptedInstructor",
    "tabulate_policy",
]
