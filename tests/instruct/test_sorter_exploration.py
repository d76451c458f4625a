"""Algorithm 2 with ``exploration="unendorsed"``: no exploration where a model names Q's choice.

The endorsement test against a brute-force oracle over random value rows
(exact maxima counted in Python), the decision kernel with epsilon = 1 (it
must explore exactly where the oracle says the greedy option is not
endorsed), and whole runs: the thesis's setting (``"always"``) is the
default, and with the clean teacher the rule leaves the training period as it
is and explores less after it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import SorterEnv, color_change_schedule, relational_key
from mlnlite.errors import MLNValueError
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.controller import Algorithm2
from mlnlite.instruct.sorter.gestures import deictic_key
from mlnlite.instruct.sorter.learner import SorterIFLearner

_COLS = (0, 1, 2, 1, 2, 0)
_STATE = np.array([3, 1, 0, 0, 0, *_COLS], dtype=np.int64)
_VALS = st.lists(st.sampled_from([-2.0, 0.0, 1.0, 5.0]), min_size=8, max_size=8)
_PROBS = st.lists(st.sampled_from([0.0, 0.1, 0.3, 0.6]), min_size=8, max_size=8)


def _strict_top(v):
    top = [a for a in range(len(v)) if v[a] == max(v)]
    return top[0] if len(top) == 1 else -1


def _oracle(qvals, pi_row, qp_row, mask, use_pi, use_phi):
    g = _strict_top(list(qvals))
    if g < 0 or (mask >> g) & 1:
        return False
    return (use_pi and _strict_top(list(pi_row)) == g) or (
        use_phi and _strict_top(list(qp_row)) == g
    )


def _cfg(use_pi, use_phi, explore, check=1.0):
    cfg = np.zeros(kn.CFG_SIZE)
    cfg[kn.C_EPS], cfg[kn.C_TEMP], cfg[kn.C_SCALE] = 1.0, 5.0, 10.0
    cfg[kn.C_USE_PI], cfg[kn.C_USE_PHI] = float(use_pi), float(use_phi)
    cfg[kn.C_NCOL], cfg[kn.C_CHECK], cfg[kn.C_EXPLORE] = 8, check, float(explore)
    return cfg


@settings(max_examples=300, deadline=None)
@given(_VALS, _PROBS, _VALS, st.integers(0, 255), st.booleans(), st.booleans())
def test_endorsed_is_a_strict_model_top_equal_to_the_strict_greedy_option(
    q, pi, qp, mask, use_pi, use_phi
):
    pi_row = np.array(pi)
    qp_tab = np.zeros((6 * 6 * 4 * 8 * 2, 8))
    x = 4
    qp_tab[deictic_key(_STATE, x, 8)] = qp
    got = kn.endorsed(_cfg(use_pi, use_phi, 1), _STATE, x, 0, np.array(q), qp_tab,
                      pi_row[None, :], np.int64(mask), np.zeros((1, 6)))  # fmt: skip
    assert got == _oracle(q, pi, qp, mask, use_pi, use_phi)


@settings(max_examples=200, deadline=None)
@given(_VALS, _PROBS, _VALS, st.integers(0, 255), st.integers(0, 2**31))
def test_with_epsilon_one_the_learner_explores_exactly_where_not_endorsed(q, pi, qp, mask, seed):
    """decide() with eps = 1: every Q-learner decision explores unless endorsed (then greedy)."""
    pi_row = np.array(pi) / max(sum(pi), 1e-9)
    mi = qk.new_index()
    mi[relational_key(_STATE)] = 0
    qa = np.array([q], dtype=np.float64)
    qp_tab = np.tile(np.array(qp, dtype=np.float64), (6 * 6 * 4 * 8 * 2, 1))
    att = np.zeros((1, 6))
    att[0, 3] = 1.0
    veto = qk.new_index()
    if mask:
        veto[relational_key(_STATE)] = mask
    qr = np.array([q], dtype=np.float64) - 1.0  # the relational learner: same order
    for explore in (0, 1):
        cfg = _cfg(True, True, explore)
        rng = np.random.default_rng(seed)
        a, src, x = kn.decide(_STATE, cfg, 0, qa, np.ones((1, 8), dtype=np.int64), qa.copy(),
                              np.zeros_like(qa), qp_tab, np.ones(qp_tab.shape, dtype=np.int64),
                              qp_tab.copy(), np.zeros_like(qp_tab), mi, pi_row[None, :], att,
                              np.zeros((2, 8, 2)), rng, np.empty(3), veto, qr)  # fmt: skip
        if src in (kn.PI, kn.PHI):
            continue  # a model chose: nothing to explore
        qvals = qr[0] if kn.struck_off(pi_row, mask) or kn.struck_off(qp_tab[0], mask) else q
        endorsed = _oracle(qvals, pi_row, qp_tab[deictic_key(_STATE, x, 8)], mask, True, True)
        if explore == 0 or not endorsed:
            assert src == kn.EXPLORE
        else:
            assert src == kn.QLEARNER and a == _strict_top(list(qvals))


def test_exploration_is_validated_and_always_is_the_default():
    with pytest.raises(MLNValueError, match="exploration"):
        Algorithm2(exploration="never")
    assert Algorithm2().exploration == "always"
    assert SorterIFLearner().exploration == "always"


def test_unendorsed_only_removes_explorations_with_a_clean_teacher():
    """Clean teacher: the training period unchanged, fewer explorations after it."""
    n = 60
    runs = {}
    for explore in ("always", "unendorsed"):
        learner = SorterIFLearner(seed=3, exploration=explore)
        learner.fit(SorterEnv(), n, starts=color_change_schedule(n, 20), env_seed=7)
        runs[explore] = learner.history_
    src_a, src_u = runs["always"]["sources"], runs["unendorsed"]["sources"]
    assert src_u[6:, kn.EXPLORE].sum() < src_a[6:, kn.EXPLORE].sum()
    np.testing.assert_array_equal(src_u[:6], src_a[:6])  # the training period is the thesis's


# ------------------------------------------------ silent_training: the silences of training
def _silent_run(mode, n=9, seed=4):
    from mlnlite.instruct.human_instructors import SilentInstructor

    wrap = lambda s: SilentInstructor(s, p_answer=0.7, seed=11)  # noqa: E731
    learner = SorterIFLearner(seed=seed, silent_training=mode, structure="templates")
    learner.fit(SorterEnv(), n, starts=color_change_schedule(n, 20), env_seed=7,
                wrap_instructor=wrap)  # fmt: skip
    return learner


def test_a_teacher_who_always_speaks_leaves_the_run_as_the_thesis():
    n = 30
    runs = {}
    for mode in ("q", "models"):
        learner = SorterIFLearner(seed=3, silent_training=mode, model_check="failures")
        learner.fit(SorterEnv(), n, starts=color_change_schedule(n, 10), env_seed=7)
        runs[mode] = learner
    assert runs["models"].controller_.refits_ == runs["q"].controller_.refits_ == 1
    for k in ("steps", "return", "sources", "wrong", "confidence"):
        np.testing.assert_array_equal(runs["models"].history_[k], runs["q"].history_[k])


def test_silences_in_training_go_to_models_fitted_on_the_instructions_so_far():
    q, m = _silent_run("q"), _silent_run("models")
    src_q, src_m = q.history_["sources"], m.history_["sources"]
    # The thesis: no model decides in training; the silences are the Q-learner's.
    assert src_q[:6, kn.PI : kn.PHI + 1].sum() == 0
    # With "models", the first episode is as the thesis's (no model yet) ...
    np.testing.assert_array_equal(src_m[0], src_q[0])
    np.testing.assert_array_equal(m.history_["steps"][0], q.history_["steps"][0])
    # ... and after it the models decide at silences: refitted once per training
    # episode with new instructions, then once after the training period.
    assert src_m[1:6, kn.PI : kn.PHI + 1].sum() > 0
    assert 2 <= m.controller_.refits_ <= 7
    # Every instruction given is executed, and the models end fitted on all of them.
    ds = m.learner_.instructions_
    assert src_m[:6, kn.INSTRUCTION].sum() == len(ds)
    assert m.controller_._fitted_on == len(ds)


def test_silent_training_is_validated():
    with pytest.raises(MLNValueError, match="silent_training"):
        Algorithm2(silent_training="sometimes")
    assert SorterIFLearner().silent_training == "q"
