"""Algorithm 2's tie rule under eq. 4.1: who chooses when the confidences are equal.

The thesis's eq. 4.1 with an epsilon-greedy Q-learner is 0 for a pi-model that
gives two good options equal probability, and 0 for the Q-learner at any state
where untried options tie at ``Q0 = 0``. ``ties="q"`` (the compiled learner's
rule) hands those decisions to the Q-learner; ``ties="models"`` to pi, then Phi.
"""

import numpy as np
import pytest

from domains.sorter import SorterEnv, relational_key
from mlnlite.errors import MLNValueError
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.instructors import OptimalInstructor
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.controller import Algorithm2, PointingInstructor

STATE = np.array([0, 0, 0, 0, 0, 0, 1, 2, 1, 2, 0], dtype=np.int64)
RED = 6 * 6 * 4 * 8 * 2


def _decide(pi_row, q_row, ties, qp_row=None, att=1, models=(1, 1), seed=0):
    cfg = np.zeros(kn.CFG_SIZE)
    cfg[kn.C_EPS], cfg[kn.C_TEMP], cfg[kn.C_SCALE] = 0.07, 5.0, 10.0
    cfg[kn.C_USE_PI], cfg[kn.C_USE_PHI], cfg[kn.C_NCOL] = models[0], models[1], 8
    cfg[kn.C_TIES] = float(ties == "models")
    q = np.array([q_row], dtype=np.float64)
    qp = np.zeros((RED, 8))
    if qp_row is not None:
        qp[kn.deictic_key(STATE, att, 8)] = qp_row
    mi = qk.new_index()
    mi[int(relational_key(STATE))] = 0
    att_row = np.zeros(6)
    att_row[att] = 1.0
    confs = np.empty(3)
    a, src, _ = kn.decide(
        STATE, cfg, 0, q, np.full((1, 8), 100), q.copy(), np.zeros((1, 8)), qp,
        np.full((RED, 8), 100), qp.copy(), np.zeros((RED, 8)), mi,
        np.array([pi_row], float), np.array([att_row]), np.zeros((2, 8, 2)),
        np.random.default_rng(seed), confs, qk.new_index(), np.zeros((1, 8)),
    )  # fmt: skip
    return int(a), kn.SOURCES[src], confs


TIED_PI = [0, 0, 0.5, 0.5, 0, 0, 0, 0]  # Goto(O1) and Goto(O2) equally likely: eq. 4.1 = 0


def test_a_tie_of_zero_confidences_goes_to_the_q_learner_or_to_the_pi_model():
    a, src, confs = _decide(TIED_PI, np.zeros(8), "q")
    assert list(confs) == [0.0, 0.0, 0.0] and src in ("q", "explore")
    picked = set()
    for seed in range(20):
        a, src, _ = _decide(TIED_PI, np.zeros(8), "models", seed=seed)
        assert src == "pi"
        picked.add(a)
    assert picked == {2, 3}  # the pi-model's own tie is broken at random between its best two


def test_a_strictly_more_confident_candidate_wins_under_either_rule():
    q = np.zeros(8)
    q[5] = 4.0  # the Q-learner strictly prefers Goto(B1): eq. 4.1 = 1 - eps = 0.93
    for ties in ("q", "models"):
        assert _decide(TIED_PI, q, ties)[1] in ("q", "explore")
        sure_pi = [0, 0, 0.99, 0.01, 0, 0, 0, 0]  # margin 0.98 > 0.93
        assert _decide(sure_pi, q, ties)[:2] == (2, "pi")
    qp = np.zeros(8)
    qp[3] = 5.0  # the reduced-space Q-learner is sure of Goto(O2): Phi's eq. 4.1 = 0.93
    for ties in ("q", "models"):
        assert _decide(TIED_PI, np.zeros(8), ties, qp_row=qp)[:2] == (3, "phi")


def test_pi_beats_phi_on_a_tie_and_phi_alone_takes_the_ties_from_q():
    qp = np.zeros(8)
    qp[3] = 5.0
    pi = [0.965, 0.035, 0, 0, 0, 0, 0, 0]  # margin 0.93, as Phi's
    a, src, confs = _decide(pi, np.zeros(8), "models", qp_row=qp)
    assert confs[0] == pytest.approx(confs[1]) and src == "pi"
    a, src, _ = _decide(TIED_PI, np.zeros(8), "models", models=(0, 1))
    assert src == "phi"  # reduced-space Q all zero: eq. 4.1 = 0, as the Q-learner's


def test_the_controller_checks_its_tie_rule():
    with pytest.raises(MLNValueError, match="ties"):
        Algorithm2(ties="coin")


def _loop(ties, episodes=6, n_train=1, seed=0):
    from domains.solvers import SorterPolicy

    env = SorterEnv(n_colors=6, gamma=0.99, max_steps=40)  # fixed colours, as the robot's
    teacher = PointingInstructor(
        OptimalInstructor(SorterPolicy(env).policy, zeta=1.0, cutoff=n_train, n_options=8)
    )
    ctl = Algorithm2(n_train=n_train, confidence="egreedy", ties=ties)
    learner = SMDPQLearner(seed=seed).fit(env, episodes, controller=ctl, instructor=teacher)
    return learner.history_["steps"], np.array(ctl.model_sources_)


def test_eq_4_1_after_one_instructed_episode_is_optimal_when_the_models_win_ties():
    steps, src = _loop("models")
    assert steps[0] == 11 and src[0, kn.INSTRUCTION] == 11
    assert list(steps[1:]) == [11] * 5  # every uninstructed episode: the optimum
    assert src[1:, kn.QLEARNER].sum() + src[1:, kn.EXPLORE].sum() == 0
    # The thesis's rule as we had it: the tie goes to a Q-learner that has seen one episode.
    steps_q, src_q = _loop("q")
    assert steps_q[1] > 11 and src_q[1, kn.QLEARNER] > 0
