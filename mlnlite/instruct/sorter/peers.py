"""Policy Shaping and TAMER+RL on the Sorter, as controllers of the core loop (beyond the thesis).

The same published rules as the Transporter's peers (:mod:`mlnlite.instruct.peers`),
over the Sorter's reduced state: the relational key of
:func:`domains.sorter.relational_key` (the state with its colours up to renaming),
which is what the Sorter's MLN tables are indexed by, so a peer and IF see the
same states as equal. The full state has ``6 * 4 * 8 * n_colors**6`` values, too
many for the per-state tables of the Transporter's peers, and a colour replaced
(experiment 1) would make every state new to them.

:class:`SorterPolicyShaping` -- Griffith et al. (2013). An instruction of option
``a`` at reduced state ``s`` adds 1 to ``d(s, a)`` and subtracts 1 from
``d(s, b)`` for every other option ``b``; the learner draws from

    pi(a | s) proportional to exp(Q(s, a) / T) * C**d / (C**d + (1 - C)**d).

:class:`SorterTamerRL` -- Knox and Stone's action biasing: the instructions train
``H(s, a)``, here the fraction of the instructions at reduced state ``s`` that
named ``a`` (0 at a state never instructed), and the learner acts
epsilon-greedily on ``Q(s, a) + beta_t H(s, a)``, ``beta_t = beta0 * decay**t``
per episode (the Transporter's ``beta0 = 100`` time units, about ten Sorter
episodes' return, and ``decay = 0.999``).

Both execute an instruction when one is given (the loop does), as IF does, so
the three learners of ``sorter-human`` run on the same instructor and schedule
(:class:`~mlnlite.instruct.sorter.instructors.ScheduledPointing`: every decision
of the first six episodes), wrapped by the human-like instructors of
:mod:`mlnlite.instruct.human_instructors`. :func:`fit_peer` runs one.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from domains.sorter import CARRY, DROP, SorterEnv, relational_key
from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.arbitration import attribute_late, late_attribution
from mlnlite.instruct.control import (
    EXPLORATION,
    INSTRUCTION,
    MODEL,
    Q_LEARNER,
    CompiledControl,
    KernelController,
    ask_noop,
)
from mlnlite.instruct.peers import shaping_probability

PEERS = ("policy-shaping", "tamer-rl")
P_WRONG = 5  # the wrong-drop reward's slot in the Sorter's parameter vector (domains.sorter)
# Reduced states that can hold feedback: the instructed episodes meet a few dozen.
MAX_FEEDBACK_STATES = 1 << 16


@numba.njit(cache=True)
def _feedback_row(index, used, rk):  # type: ignore[no-untyped-def]
    """Return the feedback row of reduced state ``rk``, adding one when new (-1: table full)."""
    if rk in index:
        return index[rk]
    if used[0] >= MAX_FEEDBACK_STATES:
        return -1
    r = used[0]
    index[rk] = r
    used[0] += 1
    return r


@numba.njit(cache=True)
def shaping_policy(q_row, d_row, c, temp):  # type: ignore[no-untyped-def]
    """Return Policy Shaping's distribution: Boltzmann(Q / T) times ``C**d / (C**d + (1-C)**d)``."""
    n_a = q_row.shape[0]
    qmax = q_row.max()
    w = np.empty(n_a)
    for a in range(n_a):
        w[a] = np.exp((q_row[a] - qmax) / temp) * shaping_probability(d_row[a], c)
    tot = w.sum()
    if tot <= 0.0:  # every option ruled out by feedback (C = 1): fall back to Boltzmann
        for a in range(n_a):
            w[a] = np.exp((q_row[a] - qmax) / temp)
        tot = w.sum()
    return w / tot


@numba.njit(cache=True)
def tamer_values(q_row, h_counts, beta):  # type: ignore[no-untyped-def]
    """Return ``Q(s, .) + beta H(s, .)``, ``H`` the instructed options' frequencies at ``s``."""
    tot = h_counts.sum()
    if tot <= 0.0:
        return q_row.copy()
    return q_row + beta * h_counts / tot


@numba.njit(cache=True)
def _greedy_random_ties(v, rng):  # type: ignore[no-untyped-def]
    best = v.max()
    ties = 0
    for a in range(v.shape[0]):
        if v[a] == best:
            ties += 1
    j = min(int(rng.random() * ties), ties - 1) if ties > 1 else 0
    for a in range(v.shape[0]):
        if v[a] == best:
            if j == 0:
                return a
            j -= 1
    return 0


@numba.njit(cache=True)
def _observe_wrong(cs, prev, a, src, reward, tau, obs, term, ep, k):  # type: ignore[no-untyped-def]
    """Count a drop into a basket of another colour (the Sorter's per-episode ``wrong``)."""
    wrong, params = cs[4], cs[5]
    if a == DROP and prev[CARRY] > 0 and obs[CARRY] == 0 and reward == params[P_WRONG]:
        wrong[0] += 1.0


@numba.njit(cache=True)
def _start_wrong(cs, obs, ep):  # type: ignore[no-untyped-def]
    cs[4][0] = 0.0
    return False


@numba.njit(cache=True)
def _end_wrong(cs, obs, term, ep, k, out):  # type: ignore[no-untyped-def]
    out[0] = cs[4][0]
    return False


@numba.njit(cache=True)
def _decide_ps(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    index, delta, used, par = cs[0], cs[1], cs[2], cs[3]
    n_a = q.shape[1]
    rk = relational_key(obs)
    # A teacher known to be late: the feedback goes to the state it was meant for.
    tk = attribute_late(cs[6], obs, rk, ep, k, instr, ds_s, ds_o, ds_n)
    if instr >= 0 and tk >= 0:
        r = _feedback_row(index, used, tk)
        if r >= 0:
            for a in range(n_a):
                delta[r, a] += 1.0 if a == instr else -1.0
    if instr >= 0:
        return instr, INSTRUCTION
    d_row = delta[index[rk]] if rk in index else np.zeros(n_a)
    p = shaping_policy(q[row], d_row, par[0], par[1])
    u = rng.random()
    pick = n_a - 1
    acc = 0.0
    for a in range(n_a):
        acc += p[a]
        if u < acc:
            pick = a
            break
    g = 0
    for a in range(1, n_a):
        if q[row, a] > q[row, g]:
            g = a
    if q[row, pick] == q[row, g]:
        return pick, Q_LEARNER
    if d_row[pick] > 0:
        return pick, MODEL
    return pick, EXPLORATION


@numba.njit(cache=True)
def _decide_tamer(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    index, counts, used, par = cs[0], cs[1], cs[2], cs[3]
    n_a = q.shape[1]
    rk = relational_key(obs)
    tk = attribute_late(cs[6], obs, rk, ep, k, instr, ds_s, ds_o, ds_n)
    if instr >= 0:
        r = _feedback_row(index, used, tk) if tk >= 0 else -1
        if r >= 0:
            counts[r, instr] += 1.0
        return instr, INSTRUCTION
    if rng.random() < eps:
        return min(int(rng.random() * n_a), n_a - 1), EXPLORATION
    h = counts[index[rk]] if rk in index else np.zeros(n_a)
    v = tamer_values(q[row], h, par[0] * par[1] ** ep)
    pick = _greedy_random_ties(v, rng)
    qmax = q[row].max()
    return pick, (Q_LEARNER if q[row, pick] == qmax else MODEL)


class _SorterPeer(KernelController):
    """Shared set-up: a feedback table over the reduced states met in instructions.

    Its per-episode output ``wrong`` counts drops into a basket of another
    colour, as Algorithm 2's does. ``instruction_lag`` (decisions by which the
    teacher is known to be late) files each instruction's feedback under the
    reduced state it was meant for, as IF's does
    (:func:`mlnlite.instruct.arbitration.attribute_late`, the Transporter's rule).
    """

    outputs = ("wrong",)
    instruction_lag = 0

    def start(self, learner: Any, env: Any) -> None:
        """Reset the feedback (one row per reduced state instructed)."""
        if not isinstance(env.unwrapped, SorterEnv):
            raise MLNValueError(f"{type(self).__name__} runs on the Sorter (domains.sorter).")
        self._par = self._params()
        self.index_ = qk.new_index()
        self.feedback_ = np.zeros((MAX_FEEDBACK_STATES, int(env.unwrapped.action_space.n)))
        self._used = np.zeros(1, dtype=np.int64)
        self._wrong = np.zeros(1)
        self._env_params = env.unwrapped.kernels.params.astype(np.float64)
        self._lag = late_attribution(self.instruction_lag, type(self).__name__, env)

    def _compiled(self, decide: Any) -> CompiledControl:
        cs = (self.index_, self.feedback_, self._used, self._par, self._wrong, self._env_params,
              self._lag)  # fmt: skip
        return CompiledControl(ask_noop, decide, _observe_wrong, cs, start=_start_wrong,
                               end=_end_wrong)  # fmt: skip

    def _params(self) -> np.ndarray:
        raise NotImplementedError

    def feedback(self, obs: np.ndarray) -> np.ndarray:
        """Return the feedback row of ``obs``'s reduced state (zeros when never instructed)."""
        r = self.index_.get(int(relational_key(np.asarray(obs, dtype=np.int64))), -1)
        return np.zeros(self.feedback_.shape[1]) if r < 0 else self.feedback_[r].copy()


class SorterPolicyShaping(_SorterPeer):
    """Policy Shaping (Griffith et al. 2013) over the Sorter's reduced state (module docstring).

    Parameters
    ----------
    consistency : float
        ``C`` in (0, 1]: the probability that an instruction is right.
    temperature : float
        Boltzmann temperature of the Q-learner's policy (time units).
    instruction_lag : int
        Decisions by which the teacher is known to be late (0: none).
    """

    name = "sorter-policy-shaping"

    def __init__(
        self, consistency: float = 0.99, temperature: float = 1.0, instruction_lag: int = 0
    ) -> None:
        self.consistency = consistency
        self.temperature = temperature
        self.instruction_lag = instruction_lag

    def _params(self) -> np.ndarray:
        o, c, t = "SorterPolicyShaping", self.consistency, self.temperature
        ok = isinstance(c, (int, float)) and not isinstance(c, bool) and 0.0 < c <= 1.0
        check_param("consistency", o, c, ok, "a float in the range (0, 1]")
        ok = isinstance(t, (int, float)) and not isinstance(t, bool) and t > 0.0
        check_param("temperature", o, t, ok, "a float in the range (0, inf)")
        return np.array([float(c), float(t)])

    def compiled(self) -> CompiledControl:
        """Return the kernels and the counts ``d(s, a)``."""
        return self._compiled(_decide_ps)


class SorterTamerRL(_SorterPeer):
    """TAMER+RL action biasing over the Sorter's reduced state (module docstring).

    Parameters
    ----------
    beta0 : float
        Initial weight of ``H`` (time units).
    decay : float
        Per-episode factor of the weight, in (0, 1].
    instruction_lag : int
        Decisions by which the teacher is known to be late (0: none).
    """

    name = "sorter-tamer-rl"

    def __init__(
        self, beta0: float = 100.0, decay: float = 0.999, instruction_lag: int = 0
    ) -> None:
        self.beta0 = beta0
        self.decay = decay
        self.instruction_lag = instruction_lag

    def _params(self) -> np.ndarray:
        o = "SorterTamerRL"
        ok = isinstance(self.beta0, (int, float)) and self.beta0 >= 0
        check_param("beta0", o, self.beta0, ok, "a float in the range [0, inf)")
        ok = isinstance(self.decay, (int, float)) and 0 < self.decay <= 1
        check_param("decay", o, self.decay, ok, "a float in the range (0, 1]")
        return np.array([float(self.beta0), float(self.decay)])

    def compiled(self) -> CompiledControl:
        """Return the kernels and the instruction counts behind ``H``."""
        return self._compiled(_decide_tamer)


def make_peer(peer: str, **kwargs: Any) -> _SorterPeer:
    """Return a Sorter peer by name: ``"policy-shaping"`` or ``"tamer-rl"``."""
    check_param("peer", "make_peer", peer, peer in PEERS, " or ".join(map(repr, PEERS)))
    return SorterPolicyShaping(**kwargs) if peer == "policy-shaping" else SorterTamerRL(**kwargs)


def fit_peer(
    env: Any,
    n_episodes: int,
    peer: _SorterPeer,
    *,
    instructor: Any,
    n_train: int = 6,
    wrap_instructor: Any = None,
    starts: np.ndarray | None = None,
    env_seed: int | None = None,
    seed: int | None = None,
    alpha: float = 0.1,
    epsilon: float = 0.07,
) -> Any:
    """Run one Sorter peer on the core loop; return the fitted :class:`SMDPQLearner`.

    ``instructor`` (a Sorter instructor) points at every decision of the first
    ``n_train`` episodes (:class:`ScheduledPointing`, as for IF);
    ``wrap_instructor`` turns that schedule into a human-like one.
    """
    from mlnlite.instruct.qlearning import SMDPQLearner
    from mlnlite.instruct.sorter.instructors import ScheduledPointing
    from mlnlite.instruct.sorter.learner import start_patterns

    base = env.unwrapped
    st = np.full((1, 7), -1, dtype=np.int64) if starts is None else np.asarray(starts, np.int64)
    patterns = start_patterns(base, None if starts is None else st)
    scheduled: Any = ScheduledPointing(instructor, patterns, cutoff=int(n_train))
    if wrap_instructor is not None:
        scheduled = wrap_instructor(scheduled)
    core = SMDPQLearner(alpha=alpha, epsilon=epsilon, seed=seed)
    core.fit(base, int(n_episodes), starts=st, env_seed=env_seed, controller=peer,
             instructor=scheduled)  # fmt: skip
    return core


__all__ = [
    "MAX_FEEDBACK_STATES",
    "PEERS",
    "SorterPolicyShaping",
    "SorterTamerRL",
    "fit_peer",
    "make_peer",
    "shaping_policy",
    "tamer_values",
]
