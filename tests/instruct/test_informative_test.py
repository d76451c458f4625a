"""Session 12's candidates for Algorithm 1's evidence rule (issue 24 item 2a).

The expected shrinkage of a mean's squared standard error by one more target
against the explicit weighting, the informative test of the advice against its
definition written out (and its invariance to the reward scale), the k-NN
fallback's branch, and runs whose compiled and Python loops agree.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from domains.solvers import transporter_value_iteration
from domains.transporter import TransporterEnv
from mlnlite.errors import MLNValueError
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.arbitration import (
    EV_N,
    Algorithm1,
    evidence_fold,
    evidence_refutes,
    evidence_se2,
    evidence_se2_gain,
    evidence_test,
    evidence_test_informative,
    evidence_test_thompson,
    relabel_refresh,
    t_quantiles,
)
from mlnlite.instruct.control import MODEL, Q_LEARNER
from mlnlite.instruct.instructors import OptimalInstructor

ENV = TransporterEnv()
CAT = ("shape", "in_arm")
TQ = t_quantiles(0.95)
S = (1, 7, 3, 0)


def _welch_beats(b, c):
    """Does sample b beat sample c by scipy's one-sided Welch test at 95% (df rounded down)?"""
    if min(len(b), len(c)) < 3 or np.mean(b) <= np.mean(c):
        return False
    vb, vc = np.var(b, ddof=1) / len(b), np.var(c, ddof=1) / len(c)
    if vb + vc == 0:
        return True
    r = stats.ttest_ind(b, c, equal_var=False)
    df = (vb + vc) ** 2 / (vb**2 / (len(b) - 1) + vc**2 / (len(c) - 1))
    return bool(r.statistic >= stats.t.ppf(0.95, max(1, int(df))))


def _decide(ctl, instructions, targets, obs=S, eps=0.0):
    """One decision of ``ctl``'s compiled kernel on a hand-made evidence table."""
    learner = SMDPQLearner()
    ctl.start(learner, ENV)
    c = ctl.compiled()
    ev = c.state[4][0]
    proj = ENV.projection()
    for (s, a), xs in targets.items():
        for x in xs:
            evidence_fold(ev, proj.key(np.array(s)), a, float(x), 0.1)
    q = np.zeros((1, 3))
    n = np.zeros((1, 3), dtype=np.int64)
    ds_s = np.array([s for s, _ in instructions], dtype=np.int64).reshape(-1, 4)
    ds_o = np.array([a for _, a in instructions], dtype=np.int64)
    o = np.array(obs, dtype=np.int64)
    for s in ds_s:  # the instructions are filed (the loop does it as they arrive)
        c.state[5][1][proj.key(s)] = 1
    for s in ds_s:
        relabel_refresh(c.state[5], c.state[0], ev, proj.key(s), c.state[4][4])
    a, src = c.decide(c.state, o, proj.key(o), 0, q, n, q.copy(), q.copy(), -1, ds_s, ds_o,
                      len(ds_o), 0, 0, eps, np.random.default_rng(0))  # fmt: skip
    return int(a), int(src)


def _table(samples, scale=1.0, alpha=0.1):
    ev = np.zeros((4, 1, len(samples)))
    for a, xs in enumerate(samples):
        for x in xs:
            evidence_fold(ev, 0, a, float(x) * scale, alpha)
    return ev


def _weights(n, alpha):
    steps = [max(alpha, 1.0 / i) for i in range(1, n + 1)]
    return np.array([steps[i] * math.prod(1 - s for s in steps[i + 1 :]) for i in range(n)])


@settings(max_examples=200, deadline=None)
@given(
    xs=st.lists(st.floats(-80, 0, allow_nan=False), min_size=2, max_size=40),
    alpha=st.sampled_from([0.1, 0.25]),
)
def test_se2_gain_is_the_targets_variance_times_the_drop_in_squared_weights(xs, alpha):
    ev = _table([xs], alpha=alpha)
    n = len(xs)
    w, w1 = _weights(n, alpha), _weights(n + 1, alpha)
    x = np.array(xs)
    ss = float(w @ (x - w @ x) ** 2)
    s2 = ss / (1 - w @ w)  # the targets' variance the standard error is built from
    assert evidence_se2(ev, 0, 0) == pytest.approx(s2 * (w @ w), abs=1e-7)
    gain = evidence_se2_gain(ev, 0, 0, alpha)
    assert gain == pytest.approx(s2 * (w @ w - w1 @ w1), abs=1e-7)
    if n + 1 <= round(1 / alpha):  # steps 1/n: s^2/n - s^2/(n+1)
        assert gain == pytest.approx(x.var(ddof=1) / (n * (n + 1)), abs=1e-7)
    assert gain >= -1e-12
    assert evidence_se2_gain(_table([xs[:1]]), 0, 0, alpha) == np.inf


def _informative_oracle(samples, c, alpha=0.1):
    """The informative test written out (steps 1/n: at most 1/alpha targets per option)."""
    if not samples[c]:
        return -1
    means = {a: np.mean(s) for a, s in enumerate(samples) if s}
    lead = [a for a in means if a != c and means[a] > means[c]]
    if not lead:
        return -1
    b = max(lead, key=lambda a: (means[a], -a))
    if _welch_beats(np.array(samples[b], float), np.array(samples[c], float)):
        return b

    def gain(s):
        n = len(s)
        return np.inf if n < 2 else np.var(s, ddof=1) / (n * (n + 1))

    def open_(s):  # the next target's step is still 1/(n+1) > alpha (or = alpha)
        return len(s) + 1 <= 1 / alpha + 1e-9

    ob, oc = open_(samples[b]), open_(samples[c])
    if not ob and not oc:
        return -1
    if not oc:
        return b
    if not ob:
        return c
    return b if gain(samples[b]) >= gain(samples[c]) else c


@settings(max_examples=300, deadline=None)
@given(
    samples=st.lists(st.lists(st.integers(-60, -20), max_size=10), min_size=3, max_size=3),
    c=st.integers(0, 2),
    scale=st.sampled_from([1 / 16, 4.0]),
)
def test_informative_test_follows_its_definition_and_ignores_the_scale(samples, c, scale):
    ev = _table(samples)
    got = evidence_test_informative(ev, 0, c, TQ, 0.1)
    means = [np.mean(s) for s in samples if s]
    if len(set(means)) == len(means):  # ties between leaders are resolved by index
        assert got == _informative_oracle(samples, c)
    assert evidence_test_informative(_table(samples, scale), 0, c, TQ, 0.1) == got
    # it differs from the balanced test only in where an undecided test's target goes
    if evidence_test(ev, 0, c, TQ) == -1:  # no leader over the advice
        assert got == -1
    r = evidence_refutes(ev, 0, c, TQ)
    if r >= 0:  # refuted: both execute the refuting option
        assert got == r


def test_informative_test_stops_where_more_tries_cannot_decide():
    noisy = [-20, -50, -25, -45, -30, -40, -22, -48, -28, -42, -35, -35]  # 12 targets, mean ~-35
    exact = [-37.0] * 5
    # the leader (option 1, noisy) has reached the constant step and the advice (0) is
    # exact: the balanced test keeps measuring the leader, the informative one follows
    ev = _table([exact * 3, noisy, []])
    assert ev[EV_N, 0, 1] == 12 and ev[EV_N, 0, 0] == 15
    assert evidence_test(ev, 0, 0, TQ) == 1
    assert evidence_test_informative(ev, 0, 0, TQ, 0.1) == -1
    # ... and where only the advice's next target can still shrink its error, the advice
    assert evidence_test_informative(_table([exact, noisy, []]), 0, 0, TQ, 0.1) == 0
    # a leader with few targets is still measured
    assert evidence_test_informative(_table([exact, [-20, -30], []]), 0, 0, TQ, 0.1) == 1
    assert evidence_test_informative(_table([exact, [-25], []]), 0, 0, TQ, 0.1) == 1
    # the advice with few targets against a leader at the constant step: the advice
    assert evidence_test_informative(_table([[-37, -36], noisy, []]), 0, 0, TQ, 0.1) == 0


def test_algorithm1_informative_and_knn_fallback_branches():
    def ctl(**kw):
        return Algorithm1(categorical=CAT, confidence="evidence", **kw)

    near = [((1, 7, 3, 0), 2)]  # an instruction at S: the k-NN is confident there
    noisy = [-20, -50, -25, -45, -30, -40, -22, -48, -28, -42, -35, -35]
    sat = {(S, 0): noisy, (S, 2): [-37.0] * 5}
    assert _decide(ctl(advice_test="balanced"), near, sat) == (0, Q_LEARNER)
    assert _decide(ctl(advice_test="informative"), near, sat) == (2, MODEL)
    # the k-NN fallback: the model is not confident (another shape and arm state) and
    # option 1 has no target: the k-NN's option instead of Q's greedy one
    far = [((0, 2, 12, 1), 1)]
    untried = {(S, 0): [-40, -44], (S, 2): [-30, -35]}
    assert _decide(ctl(fallback="knn"), far, untried) == (1, MODEL)
    assert _decide(ctl(fallback="evidence"), far, untried) == (0, Q_LEARNER)
    # every option tried: the highest evidence mean, as the evidence fallback
    tried = {(S, 0): [-40, -44], (S, 1): [-39], (S, 2): [-30, -35]}
    assert _decide(ctl(fallback="knn"), far, tried) == (2, Q_LEARNER)
    with pytest.raises(MLNValueError, match="advice_test"):
        SMDPQLearner().fit(ENV, 1, controller=ctl(advice_test="x"))


@pytest.mark.parametrize(
    "kw", [{"advice_test": "informative"}, {"fallback": "knn"}, {"advice_test": "thompson"},
           {"bootstrap": "followed"},
           {"advice_test": "informative", "fallback": "knn"}],
)  # fmt: skip
def test_candidate_runs_same_in_both_loops(kw):
    sol = transporter_value_iteration()
    results = []
    for compiled in (True, False):
        ins = OptimalInstructor(sol.best_option, zeta=0.3, cutoff=60, n_options=3)
        ctl = Algorithm1(categorical=CAT, confidence="evidence", **kw)
        L = SMDPQLearner(seed=5).fit(ENV, 150, controller=ctl, instructor=ins, compiled=compiled)
        results.append((L, ctl))
    (La, ca), (Lb, cb) = results
    np.testing.assert_array_equal(La.history_["return"], Lb.history_["return"])
    np.testing.assert_array_equal(ca._evs[0], cb._evs[0])
    np.testing.assert_array_equal(ca._rl[0], cb._rl[0])


def _thompson_oracle(samples, c):
    """The probability that the Thompson test measures the leader next (1/0 where it is sure)."""
    if not samples[c]:
        return None
    means = {a: np.mean(s) for a, s in enumerate(samples) if s}
    lead = [a for a in means if a != c and means[a] > means[c]]
    if not lead:
        return None
    b = max(lead, key=lambda a: (means[a], -a))
    if _welch_beats(np.array(samples[b], float), np.array(samples[c], float)):
        return b, 1.0

    def se2(s):
        return np.inf if len(s) < 2 else np.var(s, ddof=1) / len(s)

    sb, sc = se2(samples[b]), se2(samples[c])
    if np.isinf(sb) or np.isinf(sc):
        return b, float(sb >= sc)
    if sb + sc == 0:
        return b, 1.0
    return b, float(stats.norm.cdf((means[b] - means[c]) / np.sqrt(sb + sc)))


@settings(max_examples=60, deadline=None)
@given(
    samples=st.lists(st.lists(st.integers(-60, -20), max_size=10), min_size=3, max_size=3),
    c=st.integers(0, 2),
)
def test_thompson_test_measures_the_leader_with_the_probability_that_it_is_better(samples, c):
    means = [np.mean(s) for s in samples if s]
    if len(set(means)) != len(means):  # ties between leaders are resolved by index
        return
    ev = _table(samples)
    rng = np.random.default_rng(0)
    draws = [evidence_test_thompson(ev, 0, c, TQ, rng) for _ in range(400)]
    want = _thompson_oracle(samples, c)
    if want is None:
        assert set(draws) == {-1}
        return
    b, p = want
    assert set(draws) <= {b, c}
    share = np.mean([d == b for d in draws])
    assert abs(share - p) <= 4 * np.sqrt(p * (1 - p) / 400) + 1e-9
    # the scale of the rewards does not change the draws
    rng2 = np.random.default_rng(0)
    big = _table(samples, 4.0)
    assert [evidence_test_thompson(big, 0, c, TQ, rng2) for _ in range(400)] == draws


def test_followed_bootstrap_folds_the_chosen_options_mean_else_the_best():
    from mlnlite.instruct.arbitration import EV_MEAN, evidence_settle_followed

    def evs(ev):
        pend = np.array([0, 1, 1], dtype=np.int64)  # option 1 ran from state key 0, waiting
        pend_r = np.array([-5.0, 1.0])  # its reward and discount
        pobs = np.array([1, 2, 3, 0], dtype=np.int64)  # the state it reached (key 1 here)
        return (ev, pend, pend_r, pobs, TQ, np.array([0.1, 1.0]))

    obs = np.array([1, 2, 3, 0], dtype=np.int64)
    ev = np.zeros((4, 2, 3))
    evidence_fold(ev, 1, 0, -10.0, 0.1)  # at the state reached: option 0 at -10, option 2 at -4
    evidence_fold(ev, 1, 2, -4.0, 0.1)
    e = evs(ev.copy())
    evidence_settle_followed(e, obs, 1, 0, 0, 1)  # option 0 is chosen there: -5 + -10
    assert e[0][EV_N, 0, 1] == 1 and e[0][EV_MEAN, 0, 1] == -15.0
    e = evs(ev.copy())
    evidence_settle_followed(e, obs, 1, 1, 0, 1)  # option 1 has no target there: the best, -4
    assert e[0][EV_MEAN, 0, 1] == -9.0
    e = evs(ev.copy())
    evidence_settle_followed(e, obs + 1, 1, 0, 0, 1)  # not the state the option reached
    assert e[0][EV_N, 0, 1] == 0
    e = evs(np.zeros((4, 2, 3)))
    evidence_settle_followed(e, obs, 1, 0, 0, 1)  # no evidence where it arrived: left out
    assert e[0][EV_N, 0, 1] == 0
