"""Algorithm 1's balanced test of the model's advice and relabelled instructions (session 9).

The pairwise Welch test against scipy's, the balanced test's branches (agree,
refuted, the less certain option measured next) and their invariance to the
reward scale, the relabelled k-NN against a brute-force k-NN over the
relabelled instructions, the branches the two add to Algorithm 1, and one run
whose compiled and Python loops agree. Then session 12's candidates (issue 24 item
2a, measured and not adopted): the expected shrinkage of a mean's squared standard
error by one more target against the explicit weighting, the informative and
Thompson tests against their definitions written out (and their invariance to the
reward scale), the k-NN fallback's branch, the followed bootstrap, and runs whose
compiled and Python loops agree.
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
    evidence_beats,
    evidence_fold,
    evidence_refutes,
    evidence_se2,
    evidence_se2_gain,
    evidence_test,
    evidence_test_informative,
    evidence_test_thompson,
    relabel_arrays,
    relabel_refresh,
    relabelled_knn,
    t_quantiles,
)
from mlnlite.instruct.control import MODEL, Q_LEARNER
from mlnlite.instruct.instructors import OptimalInstructor
from mlnlite.instruct.knn import KNNInstructionModel

ENV = TransporterEnv()
CAT = ("shape", "in_arm")
TQ = t_quantiles(0.95)
SAMPLE = st.lists(st.integers(-60, -20), min_size=1, max_size=10)


def _table(samples, scale=1.0, key=0, size=1, alpha=0.1):
    """An evidence table with ``samples[a]`` folded in as option a's targets.

    The steps are ``max(alpha, 1/n)``.
    """
    ev = np.zeros((4, size, len(samples)))
    for a, xs in enumerate(samples):
        for x in xs:
            evidence_fold(ev, key, a, float(x) * scale, alpha)
    return ev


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


@settings(max_examples=300, deadline=None)
@given(b=SAMPLE, c=SAMPLE, scale=st.sampled_from([1 / 16, 1.0, 4.0]))
def test_pairwise_test_is_welchs_and_ignores_the_scale(b, c, scale):
    ev = _table([b, c], scale)
    assert evidence_beats(ev, 0, 0, 1, TQ) == _welch_beats(np.array(b, float), np.array(c, float))
    se2 = evidence_se2(ev, 0, 0)
    if len(b) < 2:
        assert se2 == np.inf
    else:
        assert se2 == pytest.approx(np.var(b, ddof=1) / len(b) * scale**2, abs=1e-9)


def _leader(samples, c):
    """The measured option of highest mean above the advice ``c`` (lowest index on ties).

    Returns ``(b, beats)``, ``beats`` whether ``b`` beats ``c`` by Welch's test; None
    where ``c`` has no target or no option leads it. The common start of the tests'
    definitions written out below.
    """
    if not samples[c]:
        return None
    means = {a: np.mean(s) for a, s in enumerate(samples) if s}
    lead = [a for a in means if a != c and means[a] > means[c]]
    if not lead:
        return None
    b = max(lead, key=lambda a: (means[a], -a))
    return b, _welch_beats(np.array(samples[b], float), np.array(samples[c], float))


def _se2(s):
    """A sample mean's squared standard error (inf below two samples)."""
    return np.inf if len(s) < 2 else np.var(s, ddof=1) / len(s)


def _balanced_oracle(samples, c):
    """The balanced test written out from its definition (docs/DOMAINS.md, session 9)."""
    led = _leader(samples, c)
    if led is None:
        return -1
    b, beats = led
    if beats:
        return b

    return b if _se2(samples[b]) >= _se2(samples[c]) else c


SAMPLE0 = st.lists(st.integers(-60, -20), min_size=0, max_size=10)


@settings(max_examples=300, deadline=None)
@given(
    samples=st.lists(SAMPLE0, min_size=3, max_size=3),
    c=st.integers(0, 2),
    scale=st.sampled_from([1 / 16, 4.0]),
)
def test_balanced_test_follows_its_definition_and_ignores_the_scale(samples, c, scale):
    ev = _table(samples)
    got = evidence_test(ev, 0, c, TQ)
    means = [np.mean(s) for s in samples if s]
    if len(set(means)) == len(means):  # ties between leaders are resolved by index
        assert got == _balanced_oracle(samples, c)
    assert evidence_test(_table(samples, scale), 0, c, TQ) == got
    r = evidence_refutes(ev, 0, c, TQ)
    assert r == -1 or (r != c and got == r)


def test_balanced_test_branches_on_known_evidence():
    # the model's option 2 measures best: follow it
    assert evidence_test(_table([[-40, -41], [-30, -50], [-30, -29]]), 0, 2, TQ) == -1
    # option 1 beats it at 95%: refuted
    assert evidence_test(_table([[-40], [-20, -21, -19], [-40, -39, -41]]), 0, 2, TQ) == 1
    # one lucky target of option 1 (no standard error yet): measure option 1
    assert evidence_test(_table([[], [-25], [-30, -20, -40, -35]]), 0, 2, TQ) == 1
    # option 0 leads, exactly measured (deterministic), the model's option 1 is noisy:
    # re-measure the model's option instead of overruling it (the clean run's trap)
    ev = _table([[-37, -37, -37, -37], [-20, -60, -30, -45], []])
    assert evidence_test(ev, 0, 1, TQ) == 1
    assert evidence_refutes(ev, 0, 1, TQ) == -1
    # the model's option without a target is not tested
    assert evidence_test(_table([[-5, -6], [], []]), 0, 1, TQ) == -1


INSTR = st.lists(
    st.tuples(
        st.tuples(st.integers(0, 2), st.integers(0, 15), st.integers(0, 15), st.integers(0, 1)),
        st.integers(0, 2),
    ),
    min_size=1,
    max_size=25,
)


@settings(max_examples=150, deadline=None)
@given(
    data=INSTR,
    refuted=st.lists(st.integers(-1, 2), min_size=25, max_size=25),
    k=st.sampled_from([1, 3, 5]),
)
def test_relabelled_knn_is_the_knn_over_the_relabelled_instructions(data, refuted, k):
    proj = ENV.projection()
    model = KNNInstructionModel(k, CAT, {"weight": 15.0, "position": 15.0}).prepare(ENV)
    kn = model.kernel_state()
    ref = np.full((proj.size, 3), -1, dtype=np.int64)
    ds_s = np.array([s for s, _ in data], dtype=np.int64)
    ds_o = np.array([o for _, o in data], dtype=np.int64)
    for i, (s, o) in enumerate(data):  # one refutation per (state, option), as in the kernel
        key = proj.key(np.array(s))
        if ref[key, o] < 0 and refuted[i] >= 0 and refuted[i] != o:
            ref[key, o] = refuted[i]
    keys = [proj.key(np.array(s)) for s, _ in data]
    relab = np.array([ref[q, o] if ref[q, o] >= 0 else o for q, (_, o) in zip(keys, data)])
    rl = relabel_arrays(proj, 3, kn)
    rl[0][:] = ref
    rl[1][:] = 1
    ref = rl[0]
    oracle = KNNInstructionModel(k, CAT, {"weight": 15.0, "position": 15.0}).fit(ds_s, relab, ENV)
    for s, _ in data[:5]:
        obs = np.array(s, dtype=np.int64)
        p, c, post = relabelled_knn(kn, rl, obs, proj.key(obs), ds_s, ds_o, len(ds_o))
        assert p == oracle.predict(obs)
        assert c == oracle.confidence(obs)
    # a new refutation at an instructed state voids the cache
    s0, o0 = data[0]
    key0 = proj.key(np.array(s0))
    other = (o0 + 1) % 3
    ev = np.zeros((4, proj.size, 3))
    for x in (-20, -21, -19):
        evidence_fold(ev, key0, other, float(x), 0.1)
    for x in (-40, -41, -39):
        evidence_fold(ev, key0, o0, float(x), 0.1)
    ref[:] = -1
    relabel_refresh(rl, kn, ev, key0, TQ)
    assert ref[key0, o0] == other
    assert np.all(kn[6] == -1)
    # ... and the predictions after it (from the cached neighbours) are the k-NN's over
    # the instructions relabelled anew, posterior included, bit for bit
    relab = np.array([ref[q, o] if ref[q, o] >= 0 else o for q, (_, o) in zip(keys, data)])
    oracle = KNNInstructionModel(k, CAT, {"weight": 15.0, "position": 15.0}).fit(ds_s, relab, ENV)
    for s, _ in data[:5]:
        obs = np.array(s, dtype=np.int64)
        p, c, post = relabelled_knn(kn, rl, obs, proj.key(obs), ds_s, ds_o, len(ds_o))
        assert (p, c) == (oracle.predict(obs), oracle.confidence(obs))
        np.testing.assert_array_equal(post, oracle.predict_proba(obs))


@settings(max_examples=100, deadline=None)
@given(
    data=INSTR,
    cut=st.integers(0, 25),
    ks=st.tuples(st.sampled_from([1, 3, 5]), st.sampled_from([1, 3, 5])),
)
def test_relabelled_knn_merges_new_instructions_into_its_cached_neighbours(data, cut, ks):
    # D_I grows between two queries at the same states and k changes (as the
    # teacher's agreement sets it): every answer is the k-NN's over the rows so far
    proj = ENV.projection()
    model = KNNInstructionModel(5, CAT, {"weight": 15.0, "position": 15.0}).prepare(ENV)
    kn = model.kernel_state()
    rl = relabel_arrays(proj, 3, kn)
    ds_s = np.array([s for s, _ in data], dtype=np.int64)
    ds_o = np.array([o for _, o in data], dtype=np.int64)
    ds_o[::4] = -1  # cleared instructions (a late one with no earlier state) are skipped
    # (k changes only with D_I in the loop, so the second query sees more rows)
    for n, k in ((min(cut, len(data) - 1), ks[0]), (len(data), ks[1])):
        kn[2][0] = float(k)
        keep = ds_o[:n] >= 0
        oracle = KNNInstructionModel(k, CAT, {"weight": 15.0, "position": 15.0})
        oracle = oracle.fit(ds_s[:n][keep], ds_o[:n][keep], ENV)
        for s, _ in data[:6]:
            obs = np.array(s, dtype=np.int64)
            p, c, post = relabelled_knn(kn, rl, obs, proj.key(obs), ds_s, ds_o, n)
            if keep.any():
                assert (p, c) == (oracle.predict(obs), oracle.confidence(obs))
                np.testing.assert_array_equal(post, oracle.predict_proba(obs))
            else:
                assert (p, c) == (-1, 0.0)


S = (1, 7, 3, 0)


def _decide(ctl, instructions, targets, obs=S, eps=0.0):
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
    key = proj.key(o)
    if ctl.relabel:  # the instructions are filed (the loop does it as they arrive)
        for s in ds_s:
            c.state[5][1][proj.key(s)] = 1
        for s in ds_s:
            relabel_refresh(c.state[5], c.state[0], ev, proj.key(s), c.state[4][4])
    a, src = c.decide(c.state, o, key, 0, q, n, q.copy(), q.copy(), -1, ds_s, ds_o, len(ds_o),
                      0, 0, eps, np.random.default_rng(0))  # fmt: skip
    return int(a), int(src)


def test_algorithm1_balanced_test_and_relabelling_branches():
    def ctl(**kw):
        return Algorithm1(categorical=CAT, confidence="evidence", **kw)

    near = [((1, 7, 3, 0), 2)]
    noisy_model = {(S, 2): [-20, -60, -30, -45], (S, 0): [-37, -37, -37, -37]}
    # session 8's greedy test overrules the model on option 0's higher mean ...
    assert _decide(ctl(advice_test="greedy"), near, noisy_model) == (0, Q_LEARNER)
    # ... the balanced test re-measures the model's (less certain) option
    assert _decide(ctl(advice_test="balanced"), near, noisy_model) == (2, MODEL)
    lucky = {(S, 2): [-30, -31, -29, -30], (S, 1): [-25]}
    assert _decide(ctl(advice_test="balanced"), near, lucky) == (1, Q_LEARNER)
    # relabelling: the instruction 2 ft away is refuted at its own state (option 1 beats
    # its option 2 there); the model at S, which only that instruction reaches, says 1
    away = [((1, 7, 5, 0), 2)]
    refuted = {((1, 7, 5, 0), 2): [-40, -41, -39], ((1, 7, 5, 0), 1): [-20, -21, -19]}
    assert _decide(ctl(advice_test="balanced", relabel=False), away, refuted) == (2, MODEL)
    assert _decide(ctl(advice_test="balanced", relabel=True), away, refuted) == (1, MODEL)
    # the rewards times a constant: the same decisions
    big = {k: [4 * x for x in v] for k, v in refuted.items()}
    assert _decide(ctl(advice_test="balanced", relabel=True), away, big) == (1, MODEL)
    with pytest.raises(MLNValueError, match="advice_test"):
        SMDPQLearner().fit(ENV, 1, controller=Algorithm1(categorical=CAT, advice_test="x"))


def test_balanced_relabelled_run_same_in_both_loops():
    sol = transporter_value_iteration()
    results = []
    for compiled in (True, False):
        ins = OptimalInstructor(sol.best_option, zeta=0.3, cutoff=60, n_options=3)
        ctl = Algorithm1(categorical=CAT, confidence="evidence", advice_test="balanced",
                         relabel=True)  # fmt: skip
        L = SMDPQLearner(seed=5).fit(ENV, 150, controller=ctl, instructor=ins, compiled=compiled)
        results.append((L, ctl))
    (La, ca), (Lb, cb) = results
    np.testing.assert_array_equal(La.history_["return"], Lb.history_["return"])
    np.testing.assert_array_equal(ca._evs[0], cb._evs[0])
    np.testing.assert_array_equal(ca._rl[0], cb._rl[0])
    assert ca._rl[1].sum() > 0  # instructed states were filed


# ---- the own-state vote (session 11, Algorithm1(own_vote=True)) ----------------------


def _own_oracle(data, ref_fn, obs, k, needed, k_cap):
    """Brute force: the state's own instructions alone, or the relabelled k nearest."""
    proj = ENV.projection()
    rows = [(s, o) for s, o in data if o >= 0]
    relab = [ref_fn(proj.key(np.array(s)), o) for s, o in rows]
    inv = np.array([0.0, 1 / 15, 1 / 15, 0.0])
    d2 = []
    for s, _ in rows:
        x = np.array(s) - obs
        ordered = float((x[1] * inv[1]) ** 2 + (x[2] * inv[2]) ** 2)
        d2.append(int(x[0] != 0) + int(x[3] != 0) + ordered)
    order = sorted(range(len(rows)), key=lambda i: (d2[i], i))[:k_cap]  # stable by distance
    own = [i for i in order if d2[i] == 0.0]
    near = order[:k]
    near_relabelled = any(relab[i] != rows[i][1] for i in near)
    use = own if (own and len(own) >= needed and not near_relabelled) else near
    m = KNNInstructionModel(len(use), CAT, {"weight": 15.0, "position": 15.0})
    m = m.fit(np.array([rows[i][0] for i in use]), np.array([relab[i] for i in use]), ENV)
    return m.predict(obs), m.confidence(obs)


@settings(max_examples=150, deadline=None)
@given(
    data=st.lists(
        st.tuples(
            st.tuples(st.integers(0, 1), st.integers(3, 6), st.integers(3, 6), st.integers(0, 1)),
            st.integers(-1, 2),
        ),
        min_size=1,
        max_size=25,
    ),
    refuted=st.lists(st.integers(-1, 2), min_size=25, max_size=25),
    k=st.sampled_from([1, 3, 5]),
    needed=st.integers(1, 4),
)
def test_own_state_vote_is_the_own_instructions_knn_unless_a_neighbour_is_refuted(
    data, refuted, k, needed
):
    # small state ranges, so that states repeat (own instructions) and neighbours tie
    proj = ENV.projection()
    k_cap = 6
    model = KNNInstructionModel(k_cap, CAT, {"weight": 15.0, "position": 15.0}).prepare(ENV)
    kn = model.kernel_state()
    kn[2][0] = float(k)
    rl = relabel_arrays(proj, 3, kn)
    rl[10][:] = (1.0, float(needed))
    ref = rl[0]
    for i, (s, o) in enumerate(data):
        key = proj.key(np.array(s))
        if o >= 0 and ref[key, o] < 0 and refuted[i] >= 0 and refuted[i] != o:
            ref[key, o] = refuted[i]
    ds_s = np.array([s for s, _ in data], dtype=np.int64)
    ds_o = np.array([o for _, o in data], dtype=np.int64)
    if not (ds_o >= 0).any():
        return

    def ref_fn(key, o):
        return int(ref[key, o]) if ref[key, o] >= 0 else o

    for s, _ in data[:6]:
        obs = np.array(s, dtype=np.int64)
        p, c, _ = relabelled_knn(kn, rl, obs, proj.key(obs), ds_s, ds_o, len(ds_o))
        assert (int(p), float(c)) == _own_oracle(data, ref_fn, obs, k, needed, k_cap)


def test_own_vote_table_is_the_least_count_whose_plurality_errs_at_most_delta():
    from mlnlite.instruct.arbitration import majority_error, own_vote_table

    tab = own_vote_table(15, 3, 0.05)
    assert tab[0] == 1  # a teacher who never contradicts itself: its one word
    for i in (0, 5, 10, 20, 30):
        m = int(tab[i])
        assert majority_error(m, i / 100, 3) <= 0.05
        assert all(majority_error(j, i / 100, 3) > 0.05 for j in range(1, m))


def test_algorithm1_own_vote_follows_the_states_own_instruction():
    def ctl(**kw):
        return Algorithm1(categorical=CAT, confidence="evidence", **kw)

    # S's own instruction says 0; two instructions 1 ft away say 2: the k = 3 vote is 2
    data = [(S, 0), ((1, 7, 4, 0), 2), ((1, 7, 2, 0), 2)]
    assert _decide(ctl(), data, {}) == (2, MODEL)
    assert _decide(ctl(own_vote=True), data, {}) == (0, MODEL)
    # ... unless the evidence refutes one of the k nearest at its own state
    # (both neighbours refuted to 1: the relabelled vote is 1 against S's 0)
    refuted = {
        (s, a): xs
        for s in ((1, 7, 4, 0), (1, 7, 2, 0))
        for a, xs in ((2, [-40, -41, -39]), (1, [-20, -21, -19]))
    }
    assert _decide(ctl(own_vote=True), data, refuted) == (1, MODEL)
    # one refuted neighbour is enough to void the own-state vote (a three-way tie here,
    # which the nearest neighbour, S's own 0, wins)
    one = {k: v for k, v in refuted.items() if k[0] == (1, 7, 4, 0)}
    assert _decide(ctl(own_vote=True), data, one) == (0, MODEL)
    with pytest.raises(MLNValueError, match="own_vote"):
        SMDPQLearner().fit(ENV, 1, controller=Algorithm1(categorical=CAT, own_vote=True,
                                                         relabel=False))  # fmt: skip


# ---- the evidence fallback (session 11, the default: Algorithm1(fallback="evidence")) ----


@settings(max_examples=200, deadline=None)
@given(samples=st.lists(st.lists(st.integers(-60, -20), max_size=6), min_size=3, max_size=3),
       scale=st.sampled_from([1.0, 0.25, 7.0]))  # fmt: skip
def test_evidence_argmax_tried_is_the_best_sample_mean_once_every_option_is_tried(samples, scale):
    from mlnlite.instruct.arbitration import evidence_argmax_tried

    ev = _table(samples, scale)
    got = evidence_argmax_tried(ev, 0)
    if any(len(x) == 0 for x in samples):
        assert got == -1
        return
    means = [np.mean(x) for x in samples]  # <= 6 targets: the steps are 1/n, plain means
    best = max(means)
    tied = [a for a, m in enumerate(means) if np.isclose(m, best, rtol=0, atol=1e-9)]
    assert got in tied  # (ties within float rounding of the running means)


def test_algorithm1_fallback_reads_the_evidence_where_the_model_is_silent():
    def ctl(**kw):
        return Algorithm1(categorical=CAT, confidence="evidence", **kw)

    far = [((0, 2, 12, 1), 1)]  # another shape and arm state: the k-NN is not confident at S
    # every option tried, option 2's mean the highest, none shown best (too few targets)
    tried = {(S, 0): [-40, -44], (S, 1): [-39], (S, 2): [-30, -35]}
    assert _decide(ctl(), far, tried) == (2, Q_LEARNER)
    # Q's greedy option instead (fallback "q"): all Q values tie at 0 here, and the
    # seeded tie-break draws option 0
    assert _decide(ctl(fallback="q"), far, tried) == (0, Q_LEARNER)
    # an untried option: Q's greedy option (its optimism is what tries it), the same draw
    untried = {(S, 0): [-40, -44], (S, 2): [-30, -35]}
    assert _decide(ctl(), far, untried) == (0, Q_LEARNER)
    # the rewards times a constant: the same decision
    assert _decide(ctl(), far, {k: [3 * x for x in v] for k, v in tried.items()}) == (2, Q_LEARNER)
    with pytest.raises(MLNValueError, match="fallback"):
        SMDPQLearner().fit(ENV, 1, controller=Algorithm1(categorical=CAT, fallback="x"))


# Session 12's candidates (issue 24 item 2a): the informative and Thompson tests,
# the k-NN fallback and the followed bootstrap, measured and not adopted.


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
    led = _leader(samples, c)
    if led is None:
        return -1
    b, beats = led
    if beats:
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
    led = _leader(samples, c)
    if led is None:
        return None
    b, beats = led
    if beats:
        return b, 1.0

    sb, sc = _se2(samples[b]), _se2(samples[c])
    if np.isinf(sb) or np.isinf(sc):
        return b, float(sb >= sc)
    if sb + sc == 0:
        return b, 1.0
    gap = np.mean(samples[b]) - np.mean(samples[c])
    return b, float(stats.norm.cdf(gap / np.sqrt(sb + sc)))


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
