"""Algorithm 1 of the thesis (pi-instructions with a k-NN model) and its variants, as controllers.

:class:`Algorithm1` is thesis 3.5.2 / Algorithm 1, branch by branch:

1. an instruction is available: execute it (it is already in ``D_I``);
2. else, with probability epsilon, a uniformly drawn option (``EXPLORATION``);
3. else, if ``conf(Q(s, argmax_b Q(s, b))) < QThresh`` and
   ``conf(kNN(s)) > CThresh``: execute the k-NN's option (source ``MODEL``);
4. else the greedy option of Q (``Q_LEARNER``, ties broken at random).

Exploration (ours: the thesis's learner is "SMDP-Q with an epsilon-greedy
exploration policy" and Algorithm 1 does not say where it sits) comes before
the arbitration, so that every learner here explores alike and the
epsilon-greedy optimum is the common ceiling. Without it, the options the
model never picks would never be tried where the model rules, and with an
optimistic ``q_init`` the Q-learner could never become confident there.

Q is updated after every executed option (the loop does it; see
:mod:`mlnlite.instruct.control`). ``conf(Q)`` is, by default, the evidence of
realised returns (ours, session 8): a second estimate of every Q(s, o) from the
same targets with visit-count steps ``max(alpha, 1/n)``, whose Welch t test
shows an option best at 95% (:func:`evidence_best`); where it does not, the
k-NN's option is executed where the model is confident, tested against the
returns measured so far (session 9's balanced test, :func:`evidence_test`;
session 8's greedy one, :func:`evidence_lead`), and the k-NN votes with the
instructions that the evidence at their own state refutes relabelled
(:func:`relabelled_knn`). Where the model is not confident either, the option of
highest evidence mean is executed once every option has a target (session 11,
:func:`evidence_argmax_tried`), else Q's greedy option. With
``confidence="scale-free"`` (session 6) it is the probability that Q's greedy
option beats the runner-up, from the gap in standard errors once both
estimates are past a burn-in (:func:`greedy_margin_probability`), against 0.95.
With ``confidence="variance"`` it is the thesis's ``1 / variance`` of the
running variance of the estimate
(:func:`~mlnlite.instruct.control.q_confidence`) against QThresh. ``argmax``
is the lowest index among equal values; ``conf(kNN)`` is the inverse squared
distance of :mod:`mlnlite.instruct.knn`.
The other defaults are the thesis's footnote: k = 3, CThresh = 50, QThresh = 0.5.

``ask_for_help=True`` (beyond the thesis): the learner requests an instruction
exactly when both confidences are low (``conf(Q) < QThresh`` and
``conf(kNN) <= CThresh``), i.e. when branch 3 would otherwise be taken for
want of knowledge.

:class:`KNNOnly` chooses from the k-NN model whenever it has instructions (the
thesis's remark that this does worse). :class:`CalibratedArbitration` replaces
both thresholds by probabilities (see its docstring). :class:`ModelCheckedByQ`
lets the Q-learner overrule the model where its (tail-averaged) estimates show
the model's option worse than another (see its docstring).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct._qkernels import explore, first_argmax, greedy
from mlnlite.instruct.control import (
    EXPLORATION,
    INSTRUCTION,
    MODEL,
    Q_LEARNER,
    CompiledControl,
    KernelController,
    observe_noop,
    q_confidence,
)
from mlnlite.instruct.knn import KNNInstructionModel, knn_cached, knn_neighbours, knn_vote


@numba.njit(cache=True)
def attribute_late(lag, obs, key, ep, k, instr, ds_s, ds_o, ds_n):  # type: ignore[no-untyped-def]
    """Remember this decision's state; file a new instruction under the state it was meant for.

    ``lag = (par, ring, tag)`` from :func:`late_attribution`, ``par[0]`` the
    number of decisions ``d`` by which the learner takes its instructor to be
    late. At every decision the state (and its key) goes into a ring of ``d``
    slots. When an instruction arrives (``instr >= 0``, already appended to
    ``D_I`` as row ``ds_n - 1`` in the state it arrived in), its state is
    replaced by the one of decision ``k - d`` of the same episode, or, when
    there is none (``k < d``), its option is cleared (``-1``: the k-NN skips
    it). Returns the key of the state the instruction is filed under (-1:
    none; ``key`` itself when ``d`` is 0, which leaves everything as it is).
    """
    par, ring, tag = lag
    d = int(par[0])
    if d <= 0:
        return key
    i = k % d
    tgt = key
    if instr >= 0:
        if tag[i, 0] == ep and tag[i, 1] == k - d:
            ds_s[ds_n - 1, :] = ring[i]
            tgt = tag[i, 2]
        else:
            ds_o[ds_n - 1] = -1
            tgt = -1
    ring[i, :] = obs
    tag[i, 0], tag[i, 1], tag[i, 2] = ep, k, key
    return tgt


def late_attribution(lag: Any, owner: str, env: Any) -> tuple[np.ndarray, ...]:
    """Return the state :func:`attribute_late` reads, for ``env``'s observations and ``lag``."""
    ok = isinstance(lag, (int, np.integer)) and not isinstance(lag, bool) and lag >= 0
    check_param("instruction_lag", owner, lag, ok, "an int in the range [0, inf)")
    shape = getattr(env.unwrapped.observation_space, "shape", None)
    n_obs = int(shape[0]) if shape else 1
    slots = max(1, int(lag))
    return (
        np.array([float(lag)]),
        np.zeros((slots, n_obs), dtype=np.int64),
        np.full((slots, 3), -1, dtype=np.int64),
    )


def majority_error(k: int, p: float, n_options: int) -> float:
    """Return the probability that a plurality vote of ``k`` labels misses the right option.

    Each label is right with probability ``1 - p`` and else a uniformly drawn
    wrong option (the noise model of :class:`~mlnlite.instruct.instructors.NoisyInstructor`
    and Griffith et al.'s consistency ``C = 1 - p``). A tie that includes the
    right option is lost with probability ``(t - 1) / t`` for ``t`` tied options.
    Exact, by enumerating the label counts.
    """
    from scipy.stats import multinomial

    probs = [1.0 - p] + [p / (n_options - 1)] * (n_options - 1)
    err = 0.0
    for counts in itertools.product(range(k + 1), repeat=n_options):
        if sum(counts) != k:
            continue
        top = max(counts)
        if counts[0] < top:
            lost = 1.0
        else:
            t = sum(c == top for c in counts)
            lost = (t - 1) / t
        if lost:
            err += lost * float(multinomial.pmf(counts, k, probs))
    return err


def k_for_noise(
    k_min: int, k_max: int, n_options: int, delta: float, grid: int = 100
) -> np.ndarray:
    """Return per noise level ``p = i / grid`` the least odd ``k >= k_min`` erring <= ``delta``.

    ``k_max`` where none does. The table :func:`self_agreement_k` reads.
    """
    out = np.full(grid + 1, k_max, dtype=np.int64)
    ks = list(range(k_min, k_max + 1, 2))
    for i in range(grid + 1):
        p = min(i / grid, (n_options - 1) / n_options)
        for k in ks:
            if majority_error(k, p, n_options) <= delta:
                out[i] = k
                break
    return out


@numba.njit(cache=True)
def self_agreement_k(agr, kn, obs, instr, ds_s, ds_o, ds_n):  # type: ignore[no-untyped-def]
    """Count how often the instructor contradicts itself at a state; set the k-NN's k from it.

    ``agr = (pairs, table)``: ``pairs[0]`` pairs of instructions at one and the
    same state, ``pairs[1]`` those naming different options; ``table`` from
    :func:`k_for_noise`. The new instruction (row ``ds_n - 1``, option
    ``instr``, state ``obs``) is paired with every earlier one at its state. For a
    teacher wrong with probability p (uniformly among the other K - 1 options),
    two labels differ with probability ``d = 2p - K/(K-1) p^2``; inverting the
    measured ``d`` gives ``p``, and the k-NN votes over ``table[p]`` neighbours.
    """
    pairs, table = agr
    for i in range(ds_n - 1):
        if ds_o[i] < 0:
            continue
        same = True
        for j in range(obs.shape[0]):
            if ds_s[i, j] != obs[j]:
                same = False
                break
        if same:
            pairs[0] += 1
            if ds_o[i] != instr:
                pairs[1] += 1
    if pairs[0] == 0:
        return
    p = agreement_noise(pairs, kn[5].shape[1])
    grid = table.shape[0] - 1
    kn[2][0] = float(table[min(grid, int(p * grid + 0.5))])


@numba.njit(cache=True)
def agreement_noise(pairs, n_opt):  # type: ignore[no-untyped-def]
    """Return the teacher's error rate p from its self-agreement counts (0 with no pair).

    Two labels at one state differ with probability ``d = 2p - K/(K-1) p^2``
    (:func:`self_agreement_k`); this inverts the measured ``d``.
    """
    if pairs[0] == 0:
        return 0.0
    d = pairs[1] / pairs[0]
    a = n_opt / (n_opt - 1.0)
    disc = max(0.0, 1.0 - a * d)
    return (1.0 - math.sqrt(disc)) / a


def own_vote_table(k_max: int, n_options: int, delta: float, grid: int = 100) -> np.ndarray:
    """Return per noise level ``p = i / grid`` the least ``m >= 1`` own labels erring <= ``delta``.

    How many instructions at the state itself a plurality vote needs before it
    errs at most ``delta`` (:func:`majority_error`); ``k_max + 1`` where none up
    to ``k_max`` does. A teacher who never contradicts itself (p = 0) needs 1.
    """
    out = np.full(grid + 1, k_max + 1, dtype=np.int64)
    for i in range(grid + 1):
        p = min(i / grid, (n_options - 1) / n_options)
        for m in range(1, k_max + 1):
            if majority_error(m, p, n_options) <= delta:
                out[i] = m
                break
    return out


# ----------------------------------------------------- the evidence of realised returns
# confidence="evidence" (session 8, issue 24 item 2): a second estimate of every
# Q(s, o), from the same SMDP targets as Q but with visit-count steps
# alpha_n = max(alpha, 1/n), so its first update forgets q_init entirely and its
# standard error shrinks as 1/sqrt(n) instead of stopping at the constant step's
# floor. Derivation: docs/DOMAINS.md, "Evidence of realised returns".
EV_N, EV_MEAN, EV_SS, EV_W2 = 0, 1, 2, 3
EV_MIN_TARGETS = 3  # a t statistic with >= 2 degrees of freedom (finite-variance t)


def t_quantiles(p: float, nu_max: int = 200) -> np.ndarray:
    """Return Student's t quantile ``t_p(nu)`` for ``nu = 0 .. nu_max`` (entry 0 unused: inf)."""
    from scipy.stats import t as student_t

    out = np.empty(nu_max + 1)
    out[0] = np.inf
    out[1:] = student_t.ppf(p, np.arange(1, nu_max + 1))
    return out


@numba.njit(cache=True)
def evidence_fold(ev, key, a, x, alpha):  # type: ignore[no-untyped-def]
    """Fold the target ``x`` of option ``a`` at state ``key`` into its evidence.

    ``ev[EV_N]`` counts the targets, ``ev[EV_MEAN]`` is their weighted mean with
    steps ``max(alpha, 1/n)``, ``ev[EV_SS]`` the matching weighted (population)
    variance and ``ev[EV_W2]`` the sum of the squared weights, so that the mean's
    squared standard error is ``SS * W2 / (1 - W2)`` (``SS / (n - 1)`` while the
    steps are 1/n: the sample variance over n).
    """
    c = ev[EV_N, key, a] + 1.0
    ev[EV_N, key, a] = c
    st = max(alpha, 1.0 / c)
    d = x - ev[EV_MEAN, key, a]
    ev[EV_MEAN, key, a] += st * d
    ev[EV_SS, key, a] = (1.0 - st) * (ev[EV_SS, key, a] + st * d * d)
    ev[EV_W2, key, a] = (1.0 - st) * (1.0 - st) * ev[EV_W2, key, a] + st * st


@numba.njit(cache=True)
def evidence_value(ev, key):  # type: ignore[no-untyped-def]
    """Return ``(max over tried options of the evidence mean at key, True)``, or ``(0, False)``."""
    best = 0.0
    found = False
    for a in range(ev.shape[2]):
        if ev[EV_N, key, a] >= 1.0 and (not found or ev[EV_MEAN, key, a] > best):
            best = ev[EV_MEAN, key, a]
            found = True
    return best, found


@numba.njit(cache=True)
def welch_df_index(nu, nu_max):  # type: ignore[no-untyped-def]
    """Return the Welch-Satterthwaite degrees of freedom ``nu`` rounded down, in ``[1, nu_max]``.

    The formula is evaluated in floats, so an integer result can land a hair
    below it (2 as 1.9999999999999996 where one side's mean is exact); rounding
    that down would take the quantile of one degree of freedom fewer (6.31
    instead of 2.92 at 95%). A tolerance of 1e-9 keeps such values whole.
    """
    return min(nu_max, max(1, int(nu + 1e-9)))


@numba.njit(cache=True)
def evidence_best(ev, key, tq):  # type: ignore[no-untyped-def]
    """Return the option the evidence shows best at ``key`` at level ``p``, or -1.

    ``g`` (highest evidence mean) is shown best when, for every other option
    ``b``, both have at least ``EV_MIN_TARGETS`` targets and Welch's t statistic
    of ``mean_g - mean_b`` reaches ``tq[nu]``, the one-sided ``p`` quantile of
    Student's t at the Welch-Satterthwaite degrees of freedom (rounded down).
    A ratio of differences of returns, so scale-free; no burn-in is needed
    because no share of q_init remains after the first target.
    """
    n_a = ev.shape[2]
    g = -1
    for a in range(n_a):
        if ev[EV_N, key, a] < EV_MIN_TARGETS:
            return -1
        if g < 0 or ev[EV_MEAN, key, a] > ev[EV_MEAN, key, g]:
            g = a
    w2g = ev[EV_W2, key, g]
    se2g = ev[EV_SS, key, g] * w2g / (1.0 - w2g)
    dfg = 1.0 / w2g - 1.0
    nu_max = tq.shape[0] - 1
    for b in range(n_a):
        if b == g:
            continue
        w2b = ev[EV_W2, key, b]
        se2b = ev[EV_SS, key, b] * w2b / (1.0 - w2b)
        dfb = 1.0 / w2b - 1.0
        gap = ev[EV_MEAN, key, g] - ev[EV_MEAN, key, b]
        se2 = se2g + se2b
        if se2 <= 0.0:
            if gap <= 0.0:
                return -1
            continue
        nu = se2 * se2 / (se2g * se2g / dfg + se2b * se2b / dfb)
        i = welch_df_index(nu, nu_max)
        if gap < tq[i] * math.sqrt(se2):
            return -1
    return g


@numba.njit(cache=True)
def evidence_argmax_tried(ev, key):  # type: ignore[no-untyped-def]
    """Return the option of highest evidence mean at ``key`` once every option has a target, or -1.

    Lowest index on ties. Unlike Q's greedy option it holds no share of q_init.
    """
    g = -1
    for a in range(ev.shape[2]):
        if ev[EV_N, key, a] < 1.0:
            return -1
        if g < 0 or ev[EV_MEAN, key, a] > ev[EV_MEAN, key, g]:
            g = a
    return g


@numba.njit(cache=True)
def evidence_lead(ev, key, c):  # type: ignore[no-untyped-def]
    """Return the option whose realised returns beat the model's option ``c`` at ``key``, or -1.

    Among the options with at least one target and a higher evidence mean than
    ``c`` (which must have a target itself), the one of highest mean (lowest
    index on ties): the returns measured so far contradict the model there.
    """
    if ev[EV_N, key, c] < 1.0:
        return -1
    b = -1
    for a in range(ev.shape[2]):
        if a == c or ev[EV_N, key, a] < 1.0 or ev[EV_MEAN, key, a] <= ev[EV_MEAN, key, c]:
            continue
        if b < 0 or ev[EV_MEAN, key, a] > ev[EV_MEAN, key, b]:
            b = a
    return b


@numba.njit(cache=True)
def evidence_se2(ev, key, a):  # type: ignore[no-untyped-def]
    """Return the squared standard error of option ``a``'s evidence mean (inf below 2 targets)."""
    if ev[EV_N, key, a] < 2.0:
        return np.inf
    w2 = ev[EV_W2, key, a]
    return ev[EV_SS, key, a] * w2 / (1.0 - w2)


@numba.njit(cache=True)
def evidence_beats(ev, key, b, c, tq):  # type: ignore[no-untyped-def]
    """Return whether option ``b``'s evidence beats option ``c``'s by Welch's t at ``tq``'s level.

    Both need at least ``EV_MIN_TARGETS`` targets; the one-sided quantile at the
    Welch-Satterthwaite degrees of freedom (rounded down), as in
    :func:`evidence_best`. Scale-free: a ratio of differences of returns.
    """
    if ev[EV_N, key, b] < EV_MIN_TARGETS or ev[EV_N, key, c] < EV_MIN_TARGETS:
        return False
    gap = ev[EV_MEAN, key, b] - ev[EV_MEAN, key, c]
    if gap <= 0.0:
        return False
    se2b = evidence_se2(ev, key, b)
    se2c = evidence_se2(ev, key, c)
    se2 = se2b + se2c
    if se2 <= 0.0:
        return True
    dfb = 1.0 / ev[EV_W2, key, b] - 1.0
    dfc = 1.0 / ev[EV_W2, key, c] - 1.0
    nu = se2 * se2 / (se2b * se2b / dfb + se2c * se2c / dfc)
    i = welch_df_index(nu, tq.shape[0] - 1)
    return gap >= tq[i] * math.sqrt(se2)


@numba.njit(cache=True)
def evidence_refutes(ev, key, c, tq):  # type: ignore[no-untyped-def]
    """Return the option whose evidence beats option ``c`` at ``key`` at 95%, or -1.

    Only the option of highest evidence mean other than ``c`` (lowest index on
    ties) is tested (:func:`evidence_beats`): the refutation of the advice "c is
    best here".
    """
    b = -1
    for a in range(ev.shape[2]):
        if a == c or ev[EV_N, key, a] < 1.0:
            continue
        if b < 0 or ev[EV_MEAN, key, a] > ev[EV_MEAN, key, b]:
            b = a
    if b >= 0 and evidence_beats(ev, key, b, c, tq):
        return b
    return -1


@numba.njit(cache=True)
def evidence_se2_gain(ev, key, a, alpha):  # type: ignore[no-untyped-def]
    """Return how much one more target shrinks option ``a``'s squared standard error (inf below 2).

    The mean's squared standard error is ``s^2 W2`` with ``s^2 = SS / (1 - W2)``
    the targets' variance (:func:`evidence_fold`). The next target has the step
    ``st = max(alpha, 1 / (n + 1))`` and leaves ``W2' = (1 - st)^2 W2 + st^2``,
    so its expected gain is ``s^2 (W2 - W2')``: ``s^2 / (n (n + 1))`` while the
    steps are 1/n, and falling geometrically to 0 once they are ``alpha`` (the
    constant step keeps a floor ``alpha / (2 - alpha)`` on ``W2``).
    """
    c = ev[EV_N, key, a]
    if c < 2.0:
        return np.inf
    w2 = ev[EV_W2, key, a]
    st = max(alpha, 1.0 / (c + 1.0))
    w2n = (1.0 - st) * (1.0 - st) * w2 + st * st
    return ev[EV_SS, key, a] / (1.0 - w2) * (w2 - w2n)


@numba.njit(cache=True)
def evidence_test_informative(ev, key, c, tq, alpha):  # type: ignore[no-untyped-def]
    """:func:`evidence_test` with the next target where it shrinks the difference's error most.

    As the balanced test: -1 where no measured option leads the advice ``c``, the
    leader ``b`` where it beats ``c`` at 95%. An undecided comparison sends the
    next target to the side whose next target shrinks the squared standard error
    of ``mean_b - mean_c`` most (:func:`evidence_se2_gain`; ``b`` on ties). A side
    whose steps have reached ``alpha`` (``n + 1 > 1 / alpha``) no longer shrinks
    it, so it is not tried for the test; where neither side is, more tries cannot
    decide it, and the advice is followed (-1).
    """
    b = evidence_lead(ev, key, c)
    if b < 0:
        return -1
    if evidence_beats(ev, key, b, c, tq):
        return b
    lim = 1.0 / alpha
    open_b = ev[EV_N, key, b] + 1.0 <= lim + 1e-9
    open_c = ev[EV_N, key, c] + 1.0 <= lim + 1e-9
    if not open_b and not open_c:
        return -1
    if not open_c:
        return b
    if not open_b:
        return c
    if evidence_se2_gain(ev, key, b, alpha) >= evidence_se2_gain(ev, key, c, alpha):
        return b
    return c


@numba.njit(cache=True)
def evidence_test_thompson(ev, key, c, tq, rng):  # type: ignore[no-untyped-def]
    """:func:`evidence_test` with an undecided test's target drawn by probability matching.

    As the balanced test: -1 where no measured option leads the advice ``c``, the
    leader ``b`` where it beats ``c`` at 95%, and the less certain side while one
    of them has fewer than 2 targets. Otherwise the next target goes to ``b`` with
    the probability that ``b`` is the better of the two under the normal
    approximation of the two means, ``Phi((mean_b - mean_c) / sqrt(se_b^2 +
    se_c^2))`` (Thompson sampling), else to ``c``. One draw from ``rng``.
    """
    b = evidence_lead(ev, key, c)
    if b < 0:
        return -1
    if evidence_beats(ev, key, b, c, tq):
        return b
    se2b = evidence_se2(ev, key, b)
    se2c = evidence_se2(ev, key, c)
    if se2b == np.inf or se2c == np.inf:
        return b if se2b >= se2c else c
    gap = ev[EV_MEAN, key, b] - ev[EV_MEAN, key, c]
    se2 = se2b + se2c
    p_b = 1.0 if se2 <= 0.0 else 0.5 * (1.0 + math.erf(gap / math.sqrt(2.0 * se2)))
    return b if rng.random() < p_b else c


@numba.njit(cache=True)
def evidence_test(ev, key, c, tq):  # type: ignore[no-untyped-def]
    """Return the option that tests the model's advice ``c`` at ``key`` next, or -1 (follow it).

    The balanced test of the advice (session 9). Where no measured option has a
    higher evidence mean than ``c`` (or ``c`` has no target), the returns agree
    with the advice: -1. Where the leader ``b`` beats ``c`` at 95%
    (:func:`evidence_refutes`), the advice is refuted: ``b``. Otherwise the two
    disagree and nothing is decided yet, and the next target goes to the less
    certain of the two, the one of larger squared standard error (inf below 2
    targets; ``b`` on ties): ``b`` or ``c``. So a lucky target of ``b`` costs
    tries only until ``b``'s standard error falls to ``c``'s, and an unlucky run
    of the model's ``c`` is re-measured instead of overruled.
    """
    b = evidence_lead(ev, key, c)  # the leader over c (-1: none, or c has no target)
    if b < 0:
        return -1
    if evidence_beats(ev, key, b, c, tq):
        return b
    if evidence_se2(ev, key, b) >= evidence_se2(ev, key, c):
        return b
    return c


@numba.njit(cache=True)
def relabel_refresh(rl, kn, ev, key, tq):  # type: ignore[no-untyped-def]
    """Record, for every option at ``key``, the option its evidence refutes it with (or -1).

    ``rl`` from :func:`relabel_arrays`, ``(ref, filed, cols, mult, ...)``: ``ref[key, o]`` from
    :func:`evidence_refutes`, ``filed[key]`` > 0 when an instruction is filed
    under ``key``. When a refutation at such a state changes, the k-NN's cached
    predictions are void (``kn[6]``, the versions :func:`knn_cached` checks).
    """
    ref, filed = rl[0], rl[1]
    changed = False
    for o in range(ref.shape[1]):
        r = evidence_refutes(ev, key, o, tq)
        if r != ref[key, o]:
            ref[key, o] = r
            changed = True
    if changed and filed[key] > 0:
        kn[6][:] = -1


def relabel_arrays(proj: Any, n_options: int, kn: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Return the state :func:`relabel_refresh` and :func:`relabelled_knn` read.

    ``(ref, filed, cols, mult)`` (see :func:`relabel_refresh`; ``cols, mult`` the
    full-state key of ``proj``), then the per-state neighbour cache of
    :func:`relabelled_knn` (``nb_ver, nb_m, nb_d, nb_i``: how many rows of
    ``D_I`` it has seen, the number of neighbours kept, their distances and rows;
    one slot per slot of ``kn``'s cache of predictions, room for as many
    neighbours as ``kn`` has), two scratch vectors of that length, and the
    own-state vote's ``[on, m]`` (off) with its table per noise level
    (:func:`own_vote_table`; :func:`relabelled_knn`).
    """
    size = int(proj.size)
    slots, k_cap = int(kn[3].shape[0]), int(kn[7].shape[0])  # as the k-NN's own cache
    return (
        np.full((size, int(n_options)), -1, dtype=np.int64),
        np.zeros(size, dtype=np.int64),
        np.asarray(proj.columns, dtype=np.int64),
        np.asarray(proj.multipliers, dtype=np.int64),
        np.zeros(slots, dtype=np.int64),
        np.zeros(slots, dtype=np.int64),
        np.zeros((slots, k_cap)),
        np.zeros((slots, k_cap), dtype=np.int64),
        np.zeros(k_cap, dtype=np.int64),
        np.arange(k_cap, dtype=np.int64),
        np.zeros(2),  # the own-state vote: [on, own labels needed] (relabelled_knn)
        np.ones(1, dtype=np.int64),  # own labels needed per noise level (own_vote_table)
    )


@numba.njit(cache=True)
def relabelled_knn(kn, rl, obs, key, ds_s, ds_o, n):  # type: ignore[no-untyped-def]
    """:func:`~mlnlite.instruct.knn.knn_cached` over ``D_I`` with refuted instructions relabelled.

    An instruction (state s_i, option o_i) whose option the evidence at s_i
    refutes (``ref[key(s_i), o_i] = b``, :func:`relabel_refresh`) votes for
    ``b``: the k-NN generalises the learner's measured correction of an
    instruction exactly as it generalises the instruction. ``D_I`` itself is
    left as it came. The same per-state cache of predictions as ``knn_cached``
    (voided by a new refutation at an instructed state or a new instruction).
    Below it, each state keeps its nearest instructions (as many as ``kn`` has
    room for) and the number of rows of ``D_I`` they were drawn from: ``D_I``
    only grows and its rows do not change once a query has seen them, so only
    the rows added since are merged in (:func:`~mlnlite.instruct.knn.knn_neighbours`),
    and the ``k`` nearest are the list's first ``k`` (``k`` may change with the
    teacher's agreement). A relabelling changes votes, never distances: a voided
    prediction costs a vote over ``k`` neighbours, not a pass over ``D_I``.
    """
    inv, cat, par, pred_c, conf_c, post_c, ver, _, _ = kn
    ref, _, cols, mult, nb_ver, nb_m, nb_d, nb_i, lab, idx, own, _ = rl
    cached = pred_c.shape[0] > 1
    if cached and ver[key] == n:
        return pred_c[key], conf_c[key], post_c[key]
    slot = key if cached else 0
    if not cached or nb_ver[slot] > n:  # no cache (or rows went away): from scratch
        nb_ver[slot] = 0
        nb_m[slot] = 0
    row_d, row_i = nb_d[slot], nb_i[slot]
    m = knn_neighbours(
        obs, ds_s, ds_o, nb_ver[slot], n, row_d.shape[0], inv, cat, row_d, row_i, nb_m[slot]
    )
    nb_ver[slot], nb_m[slot] = n, m
    m_all = m
    m = min(m, int(par[0]))
    m0 = 0  # instructions at the state itself (distance 0: first in the list)
    if own[0] > 0.0:
        while m0 < m_all and row_d[m0] == 0.0:
            m0 += 1
    near_relabelled = False
    for j in range(max(m, m0)):
        i = row_i[j]
        o = ds_o[i]  # >= 0: knn_neighbours skips cleared instructions
        ki = 0
        for c in range(cols.shape[0]):
            ki += ds_s[i, cols[c]] * mult[c]
        lab[j] = ref[ki, o] if ref[ki, o] >= 0 else o
        if j < m and lab[j] != o:
            near_relabelled = True
    if m0 > 0 and m0 >= own[1] and not near_relabelled:
        # The own-state vote (session 11): the state's own instructions vote alone
        # once there are as many as a plurality needs to err at most 5% at the
        # teacher's measured noise (one for a teacher who never contradicts
        # itself), unless the evidence has refuted one of the k nearest (the
        # teacher is shown wrong near here: the relabelled neighbours vote).
        m = m0
    p, c = knn_vote(lab, idx, row_d, m, par[1], post_c[slot])
    pred_c[slot] = p
    conf_c[slot] = c
    ver[slot] = n
    return p, c, post_c[slot]


@numba.njit(cache=True)
def _model_query(kn, rl, par, obs, key, ds_s, ds_o, ds_n):  # type: ignore[no-untyped-def]
    """Algorithm 1's k-NN prediction: relabelled when ``par[11]`` is set (evidence rule)."""
    if par[11] > 0.0:
        return relabelled_knn(kn, rl, obs, key, ds_s, ds_o, ds_n)
    return knn_cached(kn, obs, key, ds_s, ds_o, ds_n)


@numba.njit(cache=True)
def evidence_settle(evs, obs, key):  # type: ignore[no-untyped-def]
    """Fold the previous option's target now that its successor (``obs``, ``key``) is known.

    ``evs = (ev, pend, pend_r, pobs, tq, par_e)``: ``pend = [key, option,
    waiting]`` and ``pend_r = [reward, discount]`` of the previous option and
    ``pobs`` the state it reached (:func:`evidence_observe` stored them). The
    target bootstraps from the evidence of the state reached (max over its
    tried options). A target that would bootstrap from a state without evidence
    is left out: it would only repeat q_init.
    """
    ev, pend, pend_r, pobs, _, par_e = evs
    if pend[2] == 0:
        return
    pend[2] = 0
    for j in range(obs.shape[0]):
        if pobs[j] != obs[j]:
            return  # not this option's successor (a truncated episode)
    v, found = evidence_value(ev, key)
    if found:
        evidence_fold(ev, pend[0], pend[1], pend_r[0] + pend_r[1] * v, par_e[0])


@numba.njit(cache=True)
def evidence_observe(evs, a, reward, tau, obs, term):  # type: ignore[no-untyped-def]
    """Record the option that ran from the state ``pend[0]`` the last decision stored.

    A terminal option's target is its reward, folded at once; any other waits
    for the next decision, which knows the successor's key.
    """
    ev, pend, pend_r, pobs, _, par_e = evs
    if pend[0] < 0:
        return
    pend[1] = a
    if term:
        evidence_fold(ev, pend[0], a, reward, par_e[0])
        pend[2] = 0
        return
    pend_r[0] = reward
    pend_r[1] = par_e[1] ** tau
    pobs[:] = obs
    pend[2] = 1


@numba.njit(cache=True)
def _observe_alg1(cs, prev, a, src, reward, tau, obs, term, ep, k):  # type: ignore[no-untyped-def]
    if cs[1][3] == 2.0:
        evidence_observe(cs[4], a, reward, tau, obs, term)


@numba.njit(cache=True)
def _ask_alg1(cs, obs, key, row, q, n, mean, var, ds_s, ds_o, ds_n, ep, k):  # type: ignore[no-untyped-def]
    kn, par, _, _, evs, rl = cs
    if par[2] == 0.0:
        return False
    if par[3] == 2.0:
        if par[13] == 0.0:
            evidence_settle(evs, obs, key)
        if par[11] > 0.0:
            relabel_refresh(rl, kn, evs[0], key, evs[4])
        if evidence_best(evs[0], key, evs[4]) >= 0:
            return False
    elif _q_sure(q, n, var, row, par):
        return False
    pred, conf, _ = _model_query(kn, rl, par, obs, key, ds_s, ds_o, ds_n)
    return not (pred >= 0 and conf > par[0])


@numba.njit(cache=True)
def _decide_alg1(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    par, evs = cs[1], cs[4]
    if par[3] != 2.0 or par[13] == 0.0:
        return _choose_alg1(
            cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng
        )
    # bootstrap="followed" (a session 12 candidate): the previous option's target
    # waits for the option chosen here and bootstraps from that option's evidence
    pend = evs[1]
    pk, po, pw = pend[0], pend[1], pend[2]
    pend[2] = 0
    a, src = _choose_alg1(
        cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng
    )
    if pw != 0:
        evidence_settle_followed(evs, obs, key, a, pk, po)
    return a, src


@numba.njit(cache=True)
def evidence_settle_followed(evs, obs, key, a, pk, po):  # type: ignore[no-untyped-def]
    """Fold the previous option's target, bootstrapping from the option ``a`` chosen at ``obs``.

    The target is the reward plus the discounted evidence mean of ``a`` at the
    state reached (the learner's own continuation, not the best of noisy means),
    or the best tried option's there where ``a`` has no target yet; left out
    where the state reached has no evidence (as :func:`evidence_settle`).
    """
    ev, _, pend_r, pobs, _, par_e = evs
    for j in range(obs.shape[0]):
        if pobs[j] != obs[j]:
            return  # not this option's successor (a truncated episode)
    if ev[EV_N, key, a] >= 1.0:
        v, found = ev[EV_MEAN, key, a], True
    else:
        v, found = evidence_value(ev, key)
    if found:
        evidence_fold(ev, pk, po, pend_r[0] + pend_r[1] * v, par_e[0])


@numba.njit(cache=True, inline="always")  # no call of its own in the default's decision
def _choose_alg1(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    kn, par, lag, agr, evs, rl = cs
    tgt = attribute_late(lag, obs, key, ep, k, instr, ds_s, ds_o, ds_n)
    evidence = par[3] == 2.0
    if evidence:
        evidence_settle(evs, obs, key)  # (a no-op where the decide wrapper defers it)
        evs[1][0] = key  # the state the option chosen now starts from (observe reads it)
        if par[11] > 0.0:
            if instr >= 0 and tgt >= 0:
                rl[1][tgt] = 1  # a state with an instruction (D_I grew: the cache is void)
            relabel_refresh(rl, kn, evs[0], key, evs[4])
    if instr >= 0:
        if par[9] > 0.0 and ds_o[ds_n - 1] >= 0:
            self_agreement_k(agr, kn, ds_s[ds_n - 1], instr, ds_s, ds_o, ds_n)
            if rl[10][0] > 0.0:  # the own-state vote's count follows the measured noise
                tab = rl[11]
                p_n = agreement_noise(agr[0], kn[5].shape[1])
                rl[10][1] = float(tab[min(tab.shape[0] - 1, int(p_n * (tab.shape[0] - 1) + 0.5))])
        return instr, INSTRUCTION
    x = explore(q, eps, rng)
    if x >= 0:
        return x, EXPLORATION
    if evidence:
        # conf(Q) from the evidence of realised returns: the option it shows best
        # at 95% (Welch's t); else the model where it is confident, unless the
        # returns measured so far favour another option; else Q's greedy option.
        ev = evs[0]
        g = evidence_best(ev, key, evs[4])
        if g >= 0:
            return g, Q_LEARNER
        pred, conf, _ = _model_query(kn, rl, par, obs, key, ds_s, ds_o, ds_n)
        if pred >= 0 and conf > par[0]:
            if par[10] > 0.0:  # the balanced test of the advice (session 9)
                if par[10] == 2.0:  # ... its tries where they can decide (session 12)
                    b = evidence_test_informative(ev, key, pred, evs[4], par[6])
                elif par[10] == 3.0:  # ... its tries by probability matching (session 12)
                    b = evidence_test_thompson(ev, key, pred, evs[4], rng)
                else:
                    b = evidence_test(ev, key, pred, evs[4])
                if b >= 0 and b != pred:
                    return b, Q_LEARNER
                return pred, MODEL
            b = evidence_lead(ev, key, pred)  # session 8: the higher mean is executed
            if b >= 0:
                return b, Q_LEARNER
            return pred, MODEL
        if par[12] > 0.0:
            # session 11: where every option has a target, the highest evidence mean
            # (no q_init left in it) instead of Q's greedy option, whose optimistic
            # q_init still favours the least-updated option
            b = evidence_argmax_tried(ev, key)
            if b >= 0:
                return b, Q_LEARNER
            if par[12] == 2.0 and pred >= 0:
                # session 12 candidate: where some option has no target yet, the
                # k-NN's (unconfident) option; exploration tries the others
                return pred, MODEL
        return greedy(q, row, rng), Q_LEARNER
    if not _q_sure(q, n, var, row, par):
        pred, conf, post = knn_cached(kn, obs, key, ds_s, ds_o, ds_n)
        # par[8] = 1: follow the model with the probability that it is right (its
        # calibrated posterior), else Q's greedy option; one draw, only here.
        if pred >= 0 and conf > par[0] and (par[8] == 0.0 or rng.random() < post[pred]):
            return pred, MODEL
    return greedy(q, row, rng), Q_LEARNER


@numba.njit(cache=True)
def _decide_knn_only(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    kn, par = cs
    if instr >= 0:
        return instr, INSTRUCTION
    x = explore(q, eps, rng)
    if x >= 0:
        return x, EXPLORATION
    pred, conf, _ = knn_cached(kn, obs, key, ds_s, ds_o, ds_n)
    if pred >= 0:
        return pred, MODEL
    return greedy(q, row, rng), Q_LEARNER


@numba.njit(cache=True)
def q_better_probability(q, n, var, row, a, b, alpha, q_init):  # type: ignore[no-untyped-def]
    """Return the Q-learner's ``P(option a is better than option b)`` in state ``row``.

    A normal approximation: each estimate's squared standard error is its
    running variance plus the square of what remains of the initial value.
    After ``n`` updates at rate ``alpha`` an estimate still holds
    ``r = (1 - alpha)**n`` of ``q_init``, so its bias is about
    ``r / (1 - r) * |Q - q_init|`` (infinite before the first update, which
    makes the probability 1/2: no evidence).
    """
    se2 = 0.0
    for o in (a, b):
        r = (1.0 - alpha) ** n[row, o]
        if r >= 1.0:
            return 0.5
        bias = r / (1.0 - r) * abs(q[row, o] - q_init)
        se2 += var[row, o] + bias * bias
    gap = q[row, a] - q[row, b]
    if se2 <= 0.0:
        return 1.0 if gap > 0 else (0.0 if gap < 0 else 0.5)
    return 0.5 * (1.0 + math.erf(gap / math.sqrt(2.0 * se2)))


@numba.njit(cache=True)
def greedy_margin_probability(q, n, var, row, nmin, alpha, q_init):  # type: ignore[no-untyped-def]
    """Return the scale-free confidence of the Q-learner in its greedy option at ``row``.

    ``P(g beats h)`` for the greedy option ``g`` (lowest index on ties) and the
    runner-up ``h`` (:func:`q_better_probability`: the gap in standard errors,
    each standard error the running variance plus the residue of ``q_init``),
    and 0 while ``g`` or ``h`` has fewer than ``nmin`` updates. A ratio of two
    quantities in the units of the return, so it does not change when every
    reward (and ``q_init``) is multiplied by a constant. Derivation:
    docs/DOMAINS.md, "Scale-free confidence of the Q-learner".
    """
    g = first_argmax(q, row)
    h = -1
    for a in range(q.shape[1]):
        if a != g and (h < 0 or q[row, a] > q[row, h]):
            h = a
    if h < 0:
        return 1.0
    if n[row, g] < nmin or n[row, h] < nmin:
        return 0.0
    return q_better_probability(q, n, var, row, g, h, alpha, q_init)


@numba.njit(cache=True)
def _q_sure(q, n, var, row, par):  # type: ignore[no-untyped-def]
    """Return whether Algorithm 1's Q-learner is confident (``conf(Q) >= QThresh``) at ``row``.

    ``par[3]`` picks the rule: 0 the thesis's ``1 / variance >= QThresh``
    (``par[1]``), 1 the scale-free ``P(greedy beats runner-up) >= par[4]`` with
    the burn-in ``par[5]`` and the learner's ``alpha, q_init`` (``par[6:8]``).
    """
    if par[3] == 0.0:
        return q_confidence(var, n, row, first_argmax(q, row)) >= par[1]
    return greedy_margin_probability(q, n, var, row, par[5], par[6], par[7]) >= par[4]


@numba.njit(cache=True)
def _decide_calib(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    kn, par = cs
    if instr >= 0:
        return instr, INSTRUCTION
    x = explore(q, eps, rng)
    if x >= 0:
        return x, EXPLORATION
    g = greedy(q, row, rng)
    pred, conf, post = knn_cached(kn, obs, key, ds_s, ds_o, ds_n)
    if pred < 0:
        return g, Q_LEARNER
    c = 0
    for a in range(1, post.shape[0]):
        if post[a] > post[c]:
            c = a
    if c == g:
        return g, Q_LEARNER
    # Two independent experts on "c or g is the better option": multiply.
    p = q_better_probability(q, n, var, row, g, c, par[0], par[1])
    if post[c] * (1.0 - p) > post[g] * p:
        return c, MODEL
    return g, Q_LEARNER


@numba.njit(cache=True)
def q_override(q, n, var, row, c, nmin, z):  # type: ignore[no-untyped-def]
    """Return the option that the Q-learner shows to beat option ``c`` in state ``row``, or -1.

    An option ``a`` beats ``c`` when both have had at least ``nmin`` updates and
    ``Q(a) - Q(c) > z * sqrt(var(a) + var(c))`` (running variances). Among
    several, the one of highest Q (lowest index on ties). Options with fewer
    updates never count: with an optimistic ``q_init`` a barely tried option
    looks best for no reason. ``var`` is not read when ``z`` is 0.
    """
    if n[row, c] < nmin:
        return -1
    best = -1
    for a in range(q.shape[1]):
        if a == c or n[row, a] < nmin:
            continue
        margin = 0.0 if z == 0.0 else z * math.sqrt(var[row, a] + var[row, c])
        if q[row, a] - q[row, c] > margin and (best < 0 or q[row, a] > q[row, best]):
            best = a
    return best


@numba.njit(cache=True)
def polyak_step(avg, cnt, pend, q, n, burn_in):  # type: ignore[no-untyped-def]
    """Fold the updated ``Q(pend row, pend option)`` into its tail average.

    ``pend = (key, row, option)`` of the previous decision (-1: none); the loop
    has updated that estimate since. Only values after ``burn_in`` updates are
    averaged, so the optimistic start is left out.
    """
    if pend[0] < 0:
        return
    pk, pr, po = pend[0], pend[1], pend[2]
    if n[pr, po] > burn_in:
        cnt[pk, po] += 1
        avg[pk, po] += (q[pr, po] - avg[pk, po]) / cnt[pk, po]


@numba.njit(cache=True)
def _decide_checked(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    kn, par, avg, cnt, pend = cs
    averaged = par[3] > 0.0
    if averaged:
        polyak_step(avg, cnt, pend, q, n, par[1])
    a, src = -1, Q_LEARNER
    if instr >= 0:
        a, src = instr, INSTRUCTION
    else:
        x = explore(q, eps, rng)
        if x >= 0:
            a, src = x, EXPLORATION
        else:
            pred, conf, _ = knn_cached(kn, obs, key, ds_s, ds_o, ds_n)
            if pred >= 0 and conf > par[0]:
                if averaged:
                    b = q_override(avg, cnt, var, key, pred, 1, 0.0)
                else:
                    b = q_override(q, n, var, row, pred, par[1], par[2])
                a, src = (pred, MODEL) if b < 0 else (b, Q_LEARNER)
            else:
                a = greedy(q, row, rng)
    pend[0], pend[1], pend[2] = key, row, a
    return a, src


class _KNNController(KernelController):
    """Shared set-up of the controllers that keep a k-NN model of ``D_I``."""

    def __init__(
        self,
        k: int = 3,
        categorical: Sequence[str] = (),
        ranges: Mapping[str, float] | None = None,
    ) -> None:
        self.k = k
        self.categorical = tuple(categorical)
        self.ranges = dict(ranges or {})

    def start(self, learner: Any, env: Any) -> None:
        """Build a fresh k-NN model over ``env``'s features (it reads ``D_I``)."""
        self.model_ = KNNInstructionModel(self.k, self.categorical, self.ranges).prepare(env)
        self._par = self._params(learner)

    def _params(self, learner: Any) -> np.ndarray:
        raise NotImplementedError

    def _kernels(self) -> tuple[Any, Any]:
        """Return the controller's compiled ``(ask, decide)`` pair."""
        raise NotImplementedError

    def _kernel_state(self) -> tuple[Any, ...]:
        """Return the state its kernels read: the k-NN model's and the parameters."""
        return (self.model_.kernel_state(), self._par)

    def compiled(self) -> CompiledControl:
        """Return the kernels and state."""
        ask, decide = self._kernels()
        return CompiledControl(ask, decide, observe_noop, self._kernel_state())

    def _check_nonnegative(self, names: Sequence[str]) -> None:
        for name in names:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
            check_param(name, type(self).__name__, v, ok, "a float in the range [0, inf)")


@functools.cache
def _t_table(p: float) -> np.ndarray:
    return t_quantiles(p)


@functools.cache
def _k_table(k_min: int, k_max: int, n_options: int, delta: float) -> np.ndarray:
    return k_for_noise(k_min, k_max, n_options, delta)


@functools.cache
def _own_table(k_max: int, n_options: int, delta: float) -> np.ndarray:
    return own_vote_table(k_max, n_options, delta)


class _OneState:
    """The key of a single state: the relabelling arrays of a controller that does not relabel."""

    size = 1
    columns = np.zeros(1, dtype=np.int64)
    multipliers = np.zeros(1, dtype=np.int64)


class Algorithm1(_KNNController):
    """Thesis Algorithm 1 with a k-NN instruction model (see the module docstring).

    Parameters
    ----------
    k : int
        Neighbours of the k-NN (thesis: 3).
    cthresh : float
        CThresh: the k-NN is trusted above this confidence (thesis: 50).
    qthresh : float
        QThresh of the thesis's rule (``confidence="variance"``): the Q-learner
        is unsure below ``1 / variance = qthresh`` (thesis: 0.5, a variance of 2
        squared time units: it depends on the scale of the values).
    categorical, ranges
        The k-NN metric (:mod:`mlnlite.instruct.knn`).
    ask_for_help : bool
        Request an instruction when both confidences are low.
    confidence : {"evidence", "scale-free", "variance"}
        The Q-learner's confidence. ``"evidence"`` (the default, ours, session
        8): a second estimate of each Q(s, o) from the same targets with steps
        ``max(alpha, 1/n)`` (no q_init left after the first target); the option
        it shows best at ``p_best`` (Welch's t, :func:`evidence_best`) is
        executed; else the k-NN's option where it is confident, unless the
        returns measured so far favour another option (:func:`evidence_lead`);
        else Q's greedy option. ``"scale-free"`` (session 6): Q is confident
        when it is ``p_best`` sure that its greedy option beats the runner-up,
        both estimates past the burn-in (:func:`greedy_margin_probability`).
        ``"variance"``: the thesis's ``1 / variance`` against ``qthresh``.
    advice_test : {"balanced", "greedy"}
        The evidence rule's test of the model's advice where no option is shown
        best. ``"balanced"`` (the default, session 9): the advice is followed
        while no measured option has a higher evidence mean; a leader that beats
        it at ``p_best`` is executed; else the next target goes to the less
        certain of the two (:func:`evidence_test`). ``"greedy"`` (session 8):
        the leader is executed (:func:`evidence_lead`). ``"informative"``
        (a session 12 candidate, measured and not adopted): as ``"balanced"``,
        but an undecided test's target goes to the side whose next target
        shrinks the difference's standard error most, and to neither once both
        steps have reached alpha (:func:`evidence_test_informative`).
    relabel : bool
        The evidence rule only (default True, session 9): an instruction whose
        option the evidence at its own state refutes at ``p_best`` votes in the
        k-NN for the refuting option (:func:`relabelled_knn`).
    fallback : {"evidence", "q"}
        The evidence rule only: what is executed where no option is shown best
        and the k-NN is not confident. ``"evidence"`` (the default, session 11):
        the option of highest evidence mean once every option has a target
        (:func:`evidence_argmax_tried`), else Q's greedy option. ``"q"``
        (sessions 8-10): Q's greedy option, whose optimistic q_init keeps
        favouring the least-updated option long after every option was tried.
        ``"knn"`` (a session 12 candidate, measured and not adopted): as
        ``"evidence"``, but where some option has no target yet the k-NN's
        (unconfident) option, leaving the untried ones to exploration.
    bootstrap : {"best", "followed"}
        The evidence rule only: what an evidence target bootstraps from at the
        state reached. ``"best"`` (the default, session 8): the highest evidence
        mean there. ``"followed"`` (a session 12 candidate, measured and not
        adopted): the mean of the option the learner chooses there (its own
        continuation; the highest mean where that option has no target yet,
        :func:`evidence_settle_followed`).
    own_vote : bool
        The evidence rule with ``relabel`` only (default False; a session 11
        candidate, measured and not adopted): at a state with its own
        instructions, those alone vote once there are enough of them for a
        plurality to err at most ``VOTE_ERROR`` at the teacher's measured noise
        (:func:`own_vote_table`; one for a teacher who never contradicts
        itself), unless one of the k nearest is relabelled (:func:`relabelled_knn`).
    p_best : float
        The threshold of the evidence and scale-free rules, a probability
        (default 0.95: one-sided 95%).
    residue : float
        The scale-free rule's burn-in: an estimate counts once at most this share
        of it is still the initial value, ``(1 - alpha)**n <= residue``, i.e.
        ``n >= log(residue) / log(1 - alpha)`` updates (29 at alpha 0.1).
    """

    name = "algorithm-1"
    CONFIDENCES = ("scale-free", "variance", "evidence")
    RULE_CODES = {"variance": 0, "scale-free": 1, "evidence": 2}  # par[3] of the kernels
    TRUSTS = ("certain", "posterior")
    NEIGHBOURS = ("fixed", "agreement")
    ADVICE_TESTS = ("greedy", "balanced", "informative", "thompson")
    ADVICE_CODES = {"greedy": 0, "balanced": 1, "informative": 2, "thompson": 3}  # par[10]
    FALLBACKS = ("q", "evidence", "knn")
    FALLBACK_CODES = {"q": 0, "evidence": 1, "knn": 2}  # par[12]
    BOOTSTRAPS = ("best", "followed")  # par[13]
    K_MAX = 15  # the most neighbours the "agreement" rule votes over
    VOTE_ERROR = 0.05  # ... chosen so that a vote errs at most this often

    def __init__(
        self,
        k: int = 3,
        cthresh: float = 50.0,
        qthresh: float = 0.5,
        categorical: Sequence[str] = (),
        ranges: Mapping[str, float] | None = None,
        ask_for_help: bool = False,
        confidence: str = "evidence",
        p_best: float = 0.95,
        residue: float = 0.05,
        model_trust: str = "certain",
        instruction_lag: int = 0,
        neighbours: str = "agreement",
        advice_test: str = "balanced",
        relabel: bool = True,
        own_vote: bool = False,
        fallback: str = "evidence",
        bootstrap: str = "best",
    ) -> None:
        super().__init__(k, categorical, ranges)
        self.bootstrap = bootstrap
        self.advice_test = advice_test
        self.relabel = relabel
        self.own_vote = own_vote
        self.fallback = fallback
        self.cthresh = cthresh
        self.qthresh = qthresh
        self.ask_for_help = ask_for_help
        self.confidence = confidence
        self.p_best = p_best
        self.residue = residue
        self.model_trust = model_trust
        self.instruction_lag = instruction_lag
        self.neighbours = neighbours

    def burn_in(self, alpha: float) -> int:
        """Return the updates an estimate needs before the scale-free rule reads it."""
        if alpha >= 1.0:
            return 1
        return max(1, math.ceil(math.log(self.residue) / math.log(1.0 - alpha) - 1e-9))

    def _params(self, learner: Any) -> np.ndarray:
        o = type(self).__name__
        self._check_nonnegative(("cthresh", "qthresh"))
        check_param(
            "confidence", o, self.confidence, self.confidence in self.CONFIDENCES,
            " or ".join(repr(c) for c in self.CONFIDENCES),
        )  # fmt: skip
        check_param(
            "model_trust", o, self.model_trust, self.model_trust in self.TRUSTS,
            " or ".join(repr(c) for c in self.TRUSTS),
        )  # fmt: skip
        check_param(
            "advice_test", o, self.advice_test, self.advice_test in self.ADVICE_TESTS,
            " or ".join(repr(c) for c in self.ADVICE_TESTS),
        )  # fmt: skip
        check_param("relabel", o, self.relabel, isinstance(self.relabel, bool), "True or False")
        check_param(
            "own_vote", o, self.own_vote,
            isinstance(self.own_vote, bool)
            and (not self.own_vote or (self.confidence == "evidence" and self.relabel)),
            "True or False (True only with confidence='evidence' and relabel=True)",
        )  # fmt: skip
        check_param(
            "fallback", o, self.fallback, self.fallback in self.FALLBACKS,
            " or ".join(repr(c) for c in self.FALLBACKS),
        )  # fmt: skip
        check_param(
            "bootstrap", o, self.bootstrap, self.bootstrap in self.BOOTSTRAPS,
            " or ".join(repr(c) for c in self.BOOTSTRAPS),
        )  # fmt: skip
        for name in ("p_best", "residue"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 < v < 1.0
            check_param(name, o, v, ok, "a float in the range (0, 1)")
        alpha = float(learner.alpha)
        return np.array(
            [float(self.cthresh), float(self.qthresh), float(self.ask_for_help),
             float(self.RULE_CODES[self.confidence]), float(self.p_best),
             float(self.burn_in(alpha)), alpha, float(learner.q_init),
             float(self.model_trust == "posterior"), float(self.neighbours == "agreement"),
             float(self.ADVICE_CODES[self.advice_test]), float(bool(self.relabel)),
             float(self.FALLBACK_CODES[self.fallback]),
             float(self.bootstrap == "followed")]
        )  # fmt: skip

    def start(self, learner: Any, env: Any) -> None:
        """Build the k-NN model and the memory of recent states for late instructions."""
        o = type(self).__name__
        check_param(
            "neighbours", o, self.neighbours, self.neighbours in self.NEIGHBOURS,
            " or ".join(repr(c) for c in self.NEIGHBOURS),
        )  # fmt: skip
        adaptive = self.neighbours == "agreement"
        k = self.k
        if adaptive:  # room for K_MAX neighbours; the kernel sets k from the teacher's agreement
            self.k = max(int(k), self.K_MAX)
        try:
            super().start(learner, env)
        finally:
            self.k = k
        n_opt = int(env.unwrapped.action_space.n)
        if adaptive:
            self.model_.kernel_state()[2][0] = float(k)
            table = _k_table(int(k), self.K_MAX, n_opt, self.VOTE_ERROR)
        else:
            table = np.full(1, int(k), dtype=np.int64)
        self._agr = (np.zeros(2, dtype=np.int64), table)
        self._lag = late_attribution(self.instruction_lag, o, env)
        self._evs = self._evidence_state(learner, env)
        self._rl = self._relabel_state(env)
        if self.own_vote:
            own_tab = _own_table(self.K_MAX, n_opt, self.VOTE_ERROR)
            self._rl = (*self._rl[:10], np.array([1.0, float(own_tab[0])]), own_tab)

    def _relabel_state(self, env: Any) -> tuple[np.ndarray, ...]:
        """Return :func:`relabel_arrays` for ``env`` (one state unless the rule relabels)."""
        n_a = int(env.unwrapped.action_space.n)
        kn = self.model_.kernel_state()
        if self.confidence == "evidence" and self.relabel:
            return relabel_arrays(env.unwrapped.feature_space.projection(), n_a, kn)
        return relabel_arrays(_OneState(), n_a, kn)

    def _evidence_state(self, learner: Any, env: Any) -> tuple[np.ndarray, ...]:
        """Return the evidence table and its bookkeeping (one row unless the rule is "evidence")."""
        base = env.unwrapped
        n_a = int(base.action_space.n)
        shape = getattr(base.observation_space, "shape", None)
        n_obs = int(shape[0]) if shape else 1
        size = 1
        if self.confidence == "evidence":
            space = getattr(base, "feature_space", None)
            if space is None:
                raise MLNValueError(
                    "Algorithm1(confidence='evidence') needs a domain env with named "
                    "features (domains/): its evidence table is indexed by the full state."
                )
            size = int(space.projection().size)
        return (
            np.zeros((4, size, n_a)),
            np.array([-1, -1, 0], dtype=np.int64),
            np.zeros(2),
            np.zeros(n_obs, dtype=np.int64),
            _t_table(float(self.p_best)),
            np.array([float(learner.alpha), float(getattr(learner, "gamma_", 1.0))]),
        )

    def _kernel_state(self) -> tuple[Any, ...]:
        return (*super()._kernel_state(), self._lag, self._agr, self._evs, self._rl)

    def _kernels(self) -> tuple[Any, Any]:
        return _ask_alg1, _decide_alg1

    def compiled(self) -> CompiledControl:
        """Return the kernels and state (an ``observe`` that feeds the evidence table)."""
        ask, decide = self._kernels()
        return CompiledControl(ask, decide, _observe_alg1, self._kernel_state())


class KNNOnly(_KNNController):
    """Options from the k-NN model alone wherever it has instructions; epsilon-greedy Q before."""

    name = "knn-only"

    def _params(self, learner: Any) -> np.ndarray:
        return np.zeros(1)

    def _kernels(self) -> tuple[Any, Any]:
        return _ask_never, _decide_knn_only


class CalibratedArbitration(_KNNController):
    """Algorithm 1 with probabilities instead of its two hand-tuned thresholds (beyond the thesis).

    After exploration (as in :class:`Algorithm1`), when the k-NN's most
    probable option ``c`` (calibrated posterior, :mod:`mlnlite.instruct.knn`)
    differs from Q's greedy option ``g``, the two are weighed as independent
    experts: ``c`` is executed iff ``post[c] (1 - p) > post[g] p`` with ``p`` the
    Q-learner's probability that ``g`` is better than ``c``
    (:func:`q_better_probability`: a standard error from the running variance
    and the visit count). Nothing is tuned: the k-NN bandwidth is one step of
    the metric, the standard error follows from the learner's own alpha and
    initial value.
    """

    name = "calibrated"

    def _params(self, learner: Any) -> np.ndarray:
        return np.array([float(learner.alpha), float(learner.q_init)])

    def _kernels(self) -> tuple[Any, Any]:
        return _ask_never, _decide_calib


class ModelCheckedByQ(_KNNController):
    """The k-NN model rules where it is confident until Q shows it wrong (beyond the thesis).

    After the instruction and exploration branches of :class:`Algorithm1`:
    where ``conf(kNN) > CThresh`` the model's option ``c`` is executed unless
    another option beats it in the Q-learner's evidence (:func:`q_override`),
    and then that option is executed (source ``Q_LEARNER``). Elsewhere Q's
    greedy option, as in Algorithm 1.

    The evidence is either Q itself (both options updated at least ``nmin``
    times, better by ``z`` standard deviations of the running variances) or,
    with ``averaged=True``, the tail average of each estimate over its updates
    after the first ``nmin`` (Polyak-Ruppert averaging, :func:`polyak_step`):
    with alpha = 0.1 the estimate itself jitters by a few units around its
    target, more than many gaps between options, while the average settles;
    the burn-in leaves out the optimistic start (``q_init = 0``).

    So the model loses control of a state exactly where the returns of its
    advice, as the Q-learner measures them, are worse than another option's,
    and the Q-learner's confidence counts updates instead of trusting a small
    variance after two updates. Measured in ``bench/RESULTS.md``
    (``transporter-checked``).

    Parameters
    ----------
    k, cthresh, categorical, ranges
        As :class:`Algorithm1`.
    nmin : int
        Updates an estimate needs before it can overrule the model (the burn-in
        of the averages when ``averaged``).
    z : float
        Margin in standard deviations (0: any higher estimate); not used when
        ``averaged``.
    averaged : bool
        Compare tail averages of Q instead of Q.
    """

    name = "model-checked"

    def __init__(
        self,
        k: int = 3,
        cthresh: float = 50.0,
        nmin: int = 10,
        z: float = 0.0,
        averaged: bool = False,
        categorical: Sequence[str] = (),
        ranges: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(k, categorical, ranges)
        self.cthresh = cthresh
        self.nmin = nmin
        self.z = z
        self.averaged = averaged

    def start(self, learner: Any, env: Any) -> None:
        """Build the k-NN model and empty tail averages of Q."""
        super().start(learner, env)
        base = env.unwrapped
        size = base.feature_space.projection().size
        n_a = int(base.action_space.n)
        self.avg_ = np.zeros((size, n_a))
        self.cnt_ = np.zeros((size, n_a), dtype=np.int64)
        self.pend_ = np.full(3, -1, dtype=np.int64)

    def _params(self, learner: Any) -> np.ndarray:
        self._check_nonnegative(("cthresh", "z"))
        ok = isinstance(self.nmin, (int, np.integer)) and not isinstance(self.nmin, bool)
        ok = ok and self.nmin >= 1
        check_param("nmin", "ModelCheckedByQ", self.nmin, ok, "an int in the range [1, inf)")
        return np.array(
            [float(self.cthresh), float(self.nmin), float(self.z), float(bool(self.averaged))]
        )

    def _kernels(self) -> tuple[Any, Any]:
        return _ask_never, _decide_checked

    def _kernel_state(self) -> tuple[Any, ...]:
        return (*super()._kernel_state(), self.avg_, self.cnt_, self.pend_)


@numba.njit(cache=True)
def _ask_never(cs, obs, key, row, q, n, mean, var, ds_s, ds_o, ds_n, ep, k):  # type: ignore[no-untyped-def]
    return False


__all__ = [
    "Algorithm1",
    "CalibratedArbitration",
    "KNNOnly",
    "ModelCheckedByQ",
    "attribute_late",
    "evidence_best",
    "evidence_fold",
    "evidence_beats",
    "evidence_lead",
    "evidence_refutes",
    "evidence_se2",
    "evidence_se2_gain",
    "evidence_test",
    "evidence_test_informative",
    "first_argmax",
    "greedy_margin_probability",
    "late_attribution",
    "polyak_step",
    "q_better_probability",
    "q_override",
    "relabel_arrays",
    "relabel_refresh",
    "relabelled_knn",
]
