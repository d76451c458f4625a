"""The loop: pointing gives the framework's Instructions; the CLI runs headless and saves frames."""

import numpy as np
import pytest

from domains.sorter import DROP, PICKUP, SorterEnv
from mlnlite.cli import main
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.instructors import Instructor
from robot.loop import (
    PointingInstructor,
    SorterPolicy,
    gesture_for_option,
    make_instructor,
    phi_reading,
    pi_reading,
)
from robot.scene import N_COLORS


def test_readings_of_a_gesture():
    obs = np.array([0, 0, 0, 0, 0, 1, 2, 3, 1, 2, 3])
    assert pi_reading(obs, 4) == 2 + 4  # Goto(B2)
    assert pi_reading(obs, 0) == PICKUP  # pointing at the object the robot is at
    obs[0] = 5
    assert pi_reading(obs, 5) == DROP
    # Every Goto elsewhere, and the act that fits where the robot is, can be pointed at.
    for at in range(6):
        obs[0] = at
        acts = [a for a in range(2, 8) if a - 2 != at] + [PICKUP if at < 3 else DROP]
        for a in acts:
            assert pi_reading(obs, gesture_for_option(obs, a)) == a
    assert phi_reading(1) == ("botat", "carrying", "color_O2", "inBasket_O2")
    assert phi_reading(3) == ("botat", "carrying", "color_B1")


def test_sorter_policy_is_the_optimum():
    env = SorterEnv(n_colors=N_COLORS)
    obs, _ = env.reset(seed=0)
    policy = SorterPolicy(env)
    total = 0.0
    for _ in range(11):
        obs, r, term, _, _ = env.step(policy(obs))
        total += r
    assert term and total == 150 - 8


class _FakeEnv:
    """Stands in for the robot env: the robot reads exactly what was pointed at."""

    def __init__(self):
        self.abstract = SorterEnv(n_colors=N_COLORS)
        self.unwrapped = self
        self.pointed = []

    def point(self, entity):
        self.pointed.append(entity)
        return entity, None


@pytest.mark.parametrize("kind", ["optimal", "noisy", "oblivious"])
def test_pointing_instructor_gives_core_instructions_with_both_readings(kind):
    env = _FakeEnv()
    inner = make_instructor(kind, env, zeta=1.0)
    pointing = PointingInstructor(env, inner)
    assert isinstance(pointing, Instructor)
    obs, _ = env.abstract.reset(seed=1)
    ins = pointing.instruct(obs, 0, 0, np.random.default_rng(0))
    assert isinstance(ins, Instruction)
    assert ins.is_pi and ins.is_phi
    meant = inner.instruct(obs, 0, 0, np.random.default_rng(0)).option
    assert ins.option == meant  # what was read is what was meant (the fake reads exactly)
    assert ins.projection == phi_reading(env.pointed[-1])
    env.abstract.projection(list(ins.projection))  # names the env's features


def test_bad_instructor_name():
    from mlnlite.errors import MLNValueError

    with pytest.raises(MLNValueError, match="instructor"):
        make_instructor("lazy", _FakeEnv())


def test_cli_runs_an_episode_headless_and_saves_frames(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["robot", "run", "--episodes", "1", "--seed", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "episodes: 1, solved: 1" in text
    assert "read as another thing than meant: 0" in text
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "ep00_scan1_camera.png" in pngs and len(pngs) == 3 + 11
    from PIL import Image

    gif = Image.open(out / "run.gif")
    assert gif.n_frames > 20


def test_cli_refuses_bad_arguments(capsys):
    assert main(["robot", "run", "--max-steps", "3"]) == 1
    assert "--max-steps" in capsys.readouterr().err
    assert main(["robot", "run", "--instructor", "person"]) == 1
    assert "--gui" in capsys.readouterr().err


def test_gui_without_a_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["robot", "run", "--gui"]) == 1
    assert "needs a display" in capsys.readouterr().err


def test_the_engine_does_not_import_the_robot():
    import subprocess
    import sys

    code = (
        "import sys, mlnlite, mlnlite.cli; mlnlite.cli.build_parser(); "
        "bad = [m for m in ('robot', 'pybullet', 'open3d') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_algorithm2_runs_on_the_robot_and_its_models_choose_after_training():
    """One instructed episode trains the MLN models; in the uninstructed one they choose.

    With the calibrated confidence: under eq. 4.1 (``egreedy``) a pi-MLN learned
    from one episode ties between the two objects left after the first drop and
    hands those decisions to a Q-learner that has hardly learned anything yet.
    """
    from mlnlite.instruct.sorter import _kernels as kn
    from robot.loop import run

    res = run(
        episodes=2,
        seed=2,
        out_dir=None,
        learner="if",
        train_episodes=1,
        confidence="calibrated",
        max_steps=20,
    )
    first, second = res["episodes"]
    assert first.solved and second.solved
    # Learned structure is the default, but no two objects share a colour in this
    # one training episode, so the robot's rule takes the templates, and says so
    # (robot.loop.learned_drop_warning; bench/RESULTS.md, session 6).
    assert res["models_used"] == ["templates"]
    assert "no two objects share a colour" in res["model_warning"]
    src = res["model_sources"]
    assert src[0][kn.INSTRUCTION] == first.options  # training: every option was pointed at
    assert len(res["pointing"]) == first.options  # ... and no gesture after training
    assert src[1][kn.INSTRUCTION] == 0
    assert src[1][kn.PI] + src[1][kn.PHI] > src[1][kn.QLEARNER] + src[1][kn.EXPLORE]
    assert res["history"]["src_model"][1] == src[1][kn.PI] + src[1][kn.PHI]
    assert res["history"]["src_instruction"][1] == 0
    assert second.options <= 12  # optimum 11


def test_a_person_is_asked_only_before_the_cutoff():
    env = _FakeEnv()
    asked = []

    def person(obs):
        asked.append(tuple(obs))
        return 4

    pointing = PointingInstructor(env, person=person, cutoff=2)
    obs, _ = env.abstract.reset(seed=1)
    rng = np.random.default_rng(0)
    for episode in range(4):
        ins = pointing.instruct(obs, episode, 0, rng)
        assert (ins is not None) == (episode < 2)
    assert len(asked) == 2 and env.pointed == [4, 4]
    no_cutoff = PointingInstructor(env, person=person)
    assert no_cutoff.instruct(obs, 99, 0, rng) is not None
    from mlnlite.errors import MLNValueError

    with pytest.raises(MLNValueError, match="cutoff"):
        PointingInstructor(env, make_instructor("optimal", env), cutoff=1)


def _optimal_person(calls):
    policy = SorterPolicy(SorterEnv(n_colors=N_COLORS))

    def person(obs):
        calls.append(len(calls))
        return gesture_for_option(obs, policy(obs))

    return person


def test_eq_4_1_on_the_robot_is_optimal_after_one_instructed_episode_when_models_win_ties():
    """Seed 2, random colours: with ``ties="q"`` this episode did not finish in 20 options.

    The thesis's confidence (eq. 4.1 over an epsilon-greedy Q-learner); the person
    (scripted: points at what the optimal policy means) is asked only in episode 0,
    because ``cutoff`` is 1, and the robot reads every gesture.
    """
    from mlnlite.instruct.sorter import _kernels as kn
    from robot.loop import run

    calls = []
    res = run(
        episodes=2, seed=2, out_dir=None, learner="if", train_episodes=1,
        confidence="egreedy", ties="models", instructor="person",
        person=_optimal_person(calls), cutoff=1, max_steps=20,
    )  # fmt: skip
    first, second = res["episodes"]
    assert first.solved and first.options == 11 and len(calls) == 11
    assert [r["episode"] for r in res["pointing"]] == [0] * 11
    assert res["pointing_errors"] == 0
    assert second.solved and second.options == 11 and second.return_ == 142
    src = res["model_sources"][1]
    assert src[kn.INSTRUCTION] == 0 and src[kn.PI] + src[kn.PHI] == 11


def test_the_robot_cli_takes_the_tie_rule(capsys):
    from mlnlite.cli import build_parser

    with pytest.raises(SystemExit):
        main(["robot", "run", "--ties", "coin"])
    assert "--ties" in capsys.readouterr().err

    args = build_parser().parse_args(["robot", "run", "--learner", "if", "--ties", "models"])
    assert args.ties == "models" and args.out is None


def test_the_robot_cli_passes_the_clause_source_to_algorithm_2(monkeypatch, tmp_path):
    import robot.loop
    from mlnlite.instruct.sorter import controller

    class BuiltError(Exception):
        pass

    seen = {}

    def spy(**kw):  # stands in for Algorithm2: record its keywords, stop the run
        seen.update(kw)
        raise BuiltError

    monkeypatch.setattr(controller, "Algorithm2", spy)
    with pytest.raises(BuiltError):
        robot.loop.run(episodes=1, seed=0, out_dir=None, learner="if", structure="templates")
    assert seen["structure"] == "templates"

    def no_episodes(**kw):
        seen["cli"] = kw["structure"]
        raise BuiltError

    monkeypatch.setattr(robot.loop, "run", no_episodes)
    with pytest.raises(BuiltError):
        main(["robot", "run", "--learner", "if", "--out", str(tmp_path)])
    assert seen["cli"] == "learned"  # the default: clauses found by structure learning


def test_learned_drop_warning_reads_the_instructed_states():
    from robot.loop import learned_drop_warning

    distinct = np.array([0, 0, 0, 0, 0, 1, 2, 3, 1, 2, 3])
    shared = np.array([0, 0, 0, 0, 0, 1, 1, 3, 1, 2, 3])
    assert "templates" in learned_drop_warning([distinct, distinct])
    assert learned_drop_warning([distinct, shared]) is None
    assert learned_drop_warning([]) is not None  # no instruction shows a shared colour


def test_the_robot_cli_prints_the_model_warning(monkeypatch, capsys, tmp_path):
    import robot.loop

    def fake_run(**kw):
        return {"episodes": [], "model_sources": None, "pointing": [], "pointing_errors": 0,
                "saved": None, "model_warning": "warning: known limitation"}

    monkeypatch.setattr(robot.loop, "run", fake_run)
    assert main(["robot", "run", "--learner", "if", "--out", str(tmp_path)]) == 0
    assert "warning: known limitation" in capsys.readouterr().out


def test_learned_structure_on_the_robot_from_one_episode_with_a_shared_colour():
    """Seed 0's first episode has two objects of one colour (O2, O3): the clauses are learned.

    Measured: the second episode is then solved in 11 options, every decision the pi-model's.
    """
    from mlnlite.instruct.sorter import _kernels as kn
    from robot.loop import run

    res = run(
        episodes=2, seed=0, out_dir=None, learner="if", train_episodes=1,
        confidence="calibrated", max_steps=20,
    )  # fmt: skip
    first, second = res["episodes"]
    assert res["models_used"] == ["learned"] and res["model_warning"] is None
    assert first.solved and second.solved and second.options <= 12
    assert res["model_sources"][1][kn.INSTRUCTION] == 0
