"""Sorter instruction framework: the MLN models, eq. 4.1, Algorithm 2, the experiments."""

import itertools

import numpy as np
import pytest

from domains.solvers import SorterPolicy
from domains.sorter import (
    CARRY,
    SorterEnv,
    has_solution,
    reachable_states,
    relational_key,
)
from mlnlite.errors import MLNValueError
from mlnlite.instruct.sorter import (
    DeicticProjection,
    OptimalInstructor,
    SorterIFLearner,
    SorterMLN,
    gesture_for_option,
    pi_reading,
)
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.confidence import (
    egreedy_dist,
    margin,
    margin_confidence,
    p_best,
    softmax_dist,
)
from mlnlite.instruct.sorter.mln_models import model_text, with_state_argument


def _instructed(env, n_episodes, seed):
    """States, options and pointed entities of optimal instructed episodes."""
    pol = SorterPolicy(env)
    states, opts, ents = [], [], []
    env.reset(seed=seed)
    for _ in range(n_episodes):
        obs, _ = env.reset()
        while True:
            a = pol.policy(obs)
            states.append(obs)
            opts.append(a)
            ents.append(gesture_for_option(obs, a))
            obs, _, done, _, _ = env.step(a)
            if done:
                break
    return states, opts, ents


@pytest.fixture(scope="module")
def exp2_models():
    env = SorterEnv(random_start=True)
    # The hand-written templates: these tests check the query path and table 4.2's clause
    # in its printed form (learned structure: test_sorter_structure.py).
    return SorterMLN(structure="templates").fit(*_instructed(env, 6, seed=3))


# ------------------------------------------------------------------ gestures
def test_gesture_readings_are_inverse():
    for s in reachable_states((0, 1, 2, 1, 2, 0)):
        for a in range(8):
            if a >= 2 and a - 2 == s[0]:
                continue  # Goto where the robot stands is read as Pickup/Drop
            assert pi_reading(s, gesture_for_option(s, a)) == a or a in (0, 1)
        assert pi_reading(s, int(s[0])) == (0 if s[0] < 3 else 1)
    with pytest.raises(MLNValueError, match="entity"):
        pi_reading(reachable_states((0, 0, 0, 0, 0, 0))[0], 6)


def test_deictic_projection_is_relative_to_the_pointed_entity():
    keys = set()
    for x in range(6):
        proj = DeicticProjection(x, n_colors=8)
        for s in reachable_states((0, 1, 2, 1, 2, 0)) + reachable_states((3, 4, 5, 4, 5, 3)):
            t = proj(s)
            assert t[0] == x and t[3] == s[5 + x]
            keys.add((proj.key(s), t))
    # one key per projected tuple and vice versa
    assert len({k for k, _ in keys}) == len({t for _, t in keys}) == len(keys)
    assert all(0 <= k < DeicticProjection(0).size for k, _ in keys)


# ------------------------------------------------------------------ MLN models
def test_model_text_adds_the_state_argument():
    assert with_state_argument("isCarrying => !Pickup.") == "isCarrying(s) => !Pickup(s)."
    assert with_state_argument("!Carrying(a1) v !Goto(a2)") == "!Carrying(s, a1) v !Goto(s, a2)"
    assert "Attend(st, ent!)" in model_text("Attend")


def test_one_batched_query_equals_one_query_per_state(exp2_models):
    states = reachable_states((0, 1, 1, 2, 1, 0))[::7]
    pi, att = exp2_models.query(states)
    for k, s in enumerate(states):
        p1, a1 = exp2_models.query([s])
        np.testing.assert_allclose(p1[0], pi[k], atol=1e-12)
        np.testing.assert_allclose(a1[0], att[k], atol=1e-12)


def test_compiled_table_equals_the_direct_query(exp2_models):
    pats = [(0, 1, 2, 1, 2, 0), (0, 0, 1, 1, 0, 2)]
    exp2_models.compile(pats)
    index, pi_tab, att_tab = exp2_models.tables()
    states = [s for p in pats for s in reachable_states(p)]
    pi, att = exp2_models.query(states)
    for k, s in enumerate(states):
        row = index[int(relational_key(s))]
        np.testing.assert_allclose(pi_tab[row], pi[k], atol=1e-12)
        np.testing.assert_allclose(att_tab[row], att[k], atol=1e-12)


def test_hard_background_holds_in_every_query(exp2_models):
    # every state of every 4-colour pattern: grounding never finds the evidence
    # violating isBasket(a) => !isObject(a), and isCarrying => !Pickup is exact
    pats = sorted({p for p in itertools.product(range(3), repeat=6) if has_solution(p)})[:12]
    states = [s for p in pats for s in reachable_states(p)]
    pi, att = exp2_models.query(states)
    carrying = np.array([s[CARRY] > 0 for s in states])
    assert np.all(pi[carrying, 0] == 0.0)
    assert np.all(pi[~carrying, 0] > 0.0)
    np.testing.assert_allclose(pi.sum(1), 1.0)
    np.testing.assert_allclose(att.sum(1), 1.0, atol=1e-9)  # Attend(st, ent!) is a block


def test_pi_mln_reproduces_the_optimal_option_on_states_with_new_colours():
    # learned from 6 optimal episodes of experiment 1's start (colours C1..C3) ...
    env = SorterEnv()
    # The templates: every colouring. (Learned structure from this one start, where no
    # two objects share a colour, gets 371 of these 440 decisions: its colour match also
    # sends the robot to an object of the carried one's colour; see the next test.)
    mln = SorterMLN(structure="templates").fit(*_instructed(env, 6, seed=0))
    # ... asked on states whose colours it never saw (C4..C8) and other colourings
    new = SorterEnv(random_start=True, n_colors=8, draw_colors=8)
    pol = SorterPolicy(new)
    n = ok = 0
    new.reset(seed=11)
    for _ in range(40):
        obs, _ = new.reset()
        while True:
            ok += mln.predict(obs) in pol.optimal_actions(obs)
            n += 1
            obs, _, done, _, _ = new.step(pol.policy(obs))
            if done:
                break
    assert n > 400 and ok == n


def test_learned_structure_reproduces_the_optimal_option_when_a_colour_is_replaced():
    # Experiment 1's claim: learned from 6 optimal episodes of the first start, the
    # structure-learned models choose an optimal option on the starts whose colours
    # are replaced by colours never seen (the same colour pattern).
    from domains.sorter import color_change_schedule

    env = SorterEnv(n_colors=8, draw_colors=8)
    mln = SorterMLN().fit(*_instructed(SorterEnv(), 6, seed=0))
    pol = SorterPolicy(env)
    n = ok = 0
    for row in np.unique(color_change_schedule(1000, 200, n_colors=8), axis=0):
        obs, _ = env.reset(options={"robot": int(row[0]), "colors": tuple(int(c) for c in row[1:])})
        while True:
            ok += mln.predict(obs) in pol.optimal_actions(obs)
            n += 1
            obs, _, done, _, _ = env.step(pol.policy(obs))
            if done:
                break
    assert n >= 50 and ok == n, (ok, n)


def test_learned_colour_match_clause_has_the_thesis_sign(exp2_models):
    cl = {
        (c.model, c.clause): c.weight
        for c in exp2_models.learned_clauses()
    }
    w = cl[("Goto(basket)", "!Carrying(a1) v !colorequal(a1, a2) v !Goto(a2)")]
    assert w < -5.0  # going to the basket of the carried object's colour is favoured


def test_unfitted_models_say_so():
    with pytest.raises(MLNValueError, match="not fitted"):
        SorterMLN().query([reachable_states((0, 0, 0, 0, 0, 0))[0]])


# ------------------------------------------------------------------ confidence
def test_eq_4_1_on_known_inputs():
    assert margin_confidence([0.5, 0.3, 0.2]) == pytest.approx(0.2)
    assert margin_confidence([0.4, 0.4, 0.2]) == 0.0
    assert margin_confidence([1.0, 0.0]) == 1.0
    for p in ([0.1, 0.7, 0.2], [0.25] * 4, [0.0, 0.0, 1.0]):
        assert margin(np.array(p)) == pytest.approx(margin_confidence(p))
    out = np.empty(8)
    egreedy_dist(np.array([0, 0, 1, 0, 0, 0, 0, 0.0]), 0.07, out)
    assert margin(out) == pytest.approx(0.93)  # eq. 4.1 of epsilon-greedy is 1 - eps
    egreedy_dist(np.zeros(8), 0.07, out)
    assert margin(out) == 0.0  # ties: no confidence
    softmax_dist(np.array([10.0, 0, 0, 0, 0, 0, 0, 0]), 5.0, out)
    assert out[0] == pytest.approx(np.exp(2) / (np.exp(2) + 7))


def test_p_best_is_a_distribution_that_trusts_counts():
    out = np.empty(3)
    from math import erf, sqrt

    p_best(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.array([1000.0] * 3), 10.0, out)
    se = 10.0 / sqrt(1001.0)
    phi = 0.5 * (1 + erf(1.0 / (sqrt(2 * se * se) * sqrt(2))))
    best, other = phi * phi, (1 - phi) * 0.5  # pairwise products, then normalised
    assert out[0] == pytest.approx(best / (best + 2 * other))
    p_best(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.array([1e5] * 3), 10.0, out)
    assert out[0] > 0.99
    p_best(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 10.0, out)
    assert 1 / 3 < out[0] < 0.5
    p_best(np.zeros(3), np.full(3, np.inf), np.zeros(3), 10.0, out)
    np.testing.assert_allclose(out, 1 / 3)


# ------------------------------------------------------------------ Algorithm 2
def _decide(pi_row, att_row, q_row, qp_row=None, conf="egreedy", models=(1, 1), eps=0.07):
    s = np.array([0, 0, 0, 0, 0, 0, 1, 2, 1, 2, 0], dtype=np.int64)
    cfg = np.zeros(kn.CFG_SIZE)
    cfg[kn.C_EPS], cfg[kn.C_TEMP], cfg[kn.C_SCALE] = eps, 5.0, 10.0
    cfg[kn.C_CONF] = {"egreedy": 0, "softmax": 1, "calibrated": 2}[conf]
    cfg[kn.C_USE_PI], cfg[kn.C_USE_PHI], cfg[kn.C_NCOL] = models[0], models[1], 8
    q = np.array([q_row], dtype=np.float64)
    n = np.full((1, 8), 100, dtype=np.int64)
    red = 6 * 6 * 4 * 8 * 2
    qp = np.zeros((red, 8))
    x = int(np.argmax(att_row))
    if qp_row is not None:
        qp[kn.deictic_key(s, x, 8)] = qp_row
    mi = kn_index({int(relational_key(s)): 0})
    confs = np.empty(3)
    a, src, bx = kn.decide(
        s, cfg, 0, q, n, q.copy(), np.zeros((1, 8)), qp, np.full((red, 8), 100), qp.copy(),
        np.zeros((red, 8)), mi, np.array([pi_row], float), np.array([att_row], float),
        np.zeros((2, 8, 2)), np.random.default_rng(0), confs, kn_index({}), np.zeros((1, 8)),
    )
    return a, kn.SOURCES[src], bx, confs


def kn_index(d):
    from mlnlite.instruct import _qkernels as qk

    idx = qk.new_index()
    for k, v in d.items():
        idx[k] = v
    return idx


ATT_O2 = [0, 1, 0, 0, 0, 0.0]


def test_algorithm2_takes_the_pi_model_when_it_is_most_confident():
    pi = [0.9, 0.1, 0, 0, 0, 0, 0, 0]
    a, src, x, confs = _decide(pi, ATT_O2, np.zeros(8))  # Q ties: eq. 4.1 = 0
    assert (a, src, x) == (0, "pi", 1)
    assert confs[0] == pytest.approx(0.8) and confs[2] == 0.0


def test_algorithm2_takes_the_phi_model_when_it_is_most_confident():
    pi = [0.5, 0.5, 0, 0, 0, 0, 0, 0]  # eq. 4.1 = 0
    qp = np.zeros(8)
    qp[3] = 5.0  # the reduced-space Q-learner is sure of Goto(O2)
    a, src, x, confs = _decide(pi, ATT_O2, np.zeros(8), qp_row=qp)
    assert (a, src, x) == (3, "phi", 1)
    assert confs[1] == pytest.approx(0.93)


def test_algorithm2_takes_the_q_learner_when_it_is_most_confident_and_on_ties():
    q = np.zeros(8)
    q[6] = 3.0
    a, src, _, confs = _decide([0.6, 0.4, 0, 0, 0, 0, 0, 0], ATT_O2, q, eps=0.0)
    assert (a, src) == (6, "q") and confs[2] == 1.0
    # every model unsure (eq. 4.1 = 0 for all three): the Q-learner wins the tie
    a, src, _, confs = _decide([0.5, 0.5, 0, 0, 0, 0, 0, 0], ATT_O2, np.zeros(8))
    assert src in ("q", "explore") and list(confs) == [0.0, 0.0, 0.0]


def test_algorithm2_uses_only_the_models_it_has():
    q = np.zeros(8)
    a, src, _, confs = _decide([1.0, 0, 0, 0, 0, 0, 0, 0], ATT_O2, q, models=(0, 0))
    assert src in ("q", "explore") and confs[0] == -1.0 and confs[1] == -1.0


def test_calibrated_confidence_is_a_probability_of_being_right():
    pi = [0.7, 0.1, 0.2, 0, 0, 0, 0, 0]
    a, src, _, confs = _decide(pi, ATT_O2, np.zeros(8), conf="calibrated")
    assert confs[0] == pytest.approx(0.7 * 0.5)  # P(top) times the prior reliability 1/2
    assert 0 < confs[2] <= 1 and src == "pi"


def test_training_period_executes_every_instruction_and_then_learns_the_models():
    env = SorterEnv()
    learner = SorterIFLearner(n_train=3, seed=1).fit(env, 20)
    h = learner.history_
    src = h["sources"]
    assert np.all(src[:3, 0] == h["steps"][:3]) and src[3:, 0].sum() == 0
    assert len(learner.instructions_) == int(h["steps"][:3].sum()) == 33
    assert learner.mln_ is not None and learner.mln_.n_instructions_ == 33
    assert all(i.option == OptimalInstructor(env).option(np.array(i.state))
               for i in learner.instructions_)


def test_asking_for_help_asks_when_every_model_is_unsure_up_to_the_budget():
    env = SorterEnv()
    learner = SorterIFLearner(n_train=1, ask_threshold=1.0, ask_budget=7, seed=1)
    learner.fit(env, 6)
    assert learner.n_asked_ == 7 and learner.history_["sources"][1:, 0].sum() == 7
    assert learner.refits_ >= 2  # refitted after the episodes with new instructions


def test_noisy_instructor_is_wrong_at_its_rate():
    env = SorterEnv()
    pol = SorterPolicy(env)
    learner = SorterIFLearner(models=(), n_train=60, seed=2).fit(env, 60, noise=0.3)
    wrong = [i.option != pol.policy(np.array(i.state)) for i in learner.instructions_]
    assert 0.2 < np.mean(wrong) < 0.4 and len(wrong) > 600


def test_learner_refuses_bad_parameters():
    with pytest.raises(MLNValueError, match="confidence"):
        SorterIFLearner(confidence="vote").fit(SorterEnv(), 2)
    with pytest.raises(MLNValueError, match="palette"):
        SorterIFLearner().fit(
            SorterEnv(n_colors=3, draw_colors=3), 2, starts=np.array([[0, 0, 1, 5, 1, 5, 0]])
        )


def test_if_learns_experiment_1_and_beats_smdpq():
    from domains.sorter import color_change_schedule

    env = SorterEnv()
    starts = color_change_schedule(400, 200)
    ifl = SorterIFLearner(seed=3).fit(env, 400, starts=starts)
    q = SorterIFLearner(models=(), seed=3).fit(env, 400, starts=starts)
    assert ifl.history_["steps"][200:].mean() < 11.5  # optimum 11
    assert q.history_["steps"][200:].mean() > ifl.history_["steps"][200:].mean() + 2


def test_algorithm2_as_a_controller_on_the_framework_core():
    from mlnlite.instruct import SMDPQLearner
    from mlnlite.instruct.control import MODEL
    from mlnlite.instruct.instructors import OptimalInstructor as CoreOptimal
    from mlnlite.instruct.sorter.controller import Algorithm2, PointingInstructor

    env = SorterEnv()
    ins = PointingInstructor(CoreOptimal(SorterPolicy(env).policy, zeta=1.0, cutoff=3, n_options=8))
    ctl = Algorithm2(n_train=3)
    learner = SMDPQLearner(seed=0).fit(env, 20, controller=ctl, instructor=ins)
    first = learner.instructions_[0]
    assert first.option == 0
    assert first.projection == ("botat", "carrying", "color_O1", "inBasket_O1")
    assert len(learner.instructions_) == 33 and ctl.mln_ is not None
    src = np.array(ctl.model_sources_)[3:].sum(0)
    assert src[kn.PI] > src[kn.QLEARNER]  # the pi-MLN chooses most options ...
    assert learner.history_["src_model"][3:].sum() == src[kn.PI] + src[kn.PHI] and MODEL == 1
    assert learner.history_["steps"][-5:].mean() < 12  # ... and the learner sorts near 11
