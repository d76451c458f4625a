"""Confidence of a model's action distribution: thesis eq. 4.1 and a calibrated variant.

Eq. 4.1: ``conf = max_a P(s, a) - max_{b != a*} P(s, b)``, the margin between the
best and the second-best action probability.

What is a Q-learner's action distribution? The thesis arbitrates with an
epsilon-greedy Q-learner, whose distribution is ``1 - eps + eps/|A|`` on the
greedy option (spread over ties) and ``eps/|A|`` elsewhere: eq. 4.1 is then the
constant ``1 - eps`` wherever one option is strictly best, and 0 where options
tie (every state never met, and with ``Q0 = 0`` every state where some option is
still untried and the tried ones lost value). That is ``"egreedy"`` (the
thesis). ``"softmax"`` is the Boltzmann distribution ``exp(Q / T) / Z`` (ours, T
= 5 by default, a tenth of the +-50 drop rewards): its margin grows with the gap
between the two best values. ``"calibrated"`` (beyond the thesis) replaces the
margin by the probability that the recommended option is the best one:

* an MLN model's normalised marginal of its top option (the probability the
  instructor would have given it);
* for a Q-learner, ``P(Q(s, a*) > Q(s, b) for every b)`` under independent normal
  beliefs with mean ``Q(s, .)`` and standard error ``sqrt(var) + scale /
  sqrt(1 + n)`` (the running variance of the estimate and its visit count), by
  the product of the pairwise normal probabilities;
* each instruction model's value is multiplied by its reliability for the
  option it recommends, the posterior mean ``(good + 1) / (good + bad + 2)``
  pooled over states. Bad evidence: an option the model chose was punished (a
  reward below the plain action reward: a wrong drop), or the model's top option
  differed from the Q-learner's greedy one where the Q-learner was confident
  (``P(best)`` above 0.95); good evidence: it agreed there. So the learner takes
  the rewards earned by following a model into account (thesis 5.1), and a
  wrong model loses control of the options it gets wrong.
"""

from __future__ import annotations

import math

import numba
import numpy as np

CONFIDENCES = ("egreedy", "softmax", "calibrated")
CONF_CODE = {name: i for i, name in enumerate(CONFIDENCES)}


def margin_confidence(p: np.ndarray) -> float:
    """Return eq. 4.1 for one action distribution: best minus second-best probability."""
    q = np.sort(np.asarray(p, dtype=np.float64).ravel())
    if q.size == 0:
        return 0.0
    return float(q[-1] - (q[-2] if q.size > 1 else 0.0))


@numba.njit(cache=True)
def margin(p: np.ndarray) -> float:
    """Eq. 4.1 (compiled): best minus second-best entry."""
    best = -1.0
    second = -1.0
    for v in p:
        if v > best:
            second = best
            best = v
        elif v > second:
            second = v
    if second < 0.0:
        second = 0.0
    return best - second


# Two probabilities closer than this are one value to ``margin_distinct``.
TIE_TOLERANCE = 1e-9


@numba.njit(cache=True)
def margin_distinct(p: np.ndarray) -> float:
    """Eq. 4.1 over distinct values: the best entry minus the best one below it.

    An MLN whose formulas never name a constant gives two options equal
    marginals exactly when nothing in the state tells them apart (two objects
    with the same features: either is the instructor's choice up to a
    renaming), so the options tied at the top are one recommendation, not a
    doubt between two (ours; eq. 4.1 reads such a tie as confidence 0). Values
    within :data:`TIE_TOLERANCE` of the best are tied with it; 0 when every
    entry is tied.
    """
    best = -1.0
    for v in p:
        best = max(best, v)
    below = -1.0
    for v in p:
        if v < best - TIE_TOLERANCE:
            below = max(below, v)
    if below < 0.0:
        return 0.0
    return best - below


@numba.njit(cache=True)
def egreedy_dist(q: np.ndarray, eps: float, out: np.ndarray) -> None:
    """Fill ``out`` with the epsilon-greedy distribution of ``q`` (greedy mass split over ties)."""
    n = q.shape[0]
    best = q[0]
    for a in range(1, n):
        best = max(best, q[a])
    ties = 0
    for a in range(n):
        if q[a] == best:
            ties += 1
    for a in range(n):
        out[a] = eps / n + ((1.0 - eps) / ties if q[a] == best else 0.0)


@numba.njit(cache=True)
def softmax_dist(q: np.ndarray, temp: float, out: np.ndarray) -> None:
    """Fill ``out`` with the Boltzmann distribution ``exp(q / temp) / Z``."""
    m = q[0]
    for v in q:
        m = max(m, v)
    z = 0.0
    for a in range(q.shape[0]):
        out[a] = math.exp((q[a] - m) / temp)
        z += out[a]
    for a in range(q.shape[0]):
        out[a] /= z


@numba.njit(cache=True)
def p_best(mean: np.ndarray, var: np.ndarray, n: np.ndarray, scale: float, out: np.ndarray) -> None:
    """Probability that each option is the best one, under independent normal beliefs.

    The standard error of option ``a`` is ``sqrt(var[a]) + scale / sqrt(1 + n[a])``
    (``var`` of a never-updated option is taken as 0: its count already makes it
    uncertain). ``P(a best)`` is approximated by the product over ``b != a`` of
    ``Phi((mean[a] - mean[b]) / sqrt(se_a^2 + se_b^2))``, then normalised.
    """
    k = mean.shape[0]
    se = np.empty(k)
    for a in range(k):
        v = var[a] if np.isfinite(var[a]) else 0.0
        se[a] = math.sqrt(max(v, 0.0)) + scale / math.sqrt(1.0 + n[a])
    z = 0.0
    for a in range(k):
        p = 1.0
        for b in range(k):
            if b != a:
                s = math.sqrt(se[a] ** 2 + se[b] ** 2)
                p *= 0.5 * (1.0 + math.erf((mean[a] - mean[b]) / (s * math.sqrt(2.0))))
        out[a] = p
        z += p
    if z <= 0.0:
        for a in range(k):
            out[a] = 1.0 / k
    else:
        for a in range(k):
            out[a] /= z
