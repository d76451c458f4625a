"""The k-NN model (metric, confidence, posterior), every branch of Algorithm 1, the
calibrated variant, asking for help, the peers' formulas, and a short seeded IF run
that reaches the value-iteration policy."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from domains.solvers import transporter_policy_value, transporter_value_iteration
from domains.transporter import TransporterEnv, TransporterParams
from mlnlite.errors import MLNValueError
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.arbitration import (
    Algorithm1,
    CalibratedArbitration,
    KNNOnly,
    ModelCheckedByQ,
    greedy_margin_probability,
    polyak_step,
    q_better_probability,
    q_override,
)
from mlnlite.instruct.control import EXPLORATION, INSTRUCTION, MODEL, Q_LEARNER
from mlnlite.instruct.instructors import OptimalInstructor
from mlnlite.instruct.knn import KNNInstructionModel, metric_arrays, sq_distance
from mlnlite.instruct.peers import PolicyShaping, TamerRL, shaping_probability

CAT = ("shape", "in_arm")
ENV = TransporterEnv()


def test_metric_scales_ordered_features_by_their_range():
    inv, cat = metric_arrays(ENV.feature_space, CAT)
    np.testing.assert_allclose(inv, [1.0, 1 / 15, 1 / 15, 1.0])
    assert cat.tolist() == [1, 0, 0, 1]
    x, y = np.array([0, 3, 2, 0]), np.array([1, 5, 2, 1])
    assert sq_distance(x, y, inv, cat) == pytest.approx(1 + (2 / 15) ** 2 + 1)
    assert sq_distance(x, x, inv, cat) == 0.0
    inv2, _ = metric_arrays(ENV.feature_space, CAT, {"weight": 5})
    assert inv2[1] == pytest.approx(0.2)
    with pytest.raises(MLNValueError, match="Unknown feature"):
        metric_arrays(ENV.feature_space, ("colour",))


def test_knn_prediction_confidence_and_posterior_on_known_inputs():
    m = KNNInstructionModel(3, CAT)
    with pytest.raises(MLNValueError, match="not fitted"):
        m.predict([0, 0, 0, 0])
    m.fit(np.zeros((0, 4)), [], ENV)
    assert m.predict([0, 0, 0, 0]) == -1 and m.confidence([0, 0, 0, 0]) == 0.0
    np.testing.assert_allclose(m.predict_proba([0, 0, 0, 0]), [1 / 3] * 3)
    m.fit([[0, 3, 0, 0], [0, 4, 0, 0], [0, 5, 1, 0]], [0, 0, 1], ENV)
    assert m.predict([0, 4, 1, 0]) == 0
    assert m.confidence([0, 4, 1, 0]) == pytest.approx(225.0)  # 1 / (1/15)^2
    assert m.confidence([0, 4, 0, 0]) == np.inf  # an instruction at the state itself
    # CThresh = 50 means: within dw^2 + dp^2 < 4.5 (lb, ft) -- 2 lb away is 56.25 > 50
    assert m.confidence([0, 6, 0, 0]) == pytest.approx(225 / 4)
    assert m.confidence([0, 6, 2, 0]) < 50  # 2 lb and 1 ft: 225 / 5 = 45
    one = KNNInstructionModel(3, CAT).fit([[1, 7, 3, 0]], [2], ENV)
    np.testing.assert_allclose(one.predict_proba([1, 7, 3, 0]), [1 / 6, 1 / 6, 2 / 3])
    # another shape is distance 1: confidence 1, posterior nearly the prior
    assert one.confidence([0, 7, 3, 0]) == pytest.approx(1.0)
    assert one.predict_proba([0, 7, 3, 0])[2] < 0.4
    with pytest.raises(MLNValueError, match="Options must be in the range"):
        KNNInstructionModel().fit([[0, 0, 0, 0]], [3], ENV)


@settings(max_examples=60, deadline=None)
@given(
    data=st.lists(
        st.tuples(st.integers(0, 2), st.integers(0, 15), st.integers(0, 14), st.integers(0, 1),
                  st.integers(0, 2)),
        min_size=1, max_size=25,
    ),
    query=st.tuples(st.integers(0, 2), st.integers(0, 15), st.integers(0, 14), st.integers(0, 1)),
    k=st.integers(1, 4),
)  # fmt: skip
def test_knn_matches_a_brute_force_oracle(data, query, k):
    states = np.array([d[:4] for d in data])
    opts = np.array([d[4] for d in data])
    m = KNNInstructionModel(k, CAT).fit(states, opts, ENV)
    q = np.array(query)
    d2 = np.array(
        [int(s[0] != q[0]) + int(s[3] != q[3])
         + ((s[1] - q[1]) / 15) ** 2 + ((s[2] - q[2]) / 15) ** 2
         for s in states]
    )  # fmt: skip
    order = np.argsort(d2, kind="stable")[:k]
    votes = np.bincount(opts[order], minlength=3)
    tied = {c for c in range(3) if votes[c] == votes.max()}
    nearest = next(i for i in order if opts[i] in tied)
    assert m.predict(q) == opts[nearest]
    dmin = d2[nearest]
    assert m.confidence(q) == (np.inf if dmin == 0 else pytest.approx(1 / dmin))
    w = np.exp(-d2[order] / (2 * (1 / 15) ** 2))
    post = np.array([(1 / 3 + w[opts[order] == c].sum()) / (1 + w.sum()) for c in range(3)])
    np.testing.assert_allclose(m.predict_proba(q), post, rtol=1e-9)


# ------------------------------------------------------------ Algorithm 1's branches
def _situation(ctl, instructions, q_row, n_row, var_row):
    """Return a decide(obs, instr, eps) on hand-built Q statistics and dataset."""
    learner = SMDPQLearner()
    ctl.start(learner, ENV)
    c = ctl.compiled()
    q = np.array([q_row], dtype=float)
    n = np.array([n_row], dtype=np.int64)
    var = np.array([var_row], dtype=float)
    ds_s = np.array([s for s, _ in instructions], dtype=np.int64).reshape(-1, 4)
    ds_o = np.array([a for _, a in instructions], dtype=np.int64)
    proj = ENV.projection()

    def decide(obs, instr=-1, eps=0.0, seed=0):
        obs = np.array(obs, dtype=np.int64)
        rng = np.random.default_rng(seed)
        a, src = c.decide(c.state, obs, proj.key(obs), 0, q, n, q.copy(), var, instr,
                          ds_s, ds_o, len(ds_o), 0, 0, eps, rng)  # fmt: skip
        return int(a), int(src)

    def ask(obs):
        obs = np.array(obs, dtype=np.int64)
        return bool(c.ask(c.state, obs, proj.key(obs), 0, q, n, q.copy(), var, ds_s, ds_o,
                          len(ds_o), 0, 0))  # fmt: skip

    return decide, ask


S = (1, 7, 3, 0)
NEAR = [((1, 7, 3, 0), 2)]  # an instruction of option 2 at the state itself: conf inf
FAR = [((1, 10, 3, 0), 2)]  # 3 lb away: conf 225 / 9 = 25 < CThresh
Q_PREFERS_0 = [-10.0, -20.0, -30.0]
SURE, UNSURE, FEW = [0.1, 0.1, 0.1], [5.0, 5.0, 5.0], [1, 1, 1]
THESIS = {"confidence": "variance"}  # the thesis's conf(Q) = 1 / variance against QThresh


def _thesis(**kw):
    """Algorithm 1 with the thesis's confidence rule and the test metric."""
    return Algorithm1(**THESIS, categorical=CAT, **kw)



def test_algorithm1_branch_instruction_wins_over_everything():
    decide, _ = _situation(_thesis(), NEAR, Q_PREFERS_0, [9, 9, 9], SURE)
    assert decide(S, instr=1) == (1, INSTRUCTION)
    assert decide(S, instr=1, eps=1.0) == (1, INSTRUCTION)


def test_algorithm1_branch_exploration():
    decide, _ = _situation(_thesis(), NEAR, Q_PREFERS_0, FEW, UNSURE)
    picks = {decide(S, eps=1.0, seed=s) for s in range(30)}
    assert {src for _, src in picks} == {EXPLORATION} and {a for a, _ in picks} == {0, 1, 2}


def test_algorithm1_branch_model_when_q_unsure_and_knn_sure():
    for n_row, var_row in ((FEW, SURE), ([9, 9, 9], UNSURE)):  # < 2 updates, or variance 5
        decide, ask = _situation(_thesis(), NEAR, Q_PREFERS_0, n_row, var_row)
        assert decide(S) == (2, MODEL)
        assert not ask(S)  # never asks unless told to


def test_algorithm1_branch_q_when_knn_unsure_or_q_sure():
    decide, _ = _situation(_thesis(), FAR, Q_PREFERS_0, FEW, UNSURE)
    assert decide(S) == (0, Q_LEARNER)  # the model is 3 lb away: confidence 25
    decide, _ = _situation(_thesis(), NEAR, Q_PREFERS_0, [9, 9, 9], SURE)
    assert decide(S) == (0, Q_LEARNER)  # Q is sure (confidence 10 >= 0.5)
    decide, _ = _situation(_thesis(), [], Q_PREFERS_0, FEW, UNSURE)
    assert decide(S) == (0, Q_LEARNER)  # no instructions at all


def test_algorithm1_thresholds_are_strict_as_written():
    # conf(kNN) exactly CThresh is not "> CThresh"; conf(Q) exactly QThresh is not "< QThresh"
    r = float(np.sqrt(50.0))
    ctl = _thesis(ranges={"weight": r})
    at_50 = [((1, 8, 3, 0), 2)]  # 1 lb at range sqrt(50): distance^2 = 1/50
    decide, _ = _situation(ctl, at_50, Q_PREFERS_0, FEW, UNSURE)
    assert decide(S) == (0, Q_LEARNER)
    decide, _ = _situation(_thesis(cthresh=49.9, ranges={"weight": r}),
                           at_50, Q_PREFERS_0, FEW, UNSURE)  # fmt: skip
    assert decide(S) == (2, MODEL)
    decide, _ = _situation(_thesis(), NEAR, Q_PREFERS_0, [9, 9, 9], [2.0] * 3)
    assert decide(S) == (0, Q_LEARNER)  # 1 / 2.0 = 0.5, not < 0.5
    decide, _ = _situation(_thesis(), NEAR, Q_PREFERS_0, [9, 9, 9], [2.01] * 3)
    assert decide(S) == (2, MODEL)


def test_asking_for_help_exactly_when_both_are_unsure():
    ctl = lambda: _thesis(ask_for_help=True)  # noqa: E731
    assert _situation(ctl(), FAR, Q_PREFERS_0, FEW, UNSURE)[1](S)  # both unsure
    assert not _situation(ctl(), NEAR, Q_PREFERS_0, FEW, UNSURE)[1](S)  # model sure
    assert not _situation(ctl(), FAR, Q_PREFERS_0, [9, 9, 9], SURE)[1](S)  # Q sure
    ins = OptimalInstructor(transporter_value_iteration().best_option, zeta=0.0, cutoff=300,
                            n_options=3)  # fmt: skip
    L = SMDPQLearner(seed=0).fit(ENV, 400, controller=ctl(), instructor=ins)
    h = L.history_
    np.testing.assert_array_equal(h["instructions"][:300], h["requests"][:300])
    assert h["instructions"][300:].sum() == 0 and h["requests"][:300].sum() > 0
    # it asks less as it learns
    assert h["requests"][:50].sum() > 3 * h["requests"][250:300].sum()


# -------------------- the scale-free confidence (session 6; the default is session 8's evidence)
def _margin_oracle(q, n, var, alpha, q_init, nmin):
    """P(greedy beats runner-up) from the closed form, written again with scipy."""
    g = int(np.argmax(q))
    h = max((a for a in range(len(q)) if a != g), key=lambda a: (q[a], -a))
    if n[g] < nmin or n[h] < nmin:
        return 0.0
    se2 = 0.0
    for o in (g, h):
        r = (1 - alpha) ** n[o]
        se2 += var[o] + (r / (1 - r) * abs(q[o] - q_init)) ** 2
    gap = q[g] - q[h]
    if se2 == 0:
        return 1.0 if gap > 0 else 0.5
    return float(stats.norm.cdf(gap / np.sqrt(se2)))


@settings(max_examples=200, deadline=None)
@given(
    q=st.lists(st.floats(-80, 0), min_size=3, max_size=3),
    n=st.lists(st.integers(0, 80), min_size=3, max_size=3),
    var=st.lists(st.floats(0, 50), min_size=3, max_size=3),
    q_init=st.sampled_from([0.0, -20.0]),
    scale=st.floats(0.01, 100.0),
)
def test_scale_free_confidence_matches_its_closed_form_and_ignores_the_scale(
    q, n, var, q_init, scale
):
    q, n, var = np.array([q]), np.array([n], dtype=np.int64), np.array([var])
    p = greedy_margin_probability(q, n, var, 0, 29, 0.1, q_init)
    assert p == pytest.approx(_margin_oracle(q[0], n[0], var[0], 0.1, q_init, 29), abs=1e-9)
    # rewards (so Q, q_init) times c, variances times c^2: the same confidence
    ps = greedy_margin_probability(q * scale, n, var * scale**2, 0, 29, 0.1, q_init * scale)
    assert ps == pytest.approx(p, abs=1e-7)


def _sf(**kw):
    """Algorithm 1 with session 6's scale-free conf(Q) and the test metric."""
    return Algorithm1(categorical=CAT, confidence="scale-free", **kw)


def test_scale_free_rule_decides_like_its_definition():
    ctl = _sf()
    assert ctl.burn_in(0.1) == 29 and ctl.burn_in(0.5) == 5  # 0.9^29 <= 0.05 < 0.9^28
    many, sure, few = [60, 60, 60], [0.01] * 3, [28, 60, 60]
    decide, _ = _situation(_sf(), NEAR, Q_PREFERS_0, many, sure)
    assert decide(S) == (0, Q_LEARNER)  # 10 ahead at a standard error of ~0.2: Q is sure
    decide, _ = _situation(_sf(), NEAR, Q_PREFERS_0, few, sure)
    assert decide(S) == (2, MODEL)  # the greedy option has 28 < 29 updates: not yet
    close = [-10.0, -10.5, -30.0]
    decide, _ = _situation(_sf(), NEAR, close, many, [4.0] * 3)
    assert decide(S) == (2, MODEL)  # 0.5 ahead at a standard error of ~3: unsure
    # the same values and variances a hundred times larger: the same choices
    for q_row, var_row, want in (([-1000.0, -2000.0, -3000.0], [100.0] * 3, (0, Q_LEARNER)),
                                 ([-1000.0, -1050.0, -3000.0], [4e4] * 3, (2, MODEL))):  # fmt: skip
        decide, _ = _situation(_sf(), NEAR, q_row, many, var_row)
        assert decide(S) == want
    # where the thesis's 1 / variance rule flips with the scale
    big = _situation(_thesis(), NEAR, [-1000.0, -2000.0, -3000.0],
                     many, [100.0] * 3)[0]  # fmt: skip
    assert big(S) == (2, MODEL)  # 1 / 100 < 0.5: the thesis's rule calls a 10-sd lead unsure
    with pytest.raises(MLNValueError, match="'confidence' parameter"):
        Algorithm1(confidence="gap").start(SMDPQLearner(), ENV)
    with pytest.raises(MLNValueError, match="'p_best' parameter"):
        Algorithm1(p_best=1.0).start(SMDPQLearner(), ENV)


def test_scale_free_if_needs_no_rescaling_on_a_smaller_world():
    # The thesis's rule needed QThresh 10 on this world (its variances are ~5x
    # smaller than the full Transporter's); the scale-free rule runs as shipped.
    pr = TransporterParams(**SMALL)
    sol = transporter_value_iteration(pr)
    ctl = _sf(ranges={"weight": 15, "position": 15})
    ins = OptimalInstructor(sol.best_option, zeta=0.3, cutoff=300, n_options=3)
    L = SMDPQLearner(seed=0).fit(TransporterEnv(**SMALL), 1500, controller=ctl, instructor=ins)
    pol = np.zeros_like(sol.policy)
    for s in itertools.product(*(range(k) for k in sol.policy.shape)):
        pol[s] = L.act(np.array(s))
    assert transporter_policy_value(pr, pol)[1] >= sol.start_value * 1.01


def test_knn_only_follows_the_model_wherever_it_has_instructions():
    decide, _ = _situation(KNNOnly(categorical=CAT), FAR, Q_PREFERS_0, [9, 9, 9], SURE)
    assert decide(S) == (2, MODEL)
    decide, _ = _situation(KNNOnly(categorical=CAT), [], Q_PREFERS_0, [9, 9, 9], SURE)
    assert decide(S) == (0, Q_LEARNER)


def test_calibrated_weighs_posterior_against_q_evidence():
    q = np.array([[-10.0, -12.0, -30.0]])
    var = np.array([[1.0, 1.0, 1.0]])
    assert q_better_probability(q, np.array([[0, 5, 5]]), var, 0, 0, 1, 0.1, 0.0) == 0.5
    n = np.array([[200, 200, 200]])  # the start value is forgotten: se^2 = 1 + 1
    p = q_better_probability(q, n, var, 0, 0, 1, 0.1, 0.0)
    assert p == pytest.approx(stats.norm.cdf(2.0 / np.sqrt(2.0)), rel=1e-6)
    # model: one instruction of option 1 at the state (posterior 2/3 vs 1/6)
    one = [((1, 7, 3, 0), 1)]
    decide, _ = _situation(CalibratedArbitration(categorical=CAT), one, [-10.0, -12.0, -30.0],
                           [200, 200, 200], [1.0] * 3)  # fmt: skip
    # 2/3 (1 - p) = 0.16 < 1/6 p = 0.14? p = 0.92: 0.053 vs 0.153 -> Q wins
    assert decide(S) == (0, Q_LEARNER)
    decide, _ = _situation(CalibratedArbitration(categorical=CAT), one, [-10.0, -12.0, -30.0],
                           [200, 200, 200], [40.0] * 3)  # fmt: skip
    assert decide(S) == (1, MODEL)  # a noisy Q: p = 0.59, 2/3 * 0.41 > 1/6 * 0.59


# -------------------------------------------------------------------------- peers
@pytest.mark.parametrize(
    ("d", "c", "expected"),
    [(0, 0.8, 0.5), (1, 0.8, 0.8), (2, 0.8, 0.64 / 0.68), (-1, 0.8, 0.2), (3, 0.99, None)],
)
def test_policy_shaping_formula_on_known_counts(d, c, expected):
    exact = c**d / (c**d + (1 - c) ** d)
    assert shaping_probability(float(d), c) == pytest.approx(expected or exact, rel=1e-12)
    assert shaping_probability(float(d), c) == pytest.approx(exact, rel=1e-12)


def test_policy_shaping_is_stable_and_extreme_at_large_counts():
    assert shaping_probability(5000.0, 0.8) == pytest.approx(1.0)
    assert shaping_probability(-5000.0, 0.8) == 0.0
    assert shaping_probability(1.0, 1.0) == 1.0 and shaping_probability(-1.0, 1.0) == 0.0


def test_policy_shaping_counts_and_samples_the_normalised_product():
    ps = PolicyShaping(consistency=0.8, temperature=2.0)
    ps.start(SMDPQLearner(), ENV)
    c = ps.compiled()
    key = ENV.projection().key(np.array(S))
    q = np.array([[-10.0, -11.0, -14.0]])
    n = np.ones((1, 3), dtype=np.int64)
    args = (np.array(S), key, 0, q, n, q.copy(), np.zeros((1, 3)))
    empty = (np.zeros((0, 4), dtype=np.int64), np.zeros(0, dtype=np.int64), 0)
    rng = np.random.default_rng(0)
    for _ in range(2):  # two instructions of option 1: d = (-2, 2, -2)
        assert c.decide(c.state, *args, 1, *empty, 0, 0, 0.0, rng) == (1, INSTRUCTION)
    np.testing.assert_array_equal(ps.delta_[key], [-2, 2, -2])
    w = np.exp(q[0] / 2.0) * np.array([0.2**2 / (0.2**2 + 0.8**2), 0.8**2 / 0.68, 0.2**2 / 0.68])
    expected = w / w.sum()
    picks = [c.decide(c.state, *args, -1, *empty, 0, 0, 0.0, rng)[0] for _ in range(20000)]
    counts = np.bincount(picks, minlength=3)
    assert stats.chisquare(counts, expected * 20000).pvalue > 1e-4
    with pytest.raises(MLNValueError, match="'consistency' parameter of PolicyShaping"):
        PolicyShaping(consistency=0.0).start(SMDPQLearner(), ENV)


def test_tamer_bias_decays_from_the_model_to_q():
    ctl = TamerRL(beta0=100.0, decay=0.99, categorical=CAT)
    ctl.start(SMDPQLearner(), ENV)
    c = ctl.compiled()
    q = np.array([[-10.0, -20.0, -30.0]])
    n = np.full((1, 3), 9, dtype=np.int64)
    obs = np.array(S)
    ds = (np.array([S], dtype=np.int64), np.array([2], dtype=np.int64), 1)
    key = ENV.projection().key(obs)
    rng = np.random.default_rng(0)
    early = c.decide(c.state, obs, key, 0, q, n, q.copy(), np.zeros((1, 3)), -1, *ds, 0, 0, 0.0,
                     rng)  # fmt: skip
    late = c.decide(c.state, obs, key, 0, q, n, q.copy(), np.zeros((1, 3)), -1, *ds, 1000, 0,
                    0.0, rng)  # fmt: skip
    assert early == (2, MODEL) and late == (0, Q_LEARNER)  # beta = 100 vs 100 * 0.99**1000


# ------------------------------------------------ a short IF run reaches the optimum
SMALL = {"length": 6, "slope": (2, 4), "max_move": 2, "max_weight": 3}


def test_short_seeded_if_run_reaches_the_value_iteration_policy():
    pr = TransporterParams(**SMALL)
    sol = transporter_value_iteration(pr)
    env = TransporterEnv(**SMALL)
    # The full Transporter's scales: its metric ranges (15 lb, 15 ft), so that a
    # neighbour 1 lb or 1 ft away is trusted as there, and QThresh scaled with the
    # variance, which goes with the square of the values (about 5x smaller here).
    ctl = Algorithm1(
        **THESIS, categorical=CAT, ranges={"weight": 15, "position": 15}, qthresh=10.0
    )
    ins = OptimalInstructor(sol.best_option, zeta=0.3, cutoff=300, n_options=3)
    L = SMDPQLearner(seed=0).fit(env, 1500, controller=ctl, instructor=ins)
    pol = np.zeros_like(sol.policy)
    for s in itertools.product(*(range(k) for k in sol.policy.shape)):
        pol[s] = L.act(np.array(s))  # the arbitrated choice, without exploring
    n_states = L.n_states_
    _, value = transporter_policy_value(pr, pol)
    assert L.n_states_ == n_states  # act() adds nothing
    assert value >= sol.start_value * 1.01  # within 1% of the optimum (returns < 0)
    # while plain SMDP-Q with the same episodes is not there yet
    q_only = SMDPQLearner(seed=0).fit(TransporterEnv(**SMALL), 1500)
    qpol = np.zeros_like(sol.policy)
    for s in itertools.product(*(range(k) for k in sol.policy.shape)):
        qpol[s] = q_only.predict(np.array(s))
    assert transporter_policy_value(pr, qpol)[1] < value


# ------------------------------------- beyond the thesis: the model checked by Q
def test_q_override_needs_visits_on_both_and_a_margin():
    q = np.array([[-10.0, -12.0, -30.0]])
    var = np.array([[1.0, 1.0, 1.0]])
    assert q_override(q, np.array([[9, 9, 9]]), var, 0, 1, 10, 0.0) == -1  # too few updates
    assert q_override(q, np.array([[10, 10, 10]]), var, 0, 1, 10, 0.0) == 0
    assert q_override(q, np.array([[9, 10, 10]]), var, 0, 1, 10, 0.0) == -1  # 0 unproven
    assert q_override(q, np.array([[10, 10, 10]]), var, 0, 0, 10, 0.0) == -1  # c is best
    # a margin of z standard deviations: the gap 2 against sqrt(1 + 1) * z
    assert q_override(q, np.array([[10, 10, 10]]), var, 0, 1, 10, 1.4) == 0
    assert q_override(q, np.array([[10, 10, 10]]), var, 0, 1, 10, 1.5) == -1
    # among several better options, the highest
    assert q_override(q, np.array([[10, 10, 10]]), var, 0, 2, 10, 0.0) == 0


def test_polyak_step_averages_only_after_the_burn_in():
    avg, cnt = np.zeros((2, 3)), np.zeros((2, 3), dtype=np.int64)
    q, n = np.array([[-4.0, -1.0, 0.0]]), np.array([[3, 1, 0]])
    polyak_step(avg, cnt, np.array([-1, 0, 0]), q, n, 2)  # no pending decision
    assert cnt.sum() == 0
    polyak_step(avg, cnt, np.array([1, 0, 1]), q, n, 2)  # option 1 has 1 update <= 2
    assert cnt.sum() == 0
    for v in (-4.0, -6.0, -11.0):
        q[0, 0] = v
        polyak_step(avg, cnt, np.array([1, 0, 0]), q, n, 2)
    assert cnt[1, 0] == 3 and avg[1, 0] == pytest.approx(-7.0) and avg[0].sum() == 0


def test_model_checked_branches():
    ctl = lambda **kw: ModelCheckedByQ(categorical=CAT, **{"nmin": 10, **kw})  # noqa: E731
    decide, _ = _situation(ctl(), NEAR, Q_PREFERS_0, [10, 10, 10], SURE)
    assert decide(S, instr=1) == (1, INSTRUCTION)
    assert {src for _, src in (decide(S, eps=1.0, seed=s) for s in range(10))} == {EXPLORATION}
    # the model says 2, Q has shown 0 better with 10 updates each: Q takes over
    assert decide(S) == (0, Q_LEARNER)
    # with fewer updates, or a margin Q does not clear, the model rules
    assert _situation(ctl(), NEAR, Q_PREFERS_0, [10, 10, 9], SURE)[0](S) == (2, MODEL)
    assert _situation(ctl(z=100.0), NEAR, Q_PREFERS_0, [10, 10, 10], SURE)[0](S) == (2, MODEL)
    # the model agrees with Q, or is unsure (3 lb away): Q's greedy option
    assert _situation(ctl(), [((1, 7, 3, 0), 0)], Q_PREFERS_0, FEW, SURE)[0](S) == (0, MODEL)
    assert _situation(ctl(), FAR, Q_PREFERS_0, FEW, SURE)[0](S) == (0, Q_LEARNER)
    with pytest.raises(MLNValueError, match="nmin"):
        _situation(ctl(nmin=0), NEAR, Q_PREFERS_0, FEW, SURE)


def test_model_checked_with_tail_averages_reads_the_averages_not_q():
    ctl = ModelCheckedByQ(categorical=CAT, nmin=10, averaged=True)
    decide, _ = _situation(ctl, NEAR, Q_PREFERS_0, [10, 10, 10], SURE)
    key = ENV.projection().key(np.array(S))
    assert decide(S) == (2, MODEL)  # no averages yet: Q's values alone do not overrule
    ctl.avg_[key] = [-40.0, -5.0, -20.0]
    ctl.cnt_[key] = [1, 1, 1]
    assert decide(S) == (1, Q_LEARNER)  # the average of option 1 beats the model's 2
    ctl.avg_[key] = [-40.0, -25.0, -20.0]
    assert decide(S) == (2, MODEL)
    # where the model is unsure, Q's greedy option (the averages only check the model)
    far, _ = _situation(ctl, FAR, Q_PREFERS_0, [10, 10, 10], SURE)
    ctl.avg_[key], ctl.cnt_[key] = [-40.0, -5.0, -20.0], [1, 1, 1]
    assert far(S) == (0, Q_LEARNER)
    # each decision folds the option just updated into its average (the burn-in is nmin)
    ctl = ModelCheckedByQ(categorical=CAT, nmin=1, averaged=True)
    learner = SMDPQLearner(seed=0).fit(ENV, 300, controller=ctl)
    visited = ctl.cnt_ > 0
    assert visited.sum() > 50
    assert np.all(ctl.avg_[visited] < 0) and np.all(ctl.avg_[~visited] == 0)
    # one value per update after the first (the last decision's update is still pending)
    assert 0 <= (learner.counts_ - 1).clip(0).sum() - ctl.cnt_.sum() <= 1


# ------------------------------------- k from the instructor's self-agreement (issue 24)
def _vote_error_by_sequences(k, p, n_options):
    """Oracle: enumerate every sequence of k labels (not counts) and vote as documented."""
    probs = [1.0 - p] + [p / (n_options - 1)] * (n_options - 1)
    err = 0.0
    for seq in itertools.product(range(n_options), repeat=k):
        counts = np.bincount(seq, minlength=n_options)
        top = counts.max()
        w = float(np.prod([probs[c] for c in seq]))
        if counts[0] < top:
            err += w
        else:
            t = int((counts == top).sum())
            err += w * (t - 1) / t
    return err


@settings(max_examples=25, deadline=None)
@given(st.sampled_from([1, 3, 5, 7]), st.floats(0.0, 0.6), st.sampled_from([2, 3, 4]))
def test_majority_error_matches_an_enumeration_of_label_sequences(k, p, n_options):
    from mlnlite.instruct.arbitration import majority_error

    assert majority_error(k, p, n_options) == pytest.approx(
        _vote_error_by_sequences(k, p, n_options), abs=1e-12
    )


def test_majority_error_closed_forms_and_the_k_table():
    from mlnlite.instruct.arbitration import k_for_noise, majority_error

    p = 0.2
    assert majority_error(1, p, 3) == pytest.approx(p)
    right = (1 - p) ** 3 + 3 * (1 - p) ** 2 * p + 2 * (1 - p) * (p / 2) ** 2  # 3 votes, 3 options
    assert majority_error(3, p, 3) == pytest.approx(1 - right)
    t = k_for_noise(3, 15, 3, 0.05)
    assert t[0] == 3 and t[20] == 5  # a consistent teacher: the thesis's k; p = 0.2: 5
    assert majority_error(5, p, 3) <= 0.05 < majority_error(3, p, 3)
    assert all(np.diff(t) >= 0) and t[-1] == 15


def test_agreement_rule_measures_the_teachers_noise_and_leaves_a_consistent_teacher_alone():
    from mlnlite.instruct.instructors import NoisyInstructor

    sol = transporter_value_iteration()

    def fit(neighbours, noisy):
        kind = NoisyInstructor if noisy else OptimalInstructor
        kw = {"p": 0.2} if noisy else {}
        ins = kind(sol.best_option, zeta=0.5, cutoff=600, n_options=3, **kw)
        ctl = Algorithm1(categorical=CAT, neighbours=neighbours)
        return SMDPQLearner(seed=3).fit(ENV, 800, controller=ctl, instructor=ins), ctl

    (fixed, _), (agree, ctl) = fit("fixed", False), fit("agreement", False)
    for k in fixed.history_:  # a teacher who never contradicts itself: k stays 3, same run
        np.testing.assert_array_equal(fixed.history_[k], agree.history_[k], err_msg=k)
    pairs, _ = ctl._agr
    assert pairs[0] > 1000 and pairs[1] == 0 and ctl.model_.kernel_state()[2][0] == 3.0
    noisy, ctl = fit("agreement", True)
    pairs, _ = ctl._agr
    d = pairs[1] / pairs[0]  # labels differ with probability 2p - 1.5 p^2 = 0.34 at p = 0.2
    assert abs(d - 0.34) < 5 * np.sqrt(0.34 * 0.66 / pairs[0]) + 0.02
    assert ctl.model_.kernel_state()[2][0] == 5.0
    with pytest.raises(MLNValueError, match="'neighbours' parameter of Algorithm1"):
        SMDPQLearner().fit(ENV, 1, controller=Algorithm1(neighbours="many"))
