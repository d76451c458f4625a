"""Instructors that behave like people: silent, inconsistent and late wrappers (beyond the thesis).

The thesis's instructors always answer, always correctly, at once. Real
teachers do not: Cederborg et al. (2015) found 26 teachers silent about 30% of
the time, and Griffith et al. (2013) model a teacher's consistency ``C``, the
probability that a piece of advice is right. Each class here wraps any
instructor of the core protocol (:mod:`mlnlite.instruct.instructors`: the
Transporter's, the Sorter's, a scripted one) and changes what reaches the
learner:

* :class:`SilentInstructor` -- an instruction the wrapped instructor would give
  is given with probability ``p_answer`` (default 0.7), else withheld;
* :class:`InconsistentInstructor` -- with probability ``1 - consistency`` the
  option of an instruction is replaced by a uniformly drawn *other* option
  (Griffith et al.'s ``C``; a Phi reading is kept);
* :class:`LateInstructor` -- the instruction meant for decision ``k`` arrives at
  decision ``k + 1`` of the same episode, in the state the learner is then in
  (the learner records it there, as a person's late word would be taken); the
  last decision's instruction of an episode is lost.

Each wrapper draws from its own generator (``seed``; :meth:`reseed` sets it
again, which the experiment runner does per run), so its draws never shift the
wrapped instructor's or the learner's. Wrappers compose (a late, silent
teacher is ``LateInstructor(SilentInstructor(...))``), keep the wrapped
instructor's schedule (``cutoff``, ``exhausted``) and run in the compiled loop
when the wrapped one does: the kernel calls the wrapped kernel and then makes
the same draws, in the same order, as the Python ``instruct``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from mlnlite.errors import check_param
from mlnlite.instruct.instructions import Instruction


# ----------------------------------------------------------------- kernels
# A wrapper's compiled state is the wrapped state's arrays followed by its own
# (parameters, generator, and for the late one the pending instruction), flat,
# so that the learner can empty it once the schedule is over. The kernels are
# closures over the wrapped kernel and the position of the wrapper's own items,
# made once per (kind, wrapped kernel, size): every instance with the same
# wrapped kind shares one dispatcher, and the loop compiles once per process.
@functools.cache
def _kernel(kind: str, inner: Any, n_inner: int) -> Any:
    i_par, i_rng, i_pend = n_inner, n_inner + 1, n_inner + 2

    if kind == "silent":

        @numba.njit(cache=False)
        def silent(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
            a = inner(ins[:n_inner], obs, key, ep, k, asked, rng)
            if a >= 0 and ins[i_rng].random() >= ins[i_par][0]:
                return -1
            return a

        return silent
    if kind == "inconsistent":

        @numba.njit(cache=False)
        def inconsistent(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
            a = inner(ins[:n_inner], obs, key, ep, k, asked, rng)
            if a < 0:
                return a
            par, own = ins[i_par], ins[i_rng]
            if own.random() >= par[0]:
                n_act = int(par[1])
                j = min(int(own.random() * (n_act - 1)), n_act - 2)
                a = j if j < a else j + 1
            return a

        return inconsistent

    @numba.njit(cache=False)
    def late(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
        pend = ins[i_pend]
        out = pend[2] if pend[0] == ep and pend[1] == k - 1 else -1
        a = inner(ins[:n_inner], obs, key, ep, k, asked, rng)
        pend[0], pend[1], pend[2] = ep, k, a
        return out

    return late


# --------------------------------------------------------------- wrappers
class _HumanLike:
    """Shared parts of the wrappers: the wrapped instructor's schedule and an own generator."""

    kind = ""

    def __init__(self, inner: Any, *, seed: Any = None) -> None:
        self.inner = inner
        self.reseed(seed)

    @property
    def name(self) -> str:
        """Source name of the instructions: the wrapper around the wrapped one's name."""
        return f"{self.kind}({getattr(self.inner, 'name', 'instructor')})"

    @property
    def cutoff(self) -> int | None:
        """The wrapped instructor's cut-off (the learner ends its chunks there)."""
        return getattr(self.inner, "cutoff", None)

    @property
    def n_options(self) -> int | None:
        """The wrapped instructor's number of options, where it has one."""
        return getattr(self.inner, "n_options", None)

    def exhausted(self, episode: int) -> bool:
        """Return True when the wrapped instructor will say nothing more."""
        done = getattr(self.inner, "exhausted", None)
        return bool(done(episode)) if done is not None else False

    def reseed(self, seed: Any) -> None:
        """Start the wrapper's own generator from ``seed`` (an int, a SeedSequence or None).

        A wrapped wrapper gets an independent child stream of the same seed.
        """
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        own, child = ss.spawn(2)
        self.rng_ = np.random.default_rng(own)
        self._pend = np.full(3, -1, dtype=np.int64)  # the late wrapper's pending instruction
        inner_reseed = getattr(self.inner, "reseed", None)
        if inner_reseed is not None:
            inner_reseed(child)

    def _relabel(self, given: Instruction, option: int | None = None) -> Instruction:
        """Return ``given`` as this wrapper's instruction (its name; ``option`` if given)."""
        opt = given.option if option is None else option
        return dataclasses.replace(given, source=self.name, option=opt)

    def _par(self) -> np.ndarray:
        raise NotImplementedError

    def compiled(self, space: Any) -> tuple[Callable[..., int], tuple[Any, ...]] | None:
        """Return the wrapping kernel and its flat state, or None if the wrapped one has none."""
        make = getattr(self.inner, "compiled", None)
        got = None if make is None else make(space)
        if got is None:
            return None
        kern, state = got
        state = tuple(state)
        own = (self._par(), self.rng_, self._pend)
        return _kernel(self.kind, kern, len(state)), (*state, *own)

    def _given(self, obs: Any, episode: int, decision: int, rng: Any, asked: bool) -> Any:
        return self.inner.instruct(obs, episode, decision, rng, asked=asked)


def _check_probability(owner: str, name: str, value: Any) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0.0 <= value <= 1.0
    check_param(name, owner, value, ok, "a float in the range [0, 1]")
    return float(value)


class SilentInstructor(_HumanLike):
    """Gives each instruction of the wrapped instructor with probability ``p_answer``.

    Parameters
    ----------
    inner : instructor
        The instructor who would speak.
    p_answer : float
        Probability that an instruction (or an answer to a request) is given;
        0.7 is Cederborg et al.'s teachers, silent about 30% of the time.
    seed
        Seed of the wrapper's own generator.
    """

    kind = "silent"

    def __init__(self, inner: Any, *, p_answer: float = 0.7, seed: Any = None) -> None:
        self.p_answer = _check_probability(type(self).__name__, "p_answer", p_answer)
        super().__init__(inner, seed=seed)

    def _par(self) -> np.ndarray:
        return np.array([self.p_answer])

    def instruct(
        self, obs: Any, episode: int, decision: int, rng: Any, asked: bool = False
    ) -> Instruction | None:
        """Return the wrapped instructor's instruction with probability ``p_answer``."""
        given = self._given(obs, episode, decision, rng, asked)
        if given is None:
            return None
        return None if self.rng_.random() >= self.p_answer else self._relabel(given)


class InconsistentInstructor(_HumanLike):
    """Names a uniformly drawn wrong option with probability ``1 - consistency``.

    Parameters
    ----------
    inner : instructor
        The instructor whose advice is garbled.
    consistency : float
        Griffith et al.'s ``C``: the probability that an instruction's option is
        the wrapped instructor's (0.8 and 0.9 in the shipped experiment).
    n_options : int, optional
        Number of options (default: the wrapped instructor's ``n_options``).
    seed
        Seed of the wrapper's own generator.
    """

    kind = "inconsistent"

    def __init__(
        self,
        inner: Any,
        *,
        consistency: float,
        n_options: int | None = None,
        seed: Any = None,
    ) -> None:
        o = type(self).__name__
        self.consistency = _check_probability(o, "consistency", consistency)
        n = getattr(inner, "n_options", None) if n_options is None else n_options
        ok = isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 2
        check_param("n_options", o, n, ok, "an int in the range [2, inf) (or the wrapped one's)")
        self._n_options = int(n)  # type: ignore[arg-type]
        super().__init__(inner, seed=seed)

    @property
    def name(self) -> str:
        """Source name, with ``C``."""
        return f"inconsistent(C={self.consistency:g}, {getattr(self.inner, 'name', '?')})"

    @property
    def n_options(self) -> int:
        """Number of options."""
        return self._n_options

    def _par(self) -> np.ndarray:
        return np.array([self.consistency, float(self._n_options)])

    def instruct(
        self, obs: Any, episode: int, decision: int, rng: Any, asked: bool = False
    ) -> Instruction | None:
        """Return the wrapped instruction, its option replaced by a wrong one at rate ``1 - C``."""
        given = self._given(obs, episode, decision, rng, asked)
        if given is None or given.option is None:
            return None if given is None else self._relabel(given)
        if self.rng_.random() < self.consistency:
            return self._relabel(given)
        a, n = given.option, self._n_options
        j = min(int(self.rng_.random() * (n - 1)), n - 2)
        return self._relabel(given, j if j < a else j + 1)


class LateInstructor(_HumanLike):
    """Delivers each instruction one decision late, in the state the learner is then in.

    Parameters
    ----------
    inner : instructor
        The instructor who is slow to speak.
    seed
        Seed of the wrapper's own generator (it draws nothing; kept for a
        wrapped wrapper's stream).
    """

    kind = "late"

    def _par(self) -> np.ndarray:
        return np.zeros(1)

    def instruct(
        self, obs: Any, episode: int, decision: int, rng: Any, asked: bool = False
    ) -> Instruction | None:
        """Return what the wrapped instructor said at the previous decision of this episode."""
        p = self._pend
        late = None
        if p[0] == episode and p[1] == decision - 1 and p[2] >= 0:
            late = Instruction(self.name, episode, decision, tuple(np.asarray(obs).tolist()),
                               int(p[2]))  # fmt: skip
        given = self._given(obs, episode, decision, rng, asked)
        a = -1 if given is None or given.option is None else int(given.option)
        p[0], p[1], p[2] = episode, decision, a
        return late


def human_like(inner: Any, kind: str, seed: Any = None, **kwargs: Any) -> Any:
    """Return ``inner`` wrapped as ``kind``: silent, inconsistent, late (``none``: unwrapped)."""
    if kind in (None, "", "none"):
        return inner
    kinds = {"silent": SilentInstructor, "inconsistent": InconsistentInstructor,
             "late": LateInstructor}  # fmt: skip
    check_param("kind", "human_like", kind, kind in kinds, " or ".join(map(repr, kinds)))
    return kinds[kind](inner, seed=seed, **kwargs)


__all__ = ["InconsistentInstructor", "LateInstructor", "SilentInstructor", "human_like"]
