"""Algorithm 2 with ``model_check="failures"``: a model's failed choices go to the rewards.

Each branch against an independent oracle: the struck-off test against a
brute-force "is a struck option among the exact maxima", the failure record
against a brute-force cycle search over a random trail, the arbitration against
the same kernel without the check (nothing struck: the same choice), and whole
runs: with a clean teacher nothing is struck and the run is bit-identical to
the thesis's Algorithm 2; with the oblivious teacher every struck option failed
by the definition (checked by stepping the domain), the learned models no
longer loop, and the robot's Python path decides as the compiled one.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import DROP, SorterEnv, color_change_schedule, relational_key
from mlnlite.errors import MLNValueError
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.controller import Algorithm2
from mlnlite.instruct.sorter.instructors import ObliviousInstructor
from mlnlite.instruct.sorter.learner import SorterIFLearner

ACTION_REWARD = -1.0


# ------------------------------------------------------------------ struck_off
@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from([0.0, 0.25, 0.5, 1.0]), min_size=8, max_size=8),
    st.integers(0, 255),
)
def test_struck_off_is_a_struck_option_among_the_exact_maxima(values, mask):
    v = np.array(values)
    top = [a for a in range(8) if v[a] == v.max()]
    assert kn.struck_off(v, mask) == any((mask >> a) & 1 for a in top)


# --------------------------------------------------------------- record_failure
def _state(loc, carry, inb, cols):
    return np.array([loc, carry, *inb, *cols], dtype=np.int64)


_COLS = (0, 1, 2, 1, 2, 0)
# A handful of distinct states of one colouring (distinct relational keys).
_POOL = [_state(loc, c, (0, 0, 0), _COLS) for loc in range(6) for c in (0, 1)]


def _oracle(trail, prev, a, src, reward, obs, term):
    """Brute force: the (key, option) pairs the rule strikes."""
    out = set()
    if src in (kn.PI, kn.PHI) and reward < ACTION_REWARD:
        out.add((relational_key(prev), a))
    if term or not trail:
        return out
    rk = relational_key(obs)
    visits = [j for j, (k, _o, _d) in enumerate(trail) if k == rk]
    if not visits:
        return out
    cycle = trail[visits[-1] :]
    if any(d for _k, _o, d in cycle):
        return out
    return out | {(k, o) for k, o, _d in cycle if o >= 0}


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, len(_POOL) - 1),
            st.integers(0, 7),
            st.sampled_from([kn.PI, kn.PHI, kn.QLEARNER, kn.EXPLORE, kn.INSTRUCTION]),
            st.booleans(),
        ),
        min_size=1,
        max_size=12,
    ),
    st.integers(0, len(_POOL) - 1),
    st.sampled_from([ACTION_REWARD, -50.0, 50.0]),
    st.booleans(),
)
def test_record_failure_strikes_what_a_brute_force_cycle_search_finds(steps, nxt, reward, term):
    trail_arr = np.zeros((3, 20), dtype=np.int64)
    n = 0
    trail = []
    for i, a, src, tie in steps:
        rk = relational_key(_POOL[i])
        n = kn.record_choice(trail_arr, n, rk, a, src, tie)
        drawn = tie or src in (kn.EXPLORE, kn.INSTRUCTION)
        trail.append((rk, a if src in (kn.PI, kn.PHI) else -1, drawn))
    prev_i, a, src, _ = steps[-1]
    prev, obs = _POOL[prev_i], _POOL[nxt]
    veto = qk.new_index()
    kn.record_failure(veto, trail_arr, n, prev, a, src, reward, obs, term, ACTION_REWARD)
    got = {(k, b) for k, m in veto.items() for b in range(8) if (m >> b) & 1}
    assert got == _oracle(trail, prev, a, src, reward, obs, term)


def test_a_model_option_that_leaves_the_state_unchanged_is_a_cycle_of_one():
    s = _state(1, 1, (0, 0, 0), _COLS)  # carrying O1 at O2: a Drop does nothing
    trail = np.zeros((3, 4), dtype=np.int64)
    n = kn.record_choice(trail, 0, relational_key(s), DROP, kn.PI, False)
    veto = qk.new_index()
    assert kn.record_failure(veto, trail, n, s, DROP, kn.PI, -1.0, s.copy(), False, -1.0) == 1
    assert dict(veto) == {relational_key(s): 1 << DROP}
    # The same no-op drawn at random (a tie) or explored is not the model's failure.
    trail[2, 0] = 1
    veto = qk.new_index()
    assert kn.record_failure(veto, trail, n, s, DROP, kn.PI, -1.0, s.copy(), False, -1.0) == 0


# ------------------------------------------------------------ the arbitration
def _confidences(state, pi_row, qp_row, q_row, check, veto):
    cfg = np.zeros(kn.CFG_SIZE)
    cfg[kn.C_EPS], cfg[kn.C_TEMP], cfg[kn.C_SCALE] = 0.07, 5.0, 10.0
    cfg[kn.C_USE_PI] = cfg[kn.C_USE_PHI] = 1.0
    cfg[kn.C_NCOL], cfg[kn.C_CHECK] = 8, float(check)
    mi = qk.new_index()
    mi[relational_key(state)] = 0
    q = np.array([q_row], dtype=np.float64)
    qn = np.ones((1, 8), dtype=np.int64)
    qp = np.tile(np.array(qp_row, dtype=np.float64), (6 * 6 * 4 * 8 * 2, 1))
    qpn = np.ones(qp.shape, dtype=np.int64)
    att = np.zeros((1, 6))
    att[0, 3] = 1.0
    confs = np.empty(3)
    src, _x, _row = kn.confidences(state, cfg, 0, q, qn, q.copy(), np.zeros_like(q), qp, qpn,
                                   qp.copy(), np.zeros_like(qp), mi, np.array([pi_row]), att,
                                   np.zeros((2, 8, 2)), confs, veto)  # fmt: skip
    return src, confs.copy()


_PROBS = st.lists(st.sampled_from([0.0, 0.1, 0.3, 0.6]), min_size=8, max_size=8)
_QS = st.lists(st.sampled_from([-2.0, 0.0, 1.0, 5.0]), min_size=8, max_size=8)


@settings(max_examples=150, deadline=None)
@given(_PROBS, _QS, _QS, st.integers(0, 255))
def test_the_check_changes_the_choice_only_where_a_model_top_option_is_struck(pi, qp, q, mask):
    state = _state(3, 1, (0, 0, 0), _COLS)
    pi_row = np.array(pi) / max(sum(pi), 1e-9)
    plain_src, plain = _confidences(state, pi_row, qp, q, False, qk.new_index())
    # With nothing struck the check changes nothing.
    src0, c0 = _confidences(state, pi_row, qp, q, True, qk.new_index())
    assert src0 == plain_src
    np.testing.assert_array_equal(c0, plain)
    veto = qk.new_index()
    veto[relational_key(state)] = mask
    src, c = _confidences(state, pi_row, qp, q, True, veto)
    pi_out = kn.struck_off(pi_row, mask)
    phi_out = kn.struck_off(np.array(qp, dtype=np.float64), mask)
    if pi_out or phi_out:
        assert src == kn.RELATIONAL
        assert (c[0] == -1.0) == pi_out and (c[1] == -1.0) == phi_out
    else:
        assert src == plain_src
        np.testing.assert_array_equal(c, plain)


def test_model_check_is_validated():
    with pytest.raises(MLNValueError, match="model_check"):
        Algorithm2(model_check="sometimes")


# ------------------------------------------------------------------- whole runs
def _exp1(n, block):
    return color_change_schedule(n, block)


def test_with_a_clean_teacher_nothing_is_struck_and_the_run_is_unchanged():
    n = 40
    runs = {}
    for check in ("none", "failures"):
        learner = SorterIFLearner(seed=3, model_check=check)
        learner.fit(SorterEnv(), n, starts=_exp1(n, 10), env_seed=7)
        runs[check] = learner
    assert len(runs["failures"].struck_off_) == 0
    for k in ("steps", "return", "sources", "wrong", "confidence"):
        np.testing.assert_array_equal(runs["failures"].history_[k], runs["none"].history_[k])


def _failed(state, a, env):
    """Oracle: option ``a`` at ``state`` is punished or changes nothing (stepping the domain)."""
    env.reset(seed=0)
    full = env.state
    full[: len(state)] = state
    env.set_state(full)
    nxt, r, _term, _trunc, _ = env.step(a)
    return r < ACTION_REWARD or np.array_equal(np.asarray(nxt), state)


def test_with_the_oblivious_teacher_the_failures_are_struck_and_the_loops_end():
    n, block = 120, 40
    env = SorterEnv()
    runs = {}
    for check in ("none", "failures"):
        learner = SorterIFLearner(seed=1, model_check=check)
        learner.fit(env, n, instructor=ObliviousInstructor(env), starts=_exp1(n, block),
                    env_seed=2)  # fmt: skip
        runs[check] = learner
    checked = runs["failures"]
    # The thesis's arbitration follows the learned (wrong) models into loops.
    assert runs["none"].history_["steps"][-block:].mean() > 50
    assert checked.history_["steps"][-block:].mean() < 20
    assert len(checked.struck_off_) > 0
    # The one-step failures (a wrong drop, an option that changes nothing) are among
    # the struck options, by the domain's own step; the rest closed longer cycles.
    from domains.sorter import reachable_states

    states = {relational_key(s): s for s in reachable_states((0, 1, 2, 1, 2, 0))}
    struck = [(states[k], a) for k, m in checked.struck_off_.items() for a in range(8)
              if (m >> a) & 1]  # fmt: skip
    assert any(_failed(s, a, env) for s, a in struck)
    # The greedy decision never gives a struck option to a model.
    for s, _a in struck:
        _opt, src, _conf = checked.decide(s)
        assert src not in ("pi", "phi")


class PerceivedSorter:
    """The robot env's interface without the simulator (as tests/instruct/test_algorithm2_one)."""

    def __init__(self, abstract: SorterEnv) -> None:
        self.abstract = abstract
        self.unwrapped = self
        self.observation_space = abstract.observation_space
        self.action_space = abstract.action_space
        self.gamma = abstract.gamma
        self.max_steps = abstract.kernels.max_steps

    def reset(self, seed=None):
        return self.abstract.reset(seed=seed)

    def step(self, a):
        return self.abstract.step(a)

    def point(self, entity):
        return entity, None


def test_the_robots_perceived_path_decides_as_the_abstract_sorter_with_the_check():
    pytest.importorskip("gymnasium")
    from mlnlite.instruct import SMDPQLearner
    from mlnlite.instruct.instructors import OptimalInstructor as CoreOptimal
    from mlnlite.instruct.sorter.instructors import ScheduledPointing
    from mlnlite.instruct.sorter.learner import start_patterns
    from robot.loop import PointingInstructor as RobotPointing

    n_train, n_ep, seed = 2, 14, 5
    env = SorterEnv()
    patterns = start_patterns(env, None)
    ctl = Algorithm2(n_train=n_train, model_check="failures")
    oblivious = ObliviousInstructor(env)
    fast = SMDPQLearner(seed=seed).fit(
        env, n_ep, controller=ctl,
        instructor=ScheduledPointing(oblivious, patterns, cutoff=n_train),
    )  # fmt: skip
    robot_env = PerceivedSorter(SorterEnv())
    inner = CoreOptimal(ObliviousInstructor(robot_env.abstract).option, zeta=1.0,
                        cutoff=n_train, n_options=8)  # fmt: skip
    rctl = Algorithm2(n_train=n_train, model_check="failures")
    slow = SMDPQLearner(seed=seed).fit(
        robot_env, n_ep, controller=rctl, instructor=RobotPointing(robot_env, inner)
    )
    for k in ("steps", "return", "src_pi", "src_phi", "src_q", "src_explore", "wrong"):
        np.testing.assert_allclose(slow.history_[k], fast.history_[k], atol=1e-12, err_msg=k)
    assert dict(rctl.struck_off_) == dict(ctl.struck_off_)
    assert len(ctl.struck_off_) > 0  # the check did fire
