"""Instructors that behave like people: each wrapper's statistics against its parameters.

Tolerances: a rate measured on n draws is within 5 binomial standard deviations
of its parameter (a false alarm about once in 3.5 million runs); the late
wrapper's delay and the wrapped instructor's choices are checked exactly,
against the wrapped instructor itself run on the same draws (the oracle).
"""

import numpy as np
import pytest

from domains.solvers import transporter_value_iteration
from domains.transporter import TransporterEnv
from mlnlite.errors import MLNValueError
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.experiments import get_experiment
from mlnlite.instruct.experiments.runner import run_one
from mlnlite.instruct.human_instructors import (
    InconsistentInstructor,
    LateInstructor,
    SilentInstructor,
    human_like,
)
from mlnlite.instruct.instructors import OptimalInstructor, ScriptedInstructor

SOL = transporter_value_iteration()
N = 20000


def _base(zeta=1.0, cutoff=None):
    return OptimalInstructor(SOL.best_option, zeta=zeta, cutoff=cutoff, n_options=3)


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    return [np.array([rng.integers(3), rng.integers(16), rng.integers(16), rng.integers(2)])
            for _ in range(n)]  # fmt: skip


def _within(rate, p, n):
    assert abs(rate - p) <= 5 * np.sqrt(p * (1 - p) / n) + 1e-12, (rate, p)


@pytest.mark.parametrize("p_answer", [0.7, 0.3])
def test_silent_instructor_answers_at_its_rate_and_says_what_the_wrapped_one_says(p_answer):
    ins = SilentInstructor(_base(), p_answer=p_answer, seed=1)
    rng = np.random.default_rng(0)
    got = [ins.instruct(s, 0, k, rng) for k, s in enumerate(_states(N))]
    given = [g for g in got if g is not None]
    _within(len(given) / N, p_answer, N)
    assert all(g.option == SOL.best_option(np.array(g.state)) for g in given)
    assert {g.source for g in given} == {"silent(optimal)"}


@pytest.mark.parametrize("c", [0.8, 0.9])
def test_inconsistent_instructor_is_wrong_at_rate_one_minus_c_and_uniformly(c):
    ins = InconsistentInstructor(_base(), consistency=c, seed=2)
    rng = np.random.default_rng(0)
    states = _states(N)
    got = [ins.instruct(s, 0, k, rng) for k, s in enumerate(states)]
    assert all(g is not None for g in got)  # never silent
    best = np.array([SOL.best_option(s) for s in states])
    opts = np.array([g.option for g in got])
    wrong = opts != best
    _within(wrong.mean(), 1 - c, N)
    # a wrong option is either of the other two, alike: (best + 1) % 3 half the time
    up = (opts[wrong] - best[wrong]) % 3 == 1
    _within(up.mean(), 0.5, int(wrong.sum()))


def test_late_instructor_delivers_the_previous_decisions_instruction_exactly():
    # oracle: the wrapped instructor on the same states and the same generator draws
    base_rng, late_rng = np.random.default_rng(5), np.random.default_rng(5)
    oracle, late = _base(zeta=0.4), LateInstructor(_base(zeta=0.4))
    states = _states(600)
    episodes = [(e, k) for e in range(100) for k in range(6)]
    said = [oracle.instruct(s, e, k, base_rng) for s, (e, k) in zip(states, episodes)]
    heard = [late.instruct(s, e, k, late_rng) for s, (e, k) in zip(states, episodes)]
    for i, (e, k) in enumerate(episodes):
        if k == 0:
            assert heard[i] is None  # nothing carries over from the last episode
            continue
        before = said[i - 1]
        if before is None:
            assert heard[i] is None
        else:
            h = heard[i]
            assert h.option == before.option and (h.episode, h.decision) == (e, k)
            assert h.state == tuple(states[i].tolist())  # recorded where the learner now is
    lost = sum(said[i] is not None for i, (e, k) in enumerate(episodes) if k == 5)
    assert sum(h is not None for h in heard) == sum(s is not None for s in said) - lost


def _wrapped(kind):
    base = _base(zeta=0.3, cutoff=150)
    return {
        "silent": lambda: SilentInstructor(base, seed=3),
        "C=0.8": lambda: InconsistentInstructor(base, consistency=0.8, seed=3),
        "late": lambda: LateInstructor(base, seed=3),
        "late silent": lambda: LateInstructor(SilentInstructor(base), seed=3),
        "silent scripted": lambda: SilentInstructor(
            ScriptedInstructor([(e, e % 3, e % 3) for e in range(0, 300, 2)]), seed=3
        ),
    }[kind]()


@pytest.mark.parametrize("kind", ["silent", "C=0.8", "late", "late silent", "silent scripted"])
def test_compiled_and_python_loops_are_identical_with_every_wrapper(kind):
    fast = SMDPQLearner(seed=5).fit(TransporterEnv(), 300, instructor=_wrapped(kind))
    slow = SMDPQLearner(seed=5).fit(TransporterEnv(), 300, instructor=_wrapped(kind),
                                    compiled=False)  # fmt: skip
    for k in fast.history_:
        np.testing.assert_array_equal(fast.history_[k], slow.history_[k], err_msg=k)
    assert list(fast.instructions_) == list(slow.instructions_)


def test_compiled_loop_rates_and_schedule():
    # In the compiled loop: instructions per decision = zeta * p_answer; none after the cut-off
    n_ep, zeta = 3000, 0.5
    plain = SMDPQLearner(seed=1).fit(TransporterEnv(), n_ep, instructor=_base(zeta, cutoff=2000))
    ins = SilentInstructor(_base(zeta, cutoff=2000), p_answer=0.7, seed=4)
    L = SMDPQLearner(seed=1).fit(TransporterEnv(), n_ep, instructor=ins)
    h = L.history_
    decisions = h["steps"][:2000].sum()
    _within(h["instructions"][:2000].sum() / decisions, zeta * 0.7, int(decisions))
    assert h["instructions"][2000:].sum() == 0 and plain.history_["instructions"][2000:].sum() == 0
    assert L.instructor_ is None  # let go of at the cut-off, wrapper and wrapped alike
    # the wrapper's generator is its own: the wrapped instructor's draws are unchanged
    base_rng, rng = np.random.default_rng(9), np.random.default_rng(9)
    s = _states(500)
    a = [_base(0.5).instruct(x, 0, k, base_rng) for k, x in enumerate(s)]
    b = [SilentInstructor(_base(0.5), seed=7).instruct(x, 0, k, rng) for k, x in enumerate(s)]
    assert all(y is None or (x is not None and x.option == y.option) for x, y in zip(a, b))


def test_reseed_and_the_runner_give_each_run_its_own_stream():
    one, two = SilentInstructor(_base(), seed=1), SilentInstructor(_base(), seed=1)
    assert one.rng_.random() == two.rng_.random()
    two.reseed(2)
    assert one.rng_.random() != two.rng_.random()
    exp = get_experiment("transporter-human").with_overrides(n_runs=2, n_episodes=40)
    j = next(i for i, ls in enumerate(exp.learners) if ls.label == "IF silent")
    data = exp.to_dict()
    r0, r0b, r1 = run_one(data, j, 0), run_one(data, j, 0), run_one(data, j, 1)
    np.testing.assert_array_equal(r0["instructions"], r0b["instructions"])  # reproducible
    assert not np.array_equal(r0["return"], r1["return"])


def test_wrapper_parameters_and_schedule_are_checked_and_delegated():
    with pytest.raises(MLNValueError, match="'p_answer' parameter of SilentInstructor"):
        SilentInstructor(_base(), p_answer=1.5)
    with pytest.raises(MLNValueError, match="'consistency' parameter"):
        InconsistentInstructor(_base(), consistency=-0.1)
    with pytest.raises(MLNValueError, match="'n_options' parameter"):
        InconsistentInstructor(ScriptedInstructor([]), consistency=0.9)
    with pytest.raises(MLNValueError, match="'kind' parameter of human_like"):
        human_like(_base(), "grumpy")
    late = LateInstructor(_base(cutoff=10))
    assert late.cutoff == 10 and late.exhausted(10) and not late.exhausted(9)
    assert late.name == "late(optimal)" and human_like(late, "none") is late


@pytest.mark.parametrize("kind", ["silent", "late"])
def test_the_wrappers_run_on_the_sorter_in_both_loops_alike(kind):
    from domains.sorter import SorterEnv
    from mlnlite.instruct.sorter.controller import Algorithm2
    from mlnlite.instruct.sorter.instructors import OptimalInstructor as SorterOptimal
    from mlnlite.instruct.sorter.instructors import ScheduledPointing
    from mlnlite.instruct.sorter.learner import start_patterns

    def fit(compiled):
        env = SorterEnv()
        pointing = ScheduledPointing(SorterOptimal(env), start_patterns(env, None), cutoff=3)
        ins = human_like(pointing, kind, seed=11)
        return SMDPQLearner(seed=2).fit(env, 6, controller=Algorithm2(n_train=3),
                                        instructor=ins, compiled=compiled)  # fmt: skip

    fast, slow = fit(True), fit(False)
    for k in ("steps", "return", "src_instruction", "instructions"):
        np.testing.assert_array_equal(fast.history_[k], slow.history_[k], err_msg=k)
    assert [i.option for i in fast.instructions_] == [i.option for i in slow.instructions_]
    h = fast.history_
    given, decisions = h["instructions"][:3], h["steps"][:3]
    if kind == "late":  # the pointing at every decision, each one decision late: one lost
        np.testing.assert_array_equal(given, decisions - 1)
    else:
        assert 0 < given.sum() < decisions.sum()
    assert h["instructions"][3:].sum() == 0


def _late_learners():
    from mlnlite.instruct.arbitration import Algorithm1
    from mlnlite.instruct.peers import PolicyShaping, TamerRL

    cat = ("shape", "in_arm")
    return {
        "IF": lambda lag: Algorithm1(categorical=cat, instruction_lag=lag),
        "PS": lambda lag: PolicyShaping(instruction_lag=lag),
        "TAMER": lambda lag: TamerRL(categorical=cat, instruction_lag=lag),
    }


@pytest.mark.parametrize("who", ["IF", "PS", "TAMER"])
def test_a_learner_that_knows_its_teacher_is_late_files_each_instruction_where_it_was_meant(who):
    # Oracle: the optimal instructor's option is a function of the state it was asked in,
    # so an instruction filed under the right state names that state's optimal option.
    make = _late_learners()[who]

    def fit(lag, compiled=True):
        return SMDPQLearner(seed=4).fit(TransporterEnv(), 400, controller=make(lag),
                                        instructor=LateInstructor(_base(zeta=0.3, cutoff=300)),
                                        compiled=compiled)  # fmt: skip

    taken, filed = fit(0), fit(1)
    for L, lag in ((taken, 0), (filed, 1)):
        ds = L.instructions_
        n = len(ds)
        assert n > 100 and (ds.decisions[:n] >= 1).all()  # a late word never comes at k = 0
        right = [ds.options[i] == SOL.best_option(ds.states[i]) for i in range(n)]
        if lag:
            assert all(right)
        else:
            assert np.mean(right) < 0.9  # recorded where the learner then was: often wrong
    slow = fit(1, compiled=False)
    for k in filed.history_:
        np.testing.assert_array_equal(filed.history_[k], slow.history_[k], err_msg=k)
    np.testing.assert_array_equal(filed.instructions_.states[: len(filed.instructions_)],
                                  slow.instructions_.states[: len(slow.instructions_)])  # fmt: skip


def test_an_instruction_with_no_earlier_state_in_its_episode_is_left_out_of_the_model():
    from mlnlite.instruct.arbitration import attribute_late, late_attribution

    env = TransporterEnv()
    lag = late_attribution(1, "test", env)
    ds_s = np.zeros((3, 4), dtype=np.int64)
    ds_o = np.array([2, 1, 0])
    s0, s1 = np.array([0, 3, 0, 0]), np.array([0, 3, 2, 1])
    assert attribute_late(lag, s0, 10, 0, 0, 2, ds_s, ds_o, 1) == -1  # k = 0: nothing before
    assert ds_o[0] == -1
    assert attribute_late(lag, s1, 11, 0, 1, 1, ds_s, ds_o, 2) == 10  # filed under s0
    np.testing.assert_array_equal(ds_s[1], s0)
    assert attribute_late(lag, s0, 10, 1, 1, 0, ds_s, ds_o, 3) == -1  # s1 was episode 0's
    with pytest.raises(MLNValueError, match="'instruction_lag' parameter"):
        late_attribution(-1, "Algorithm1", env)
