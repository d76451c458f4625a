"""One Algorithm 2: the controller on the core loop is what the experiments, the robot and
the Python path run.

* Pinned figures: the Sorter's compiled Algorithm 2 as it was before the two
  implementations were merged (the standalone kernel ``run_if_episodes`` of
  ``SorterIFLearner``, main at 9100969), per episode and per source, for
  every option (eq. 4.1, softmax, calibrated, asking with refits, one model
  only, random starts). The one implementation reproduces them exactly. The
  intended differences, not pinned: a noisy instructor's wrong options are now
  drawn from the instructor's own generator (they were drawn from the
  learner's), and the Python path (the robot) now has asking, refits, the
  reward-aware reliability, and a truncated episode's last reduced-space
  update bootstrapped in its own episode (it was carried into the next).
* The abstract Sorter in the compiled loop and the robot's perceived-state path
  (``robot.loop.PointingInstructor`` in the Python loop, an env that perceives
  exactly) make the same decisions with the same seed.
"""

import numpy as np
import pytest

from domains.solvers import SorterPolicy
from domains.sorter import SorterEnv, color_change_schedule, reachable_states
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.instructors import OptimalInstructor as CoreOptimal
from mlnlite.instruct.sorter import SorterIFLearner
from mlnlite.instruct.sorter.controller import Algorithm2
from mlnlite.instruct.sorter.instructors import OptimalInstructor, ScheduledPointing
from mlnlite.instruct.sorter.learner import start_patterns

# (learner keywords, env keywords, episodes, colour-change schedule)
CASES = {
    "exp1-if": (dict(seed=3), dict(), 60, True),
    "exp1-calibrated": (dict(seed=2, confidence="calibrated"), dict(), 40, True),
    "exp1-softmax": (dict(seed=5, confidence="softmax"), dict(), 30, False),
    "ask-refit": (
        dict(seed=4, n_train=2, ask_threshold=0.5, ask_budget=12, refit_every=3),
        dict(),
        12,
        False,
    ),
    "phi-only": (dict(seed=7, models=("phi",), confidence="calibrated"), dict(), 20, False),
    "random-start": (
        dict(seed=1, n_train=3),
        dict(random_start=True, draw_colors=2, n_colors=3),
        25,
        False,
    ),
}
# What SorterIFLearner gave for CASES before the merge (main at 9100969).
# Per case: the steps of every episode (run-length: "11x6" is six 11s), then
# "sources | wrong drops | return | confidence sums | instructions, asked, refits".
# fmt: off
PINNED = {
    "exp1-if": (
        "11x6 13 11 15 11x31 12 11x19",
        "66 540 31 28 2 | 0 | 8513.0 | 48.622623 46.222301 37.656979 | 66 0 1",
    ),
    "exp1-calibrated": (
        "11x8 14 11x2 12 11x6 12x2 11x12 12 11 13 11x5",
        "66 301 11 64 7 | 0 | 5671.0 | 19.492958 13.866868 12.423646 | 66 0 1",
    ),
    "exp1-softmax": (
        "11x6 13 15 13 11x21",
        "66 235 26 10 1 | 0 | 4252.0 | 21.291551 14.849119 13.724025 | 66 0 1",
    ),
    "ask-refit": (
        "11x12",
        "32 100 0 0 0 | 0 | 1704.0 | 9.086199 6.594545 6.594545 | 32 10 4",
    ),
    "phi-only": (
        "11x6 32 28 56 28 53 17 29 16 19 13 17 27 22 13",
        "66 0 27 307 36 | 1 | 2524.0 | -14.0 2.941577 4.195021 | 66 0 1",
    ),
    "random-start": (
        "11x3 12 21 12 19 16 13 14 12 22 12x2 11 13 11 16 17 16 26 16 12 13 12",
        "33 165 44 110 9 | 5 | 2964.0 | 11.593297 6.332346 0.259101 | 33 0 1",
    ),
}
# fmt: on


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_one_algorithm_2_reproduces_the_former_compiled_learner(name):
    lk, ek, n, cc = CASES[name]
    starts = color_change_schedule(n, 20) if cc else None
    # Pinned with the hand-written templates (the default before learned structure).
    # The thesis's Algorithm 2: no model check (the default since session 10).
    learner = SorterIFLearner(structure="templates", model_check="none", **lk).fit(
        SorterEnv(**ek), n, starts=starts
    )
    h = learner.history_
    rle, rest = PINNED[name]
    steps = []
    for run in rle.split():
        value, _, times = run.partition("x")
        steps += [int(value)] * int(times or 1)
    sources, wrong, ret, conf, counts = (part.split() for part in rest.split("|"))
    assert h["steps"].astype(int).tolist() == steps
    assert h["sources"].sum(0).tolist() == [int(v) for v in sources]
    assert int(h["wrong"].sum()) == int(wrong[0])
    assert float(h["return"].sum()) == pytest.approx(float(ret[0]), abs=1e-6)
    np.testing.assert_allclose(h["confidence"].sum(0), [float(v) for v in conf], atol=1e-5)
    assert [len(learner.instructions_), learner.n_asked_, learner.refits_] == [
        int(v) for v in counts
    ]


class PerceivedSorter:
    """The robot env's interface without the simulator: it perceives the abstract state
    exactly and reads every gesture as meant (what ``robot.loop`` needs of it)."""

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


@pytest.mark.parametrize("ties", ["q", "models"])
def test_the_abstract_sorter_and_the_robots_perceived_state_path_decide_alike(ties):
    pytest.importorskip("gymnasium")
    from robot.loop import PointingInstructor as RobotPointing

    n_train, n_ep, seed = 2, 12, 5
    env = SorterEnv()
    patterns = start_patterns(env, None)
    ctl = Algorithm2(n_train=n_train, ties=ties, ask_threshold=0.3, ask_budget=4)
    fast = SMDPQLearner(seed=seed).fit(
        env, n_ep, controller=ctl,
        instructor=ScheduledPointing(OptimalInstructor(env), patterns, cutoff=n_train),
    )  # fmt: skip
    robot_env = PerceivedSorter(SorterEnv())
    inner = CoreOptimal(SorterPolicy(robot_env.abstract).policy, zeta=1.0, cutoff=n_train,
                        n_options=8)  # fmt: skip
    rctl = Algorithm2(n_train=n_train, ties=ties, ask_threshold=0.3, ask_budget=4)
    slow = SMDPQLearner(seed=seed).fit(
        robot_env, n_ep, controller=rctl, instructor=RobotPointing(robot_env, inner)
    )
    for k in ("steps", "return", "src_instruction", "src_pi", "src_phi", "src_q", "src_explore",
              "wrong", "conf_pi", "conf_phi", "conf_q"):  # fmt: skip
        np.testing.assert_allclose(slow.history_[k], fast.history_[k], atol=1e-12, err_msg=k)
    assert [i.option for i in slow.instructions_] == [i.option for i in fast.instructions_]
    for s in reachable_states(patterns[0]):
        np.testing.assert_allclose(slow.q_values(s), fast.q_values(s), atol=1e-12)
    for a, b in zip(rctl.q_reduced_, ctl.q_reduced_, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_array_equal(rctl.reliability_, ctl.reliability_)
    assert fast.history_["src_pi"][n_train:].sum() > 0  # the models did choose


def test_every_sorter_learner_runs_the_one_controller():
    learner = SorterIFLearner(n_train=2, seed=0).fit(SorterEnv(), 4)
    assert isinstance(learner.controller_, Algorithm2)
    assert isinstance(learner.learner_, SMDPQLearner)
