"""Oracles out of reach: an instructor answers only within its schedule, and a learner
never reads it (nor keeps it) after its instructed episodes."""

import gc
import weakref

import numba
import numpy as np
import pytest

from domains.solvers import transporter_value_iteration
from domains.sorter import SorterEnv
from domains.transporter import TransporterEnv
from mlnlite.instruct import OptimalInstructor, SMDPQLearner
from mlnlite.instruct.arbitration import Algorithm1
from mlnlite.instruct.control import FollowInstructions
from mlnlite.instruct.instructors import PolicyInstructor
from mlnlite.instruct.sorter import SorterIFLearner
from mlnlite.instruct.sorter.instructors import OptimalInstructor as SorterOptimal
from mlnlite.instruct.sorter.instructors import ScheduledPointing


@numba.njit(cache=True)
def _leaky_instruct(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
    # Answers whenever it is called (no cut-off of its own) and logs the episode.
    table, log = ins
    log[ep] += 1
    return table[key]


class LeakyOracle:
    """An optimal table that would answer in any episode: only the learner's guard stops it."""

    name = "leaky"

    def __init__(self, policy, cutoff, n_episodes):
        self.policy, self.cutoff = policy, cutoff
        self.log = np.zeros(n_episodes, dtype=np.int64)
        self.py_log: list[int] = []

    def exhausted(self, episode):
        return episode >= self.cutoff

    def instruct(self, obs, episode, decision, rng, asked=False):
        from mlnlite.instruct.instructions import Instruction

        self.py_log.append(episode)
        return Instruction(self.name, episode, decision, tuple(np.asarray(obs).tolist()),
                           int(self.policy(obs)))  # fmt: skip

    def compiled(self, space):
        from mlnlite.instruct.instructors import tabulate_policy

        return _leaky_instruct, (tabulate_policy(space, self.policy), self.log)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_learner_never_reads_the_oracle_after_its_instructed_episodes(compiled):
    sol = transporter_value_iteration()
    n_ep, cutoff = 30, 7
    oracle = LeakyOracle(sol.best_option, cutoff, n_ep)
    learner = SMDPQLearner(seed=0).fit(
        TransporterEnv(), n_ep, controller=Algorithm1(categorical=("shape", "in_arm")),
        instructor=oracle, compiled=compiled,
    )  # fmt: skip
    reads = oracle.log if compiled else np.bincount(oracle.py_log, minlength=n_ep)
    assert reads[:cutoff].min() > 0 and reads[cutoff:].sum() == 0
    assert max(i.episode for i in learner.instructions_) == cutoff - 1
    # ... and it keeps no reference to it: the oracle is gone once the caller drops it.
    ref = weakref.ref(oracle)
    del oracle
    gc.collect()
    assert ref() is None and learner.instructor_ is None
    learner.partial_fit(TransporterEnv(), 3)  # nothing to ask any more: still runs
    assert learner.history_["instructions"][cutoff:].sum() == 0


def test_the_sorter_instructor_answers_only_within_its_cutoff_and_asked_budget():
    env = SorterEnv()
    ins = ScheduledPointing(SorterOptimal(env), [env.start_colors], cutoff=1, ask_budget=2)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    assert ins.instruct(obs, 0, 0, rng) is not None and not ins.exhausted(1)
    assert ins.instruct(obs, 1, 0, rng) is None  # past the cut-off, not asked
    assert ins.instruct(obs, 1, 1, rng, asked=True) is not None
    assert ins.instruct(obs, 2, 0, rng, asked=True) is not None
    assert ins.exhausted(2)
    assert ins.instruct(obs, 2, 1, rng, asked=True) is None  # the budget is spent


def test_the_sorter_learner_lets_go_of_its_instructor():
    env = SorterEnv()
    learner = SorterIFLearner(n_train=2, ask_threshold=1.0, ask_budget=3, seed=1).fit(env, 6)
    assert learner.n_asked_ == 3
    assert learner.learner_.instructor_ is None  # released when the budget was spent
    assert all(i.episode < 2 or i.episode >= 2 for i in learner.instructions_)
    late = [i for i in learner.instructions_ if i.episode >= 2]
    assert len(late) == 3  # only the asked-for ones after the training period


def test_an_optimal_instructor_says_when_it_is_exhausted():
    sol = transporter_value_iteration()
    ins = OptimalInstructor(sol.best_option, zeta=1.0, cutoff=3, n_options=3)
    assert not ins.exhausted(2) and ins.exhausted(3)
    assert not OptimalInstructor(sol.best_option, zeta=1.0, n_options=3).exhausted(10**6)


@numba.njit(cache=True)
def _ask_always(cs, obs, key, row, q, n, mean, var, ds_s, ds_o, ds_n, ep, k):  # type: ignore[no-untyped-def]
    return True


class AskAlways(FollowInstructions):
    """Follows instructions and asks for help at every decision point."""

    def compiled(self):
        c = super().compiled()
        return c._replace(ask=_ask_always)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_request_budget_bounds_the_answers_and_then_the_instructor_is_let_go(compiled):
    sol = transporter_value_iteration()
    ins = PolicyInstructor(sol.best_option, zeta=0.0, ask_budget=5, n_options=3)
    learner = SMDPQLearner(seed=1).fit(
        TransporterEnv(), 6, controller=AskAlways(), instructor=ins, compiled=compiled
    )
    assert len(learner.instructions_) == 5 and ins.exhausted(0)
    assert learner.history_["requests"].sum() == learner.history_["steps"].sum()
    assert learner.instructor_ is None
