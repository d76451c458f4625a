"""Algorithm 1's evidence of realised returns (session 8): visit-count steps, Welch's t test.

The evidence table's mean and standard error against their closed forms (an
explicit weighting of the targets), the "shown best" test against scipy's Welch
t test, its invariance to the reward scale, the branches it adds to Algorithm 1,
and one run whose compiled and Python loops agree and whose evidence counts
never exceed the Q-learner's updates.
"""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from domains.solvers import transporter_value_iteration
from domains.transporter import TransporterEnv
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.arbitration import (
    EV_MEAN,
    EV_N,
    EV_SS,
    EV_W2,
    Algorithm1,
    evidence_best,
    evidence_fold,
    t_quantiles,
    welch_df_index,
)
from mlnlite.instruct.control import EXPLORATION, MODEL, Q_LEARNER
from mlnlite.instruct.instructors import OptimalInstructor

ENV = TransporterEnv()
CAT = ("shape", "in_arm")
TQ = t_quantiles(0.95)
# session 8's rule
S8 = {"confidence": "evidence", "advice_test": "greedy", "relabel": False, "fallback": "q"}
TARGETS = st.lists(st.floats(-80, 0, allow_nan=False), min_size=1, max_size=40)


def _fold_all(xs, alpha, n_options=1, option=0, ev=None):
    ev = np.zeros((4, 1, n_options)) if ev is None else ev
    for x in xs:
        evidence_fold(ev, 0, option, float(x), alpha)
    return ev


def _weights(n, alpha):
    """The weight of each of n targets under steps max(alpha, 1/i), written out."""
    steps = [max(alpha, 1.0 / i) for i in range(1, n + 1)]
    return np.array([steps[i] * math.prod(1 - s for s in steps[i + 1 :]) for i in range(n)])


@settings(max_examples=200, deadline=None)
@given(xs=TARGETS, alpha=st.sampled_from([0.1, 0.25, 0.5]))
def test_evidence_mean_and_standard_error_match_the_explicit_weighting(xs, alpha):
    ev = _fold_all(xs, alpha)
    w = _weights(len(xs), alpha)
    x = np.array(xs)
    assert w.sum() == pytest.approx(1.0)
    mean = float(w @ x)
    assert ev[EV_N, 0, 0] == len(xs)
    assert ev[EV_MEAN, 0, 0] == pytest.approx(mean, abs=1e-9)
    assert ev[EV_SS, 0, 0] == pytest.approx(float(w @ (x - mean) ** 2), abs=1e-7)
    assert ev[EV_W2, 0, 0] == pytest.approx(float(w @ w))
    if 2 <= len(xs) <= round(1 / alpha):  # steps 1/n: the sample mean and its standard error
        assert ev[EV_MEAN, 0, 0] == pytest.approx(x.mean(), abs=1e-9)
        se2 = ev[EV_SS, 0, 0] * ev[EV_W2, 0, 0] / (1 - ev[EV_W2, 0, 0])
        assert se2 == pytest.approx(x.var(ddof=1) / len(xs), abs=1e-7)


def _exact_welch_df(a, b):
    """Welch-Satterthwaite degrees of freedom in exact rationals (the samples are integers).

    Floats can put an integer df a hair below itself and flip its floor; the
    oracle must not share that error with the code under test.
    """
    def var_n(x):
        xs = [Fraction(int(v)) for v in x]
        m = sum(xs) / len(xs)
        return sum((v - m) ** 2 for v in xs) / (len(xs) - 1) / len(xs)

    va, vb = var_n(a), var_n(b)
    return (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))


def test_welch_df_index_keeps_a_float_integer_whole():
    # 2 evaluated in floats as 1.9999999999999996 is 2 degrees of freedom, not 1
    assert welch_df_index(1.9999999999999996, 30) == 2
    assert welch_df_index(2.0, 30) == 2
    assert welch_df_index(2.5, 30) == 2
    assert welch_df_index(0.3, 30) == 1
    assert welch_df_index(99.0, 30) == 30


def _welch_oracle(samples):
    """The option shown best at one-sided 95%, from scipy's Welch test (df rounded down)."""
    if min(len(s) for s in samples) < 3:
        return -1
    means = [np.mean(s) for s in samples]
    g = int(np.argmax(means))
    for b, s in enumerate(samples):
        if b == g:
            continue
        vg, vb = np.var(samples[g], ddof=1) / len(samples[g]), np.var(s, ddof=1) / len(s)
        if vg + vb == 0:
            if means[g] <= means[b]:
                return -1
            continue
        r = stats.ttest_ind(samples[g], s, equal_var=False)
        df = _exact_welch_df(samples[g], s)
        if r.statistic < stats.t.ppf(0.95, max(1, math.floor(df))):
            return -1
    return g


SAMPLE = st.lists(st.integers(-60, -20), min_size=2, max_size=10)


@settings(max_examples=300, deadline=None)
@given(samples=st.lists(SAMPLE, min_size=3, max_size=3), scale=st.sampled_from([1 / 16, 4.0]))
def test_shown_best_is_welchs_test_and_ignores_the_scale(samples, scale):
    # at most 10 targets each: steps 1/n, so the evidence is the sample mean exactly
    ev = np.zeros((4, 1, 3))
    for a, s in enumerate(samples):
        _fold_all(s, 0.1, option=a, ev=ev)
    got = evidence_best(ev, 0, TQ)
    means = [np.mean(s) for s in samples]
    if len(set(means)) == 3:  # a tie for the best is resolved by index; scipy has no view
        assert got == _welch_oracle([np.array(s, float) for s in samples])
    # every reward times a power of two (exact in floating point): the same decision
    ev2 = np.zeros((4, 1, 3))
    for a, s in enumerate(samples):
        _fold_all([x * scale for x in s], 0.1, option=a, ev=ev2)
    assert evidence_best(ev2, 0, TQ) == got


def _decide_with_evidence(ctl, instructions, targets, obs, eps=0.0, seed=0):
    learner = SMDPQLearner()
    ctl.start(learner, ENV)
    c = ctl.compiled()
    ev = c.state[4][0]
    key = ENV.projection().key(np.array(obs))
    for a, xs in enumerate(targets):
        for x in xs:
            evidence_fold(ev, key, a, float(x), 0.1)
    q = np.zeros((1, 3))
    n = np.zeros((1, 3), dtype=np.int64)
    ds_s = np.array([s for s, _ in instructions], dtype=np.int64).reshape(-1, 4)
    ds_o = np.array([a for _, a in instructions], dtype=np.int64)
    o = np.array(obs, dtype=np.int64)
    a, src = c.decide(c.state, o, key, 0, q, n, q.copy(), q.copy(), -1, ds_s, ds_o, len(ds_o),
                      0, 0, eps, np.random.default_rng(seed))  # fmt: skip
    return int(a), int(src)


S = (1, 7, 3, 0)
NEAR = [((1, 7, 3, 0), 2)]  # the model says option 2 here, with confidence inf


def test_evidence_branches_of_algorithm1():
    ctl = lambda: Algorithm1(categorical=CAT, **S8)  # noqa: E731
    shown = [[-40, -41, -40, -42], [-20, -21, -19], [-40, -39, -41]]  # option 1 clearly best
    assert _decide_with_evidence(ctl(), NEAR, shown, S) == (1, Q_LEARNER)
    # not shown, and the model's option 2 measures best: the model
    agrees = [[-40, -20, -60], [-30, -50, -35], [-30, -29, -31]]
    assert _decide_with_evidence(ctl(), NEAR, agrees, S) == (2, MODEL)
    # not shown, but option 1's returns so far beat the model's option: option 1
    contradicts = [[-40, -20, -60], [-25], [-30, -29, -31]]
    assert _decide_with_evidence(ctl(), NEAR, contradicts, S) == (1, Q_LEARNER)
    # an option without a target contradicts nothing; the model without one is not tested
    assert _decide_with_evidence(ctl(), NEAR, [[], [], [-30, -31]], S) == (2, MODEL)
    assert _decide_with_evidence(ctl(), NEAR, [[-5], [], []], S) == (2, MODEL)
    # without a confident model: Q's greedy option (all zero here, so a draw)
    far = [((1, 12, 3, 0), 2)]
    assert _decide_with_evidence(ctl(), far, agrees, S)[1] == Q_LEARNER
    # exploration comes first, as in the other rules
    picks = {_decide_with_evidence(ctl(), NEAR, shown, S, eps=1.0, seed=s) for s in range(20)}
    assert {src for _, src in picks} == {EXPLORATION}


def test_evidence_run_same_in_both_loops_and_counts_only_realised_targets():
    sol = transporter_value_iteration()
    results = []
    for compiled in (True, False):
        ins = OptimalInstructor(sol.best_option, zeta=0.3, cutoff=60, n_options=3)
        ctl = Algorithm1(categorical=CAT, **S8)
        L = SMDPQLearner(seed=3).fit(ENV, 120, controller=ctl, instructor=ins, compiled=compiled)
        results.append((L, ctl))
    (La, ca), (Lb, cb) = results
    np.testing.assert_array_equal(La.history_["return"], Lb.history_["return"])
    np.testing.assert_array_equal(ca._evs[0], cb._evs[0])
    ev = ca._evs[0]
    proj = ENV.projection()
    assert ev[EV_N].sum() > 0
    for key, row in La._index.items():
        # a target is left out when the state reached has no evidence: never more than Q's updates
        assert np.all(ev[EV_N, key] <= La.counts_[row])
    assert proj.size == ev.shape[1]
