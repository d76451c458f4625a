"""The peers a user would pick instead of Algorithm 1, as controllers on the same loop.

Both execute an instruction when one is given (like every learner here, so the
comparison runs on the same instructions) and learn from it.

:class:`PolicyShaping` -- Griffith, Subramanian, Scholz, Isbell and Thomaz,
"Policy Shaping: Integrating Human Feedback with Reinforcement Learning",
NeurIPS 2013. Each instruction of option ``a`` in state ``s`` is one "right"
label for ``a`` and one "wrong" label for every other option, so the net count
``d(s, a)`` is (instructions of ``a`` at ``s``) - (instructions of other
options at ``s``). With the instructor's consistency ``C``,

    P(a optimal | d) = C**d / (C**d + (1 - C)**d),

which multiplies the Q-learner's Boltzmann policy ``exp(Q(s, a) / T)``; the
option is drawn from the normalised product. The counts are per exact state
(as in the paper's tabular setting): Policy Shaping does not generalise.
``C`` is the probability that an instruction is right: ``1 - p`` for the noisy
instructor, 0.99 (ours) for the clean one (C = 1 would turn one instruction into
certainty). ``T`` (ours, default 1 time unit) sets the exploration.

:class:`TamerRL` -- Knox and Stone, "Combining manually specified reward
with..." / "Reinforcement learning from simultaneous human and MDP reward"
(2010, 2012), *action biasing*: the instructions train a model ``H(s, a)``, here
the k-NN's calibrated class posterior (:mod:`mlnlite.instruct.knn`), and the
learner acts epsilon-greedily on ``Q(s, a) + beta_t H(s, a)``. The weight decays
per episode, ``beta_t = beta0 * decay**t``; ours: ``beta0 = 100`` time units (the
order of a whole episode's return, so that an instructed option outweighs an
untried option's optimistic initial value) and ``decay = 0.999`` (half-life
693 episodes), so the bias fades as Q settles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct.arbitration import (
    _KNNController,
    attribute_late,
    first_argmax,
    late_attribution,
)
from mlnlite.instruct.control import (
    EXPLORATION,
    INSTRUCTION,
    MODEL,
    Q_LEARNER,
    CompiledControl,
    KernelController,
    ask_noop,
    observe_noop,
)
from mlnlite.instruct.knn import MAX_CACHE, knn_cached


@numba.njit(cache=True)
def shaping_probability(d: float, c: float) -> float:
    """Return Griffith et al.'s ``C**d / (C**d + (1 - C)**d)`` (stable for large ``|d|``)."""
    if c >= 1.0:
        return 1.0 if d > 0 else (0.0 if d < 0 else 0.5)
    if c <= 0.0:
        return 0.0 if d > 0 else (1.0 if d < 0 else 0.5)
    # = 1 / (1 + ((1 - C) / C)**d), in logs
    x = d * (np.log1p(-c) - np.log(c))
    if x > 700.0:
        return 0.0
    return 1.0 / (1.0 + np.exp(x))


@numba.njit(cache=True)
def _decide_ps(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    delta, par, lag = cs
    n_a = q.shape[1]
    tgt = attribute_late(lag, obs, key, ep, k, instr, ds_s, ds_o, ds_n)
    if instr >= 0:
        if tgt >= 0:
            for a in range(n_a):
                delta[tgt, a] += 1.0 if a == instr else -1.0
        return instr, INSTRUCTION
    c, temp = par[0], par[1]
    qmax = q[row, 0]
    for a in range(1, n_a):
        qmax = max(qmax, q[row, a])
    w = np.empty(n_a)
    tot = 0.0
    for a in range(n_a):
        w[a] = np.exp((q[row, a] - qmax) / temp) * shaping_probability(delta[key, a], c)
        tot += w[a]
    u = rng.random() * tot
    pick = n_a - 1
    acc = 0.0
    for a in range(n_a):
        acc += w[a]
        if u < acc:
            pick = a
            break
    if pick == first_argmax(q, row):
        return pick, Q_LEARNER
    fb = 0
    for a in range(1, n_a):
        if delta[key, a] > delta[key, fb]:
            fb = a
    if delta[key, fb] > 0 and pick == fb:
        return pick, MODEL
    return pick, EXPLORATION


@numba.njit(cache=True)
def _decide_tamer(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    kn, par, lag = cs
    attribute_late(lag, obs, key, ep, k, instr, ds_s, ds_o, ds_n)
    if instr >= 0:
        return instr, INSTRUCTION
    n_a = q.shape[1]
    if rng.random() < eps:
        return min(int(rng.random() * n_a), n_a - 1), EXPLORATION
    beta = par[0] * par[1] ** ep
    pred, conf, post = knn_cached(kn, obs, key, ds_s, ds_o, ds_n)
    best = -np.inf
    ties = 0
    for a in range(n_a):
        v = q[row, a] + (beta * post[a] if pred >= 0 else 0.0)
        if v > best:
            best, ties = v, 1
        elif v == best:
            ties += 1
    j = min(int(rng.random() * ties), ties - 1) if ties > 1 else 0
    pick = 0
    for a in range(n_a):
        v = q[row, a] + (beta * post[a] if pred >= 0 else 0.0)
        if v == best:
            if j == 0:
                pick = a
                break
            j -= 1
    g = first_argmax(q, row)
    return pick, (Q_LEARNER if q[row, pick] == q[row, g] else MODEL)


class PolicyShaping(KernelController):
    """Policy Shaping (Griffith et al. 2013) on the instructions (see the module docstring).

    Parameters
    ----------
    consistency : float
        ``C`` in (0, 1]: the probability that an instruction is right.
    temperature : float
        Boltzmann temperature of the Q-learner's policy (time units).
    instruction_lag : int
        Decisions by which the learner takes its instructor to be late: each
        instruction counts for the state that many decisions earlier
        (:func:`~mlnlite.instruct.arbitration.attribute_late`; 0: the state it
        arrives in).
    """

    name = "policy-shaping"

    def __init__(
        self, consistency: float = 0.99, temperature: float = 1.0, instruction_lag: int = 0
    ) -> None:
        self.consistency = consistency
        self.temperature = temperature
        self.instruction_lag = instruction_lag

    def start(self, learner: Any, env: Any) -> None:
        """Reset the per-state feedback counts."""
        o = "PolicyShaping"
        c, t = self.consistency, self.temperature
        ok = isinstance(c, (int, float)) and 0.0 < c <= 1.0
        check_param("consistency", o, c, ok, "a float in the range (0, 1]")
        ok = isinstance(t, (int, float)) and t > 0.0
        check_param("temperature", o, t, ok, "a float in the range (0, inf)")
        size = env.unwrapped.feature_space.projection().size
        if size > MAX_CACHE:
            raise MLNValueError(
                f"PolicyShaping keeps counts per state; {size} states are too many."
            )
        self.delta_ = np.zeros((size, int(env.unwrapped.action_space.n)))
        self._par = np.array([float(c), float(t)])
        self._lag = late_attribution(self.instruction_lag, o, env)

    def compiled(self) -> CompiledControl:
        """Return the kernels and the counts."""
        state = (self.delta_, self._par, self._lag)
        return CompiledControl(ask_noop, _decide_ps, observe_noop, state)


class TamerRL(_KNNController):
    """TAMER+RL-style action biasing with a k-NN model of the instructions.

    Parameters
    ----------
    beta0 : float
        Initial weight of ``H`` (time units).
    decay : float
        Per-episode factor of the weight, in (0, 1].
    k, categorical, ranges
        The k-NN model (:mod:`mlnlite.instruct.knn`).
    instruction_lag : int
        As :class:`PolicyShaping`'s (the k-NN learns each instruction in the
        state it was meant for).
    """

    name = "tamer-rl"

    def __init__(
        self,
        beta0: float = 100.0,
        decay: float = 0.999,
        k: int = 3,
        categorical: Sequence[str] = (),
        ranges: Mapping[str, float] | None = None,
        instruction_lag: int = 0,
    ) -> None:
        super().__init__(k, categorical, ranges)
        self.beta0 = beta0
        self.decay = decay
        self.instruction_lag = instruction_lag

    def start(self, learner: Any, env: Any) -> None:
        """Build the k-NN model and the memory of recent states for late instructions."""
        super().start(learner, env)
        self._lag = late_attribution(self.instruction_lag, "TamerRL", env)

    def _params(self, learner: Any) -> np.ndarray:
        ok = isinstance(self.beta0, (int, float)) and self.beta0 >= 0
        check_param("beta0", "TamerRL", self.beta0, ok, "a float in the range [0, inf)")
        ok = isinstance(self.decay, (int, float)) and 0 < self.decay <= 1
        check_param("decay", "TamerRL", self.decay, ok, "a float in the range (0, 1]")
        return np.array([float(self.beta0), float(self.decay)])

    def compiled(self) -> CompiledControl:
        """Return the kernels and state."""
        state = (self.model_.kernel_state(), self._par, self._lag)
        return CompiledControl(ask_noop, _decide_tamer, observe_noop, state)


__all__ = ["PolicyShaping", "TamerRL", "shaping_probability"]
