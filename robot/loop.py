"""The whole loop on the robot: a person points, the robot reads, a learner learns and acts.

* :class:`SorterPolicy` -- the abstract Sorter's optimal option at any state (value
  iteration over the states reachable from it, :func:`domains.solvers.sorter.sorter_optimum`),
  which the framework's instructors answer from.
* :func:`make_instructor` -- the framework's optimal, noisy or oblivious instructor
  (:mod:`mlnlite.instruct.instructors`) over that policy.
* :class:`PointingInstructor` -- the framework's ``Instructor`` protocol on the
  robot: the inner instructor decides which option it means, the person points
  at the thing that option is about, the robot reads the gesture from the
  tracked skeleton, and the instruction it hands the learner carries both
  readings of what the *robot read* -- pi: the option, Phi: attend to the thing.
* :class:`robot.window.KeyboardPerson` -- in a pybullet window, a person chooses
  what to point at with the keys 1-6 (O1..O3, B1..B3) or a click on the thing; 0
  or Enter gives no instruction.
* :class:`Recorder` -- keeps overview frames and the robot's camera images and
  writes them as PNGs and a GIF.
* :func:`run` -- episodes on the robot env of SMDP-Q that follows the instructions
  (:class:`mlnlite.instruct.control.FollowInstructions`), or of thesis Algorithm 2
  (:class:`mlnlite.instruct.sorter.controller.Algorithm2`, the experiments' own): instructed
  training episodes, then the pi-MLN, the Phi-MLN and the Q-learner compete.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from domains.solvers.sorter import sorter_optimum
from domains.sorter import BOTAT, COL, DROP, PICKUP, SorterEnv
from mlnlite.errors import MLNValueError
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.instructors import NoisyInstructor, OptimalInstructor, PolicyInstructor
from mlnlite.instruct.sorter.gestures import phi_reading, pi_reading  # re-exported: the readings

if TYPE_CHECKING:  # the simulator (pybullet, open3d) is imported only to run it
    from robot.sim import RobotSim


class SorterPolicy:
    """The abstract Sorter's optimal option at a state (cached per state).

    Optimal for the abstract domain's rewards and durations (Manhattan
    distances), which is what an instructor who knows the task means.
    """

    def __init__(self, env: SorterEnv) -> None:
        self.env = env
        self._cache: dict[tuple[int, ...], int] = {}

    def __call__(self, obs: np.ndarray) -> int:
        """Return the optimal option at ``obs``."""
        key = tuple(int(v) for v in obs)
        if key not in self._cache:
            plan = sorter_optimum(self.env, start=np.array(key)).plan
            self._cache[key] = int(plan[0]) if plan else PICKUP
        return self._cache[key]


def make_instructor(
    kind: str, env: Any, *, zeta: float = 1.0, cutoff: int | None = None, p: float = 0.2
) -> PolicyInstructor:
    """Return the framework's ``optimal``, ``noisy`` or ``oblivious`` instructor for the robot env.

    ``oblivious`` answers as if every thing had the same colour (it sends the
    robot to the nearest basket).
    """
    policy = SorterPolicy(env.unwrapped.abstract)
    if kind == "optimal":
        return OptimalInstructor(policy, zeta=zeta, cutoff=cutoff, n_options=8)
    if kind == "noisy":
        return NoisyInstructor(policy, p=p, zeta=zeta, cutoff=cutoff, n_options=8)
    if kind == "oblivious":

        def blind(obs: np.ndarray) -> int:
            o = np.array(obs, dtype=np.int64, copy=True)
            o[COL : COL + 6] = 0
            return policy(o)

        return PolicyInstructor(blind, zeta=zeta, cutoff=cutoff, n_options=8,
                                name="oblivious(colours)")
    raise MLNValueError(
        f"The instructor must be 'optimal', 'noisy' or 'oblivious'. Got {kind!r} instead."
    )


def gesture_for_option(obs: np.ndarray, option: int) -> int:
    """Return the thing to point at for ``option``: its target, or where the robot stands."""
    return int(obs[BOTAT]) if option in (PICKUP, DROP) else option - 2


class PointingInstructor:
    """The framework's ``Instructor`` protocol, given by pointing on the robot.

    Parameters
    ----------
    env : SorterRobotEnv (or a wrapper of it)
        The robot env whose person points and whose robot reads.
    inner : Instructor
        Decides what is meant (e.g. :func:`make_instructor`'s), or None when a
        person at the keyboard decides (``person``).
    person : callable, optional
        ``person(obs) -> entity or None``: who chooses the thing to point at
        instead of ``inner`` (e.g. :class:`robot.window.KeyboardPerson`).
    cutoff : int, optional
        With ``person``: no instructions from this episode on (the person is not
        asked). An ``inner`` instructor has its own cut-off.
    """

    def __init__(
        self,
        env: Any,
        inner: Any = None,
        person: Callable[[np.ndarray], int | None] | None = None,
        cutoff: int | None = None,
    ) -> None:
        if (inner is None) == (person is None):
            raise MLNValueError("PointingInstructor needs exactly one of 'inner' and 'person'.")
        if cutoff is not None and inner is not None:
            raise MLNValueError(
                "PointingInstructor's 'cutoff' is for a person; give the inner instructor its own."
            )
        self.env = env.unwrapped
        self.inner, self.person = inner, person
        # The schedule: the person's cut-off, or the inner instructor's.
        self.cutoff = cutoff if inner is None else getattr(inner, "cutoff", None)
        self.name = f"pointing({inner.name})" if inner is not None else "pointing(person)"
        self.log: list[dict[str, Any]] = []

    def exhausted(self, episode: int) -> bool:
        """Return True from the cut-off on: the learner then lets go of the instructor."""
        return self.cutoff is not None and episode >= self.cutoff

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return the instruction the robot read from the person's gesture, or None."""
        if self.exhausted(episode):
            return None
        if self.person is not None:
            meant_entity = self.person(obs)
            if meant_entity is None:
                return None
        else:
            meant = self.inner.instruct(obs, episode, decision, rng, asked=asked)
            if meant is None or meant.option is None:
                return None
            meant_entity = gesture_for_option(obs, meant.option)
        read, _ = self.env.point(meant_entity)
        self.log.append(
            {"episode": episode, "decision": decision, "meant": meant_entity, "read": read}
        )
        return Instruction(
            self.name, episode, decision, tuple(int(v) for v in obs),
            option=pi_reading(obs, read), projection=phi_reading(read),
        )


@dataclass
class Recorder:
    """Keeps a third-person frame every ``every`` simulated seconds, and camera images.

    With ``window`` the frames are what the pybullet window shows
    (:meth:`robot.sim.RobotSim.window_frame`), otherwise an offscreen overview.
    """

    every: float = 0.5
    window: bool = False
    max_frames: int = 400
    size: tuple[int, int] = (320, 240)
    frames: list[np.ndarray] = field(default_factory=list)
    cameras: list[tuple[str, np.ndarray]] = field(default_factory=list)
    _next: float = 0.0

    def __call__(self, sim: RobotSim) -> None:
        """Keep a frame if ``every`` simulated seconds have passed (called every tick)."""
        if sim.sim_time + 1e-9 < self._next or len(self.frames) >= self.max_frames:
            return
        self._next = sim.sim_time + self.every
        self.frames.append(sim.window_frame() if self.window else sim.overview(*self.size))

    def camera(self, label: str, image: np.ndarray) -> None:
        """Keep one of the robot's camera images under ``label``."""
        self.cameras.append((label, image))

    def save(self, out_dir: str, fps: float = 8.0, n_window_pngs: int = 6) -> dict[str, Any]:
        """Write the camera images as PNGs and the frames as ``run.gif``; return the paths.

        With ``window``, also ``n_window_pngs`` evenly spaced frames as
        ``window_NNN.png`` (NNN: the frame's index), at the window's size; the
        GIF's frames are then scaled to 480 pixels wide.
        """
        from PIL import Image

        os.makedirs(out_dir, exist_ok=True)
        pngs = []
        for label, img in self.cameras:
            path = os.path.join(out_dir, f"{label}.png")
            Image.fromarray(img).save(path)
            pngs.append(path)
        windows = []
        if self.window and self.frames:
            picks = np.unique(np.linspace(0, len(self.frames) - 1, n_window_pngs).round())
            for k in picks.astype(int):
                path = os.path.join(out_dir, f"window_{k:03d}.png")
                Image.fromarray(self.frames[k]).save(path)
                windows.append(path)
        gif = None
        if self.frames:
            gif = os.path.join(out_dir, "run.gif")
            imgs = [Image.fromarray(f) for f in self.frames]
            if self.window:
                imgs = [im.resize((480, max(1, round(480 * im.height / im.width)))) for im in imgs]
            imgs[0].save(gif, save_all=True, append_images=imgs[1:],
                         duration=int(1000 / fps), loop=0)
        return {"pngs": pngs, "gif": gif, "frames": len(self.frames), "window_pngs": windows}


@dataclass
class EpisodeStats:
    """What one robot episode took: options, simulated and wall seconds, failures."""

    episode: int
    options: int = 0
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0  # this process's CPU time: what the wall time is on an idle core
    return_: float = 0.0
    solved: bool = False
    failures: list[str] = field(default_factory=list)
    per_option: list[tuple[str, float, float, float]] = field(default_factory=list)
    start: tuple[int, ...] = ()  # the observation at the reset: robot place, ..., colours


def _stats_wrapper(env: Any, stats: list[EpisodeStats], recorder: Recorder | None) -> Any:
    import gymnasium as gym

    from robot.acting import NEAR_TILT

    class Logged(gym.Wrapper):
        """Records per-episode and per-option times and failures (and camera images)."""

        def reset(self, **kw: Any) -> Any:
            t0, c0 = time.perf_counter(), time.process_time()
            obs, info = self.env.reset(**kw)
            st = EpisodeStats(len(stats), start=tuple(int(v) for v in obs))
            st.sim_seconds += info["sim_seconds"]
            st.wall_seconds += time.perf_counter() - t0
            st.cpu_seconds += time.process_time() - c0
            if info["failure"]:
                st.failures.append(info["failure"])
            stats.append(st)
            if recorder is not None and st.episode == 0:
                # What the robot saw while scanning the arena (left, ahead, right).
                for k, image in enumerate(self.env.unwrapped.robot.scan_images):
                    recorder.camera(f"ep{st.episode:02d}_scan{k}_camera", image)
            return obs, info

        def step(self, action: Any) -> Any:
            t0, c0 = time.perf_counter(), time.process_time()
            obs, r, term, trunc, info = self.env.step(action)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            st = stats[-1]
            st.options += 1
            st.sim_seconds += info["sim_seconds"]
            st.wall_seconds += wall
            st.cpu_seconds += cpu
            st.return_ += float(r)
            st.solved = bool(term)
            st.per_option.append((info["option"], info["sim_seconds"], wall, cpu))
            if info["failure"]:
                st.failures.append(f"{info['option']}: {info['failure']}")
            if recorder is not None and st.episode == 0:
                label = f"ep{st.episode:02d}_opt{st.options:02d}_{info['option']}_camera"
                # Looking down at the thing in front, as the robot does before a grasp.
                image = self.env.unwrapped.camera_image(NEAR_TILT)
                recorder.camera(label.replace("(", "_").replace(")", ""), image)
            return obs, r, term, trunc, info

    return Logged(env)


def run(
    episodes: int = 3,
    seed: int = 0,
    gui: bool = False,
    out_dir: str | None = "robot_run",
    instructor: str = "optimal",
    zeta: float = 1.0,
    cutoff: int | None = None,
    pointing_noise: float = 0.02,
    max_steps: int = 40,
    log: Callable[[str], None] | None = None,
    random_start: bool = True,
    learner: str = "follow",
    train_episodes: int = 1,
    confidence: str = "egreedy",
    ties: str = "models",
    structure: str = "learned",
    person: Callable[[np.ndarray], int | None] | None = None,
    frame_every: float | None = None,
) -> dict[str, Any]:
    """Run episodes of a learner on the robot; return the statistics.

    ``instructor`` is ``optimal``, ``noisy``, ``oblivious`` or ``person`` (keys or
    clicks in the GUI, :class:`robot.window.KeyboardPerson`; or the callable
    ``person(obs) -> thing or None``, which needs no window). ``cutoff`` holds
    for every instructor: no instructions from that episode on. Frames of the
    first episode go to ``out_dir`` (None: none), every ``frame_every``
    simulated seconds (default 0.5 headless, 2 with the window, whose frames
    are what the window shows). ``learner`` is ``follow`` (SMDP-Q that
    executes every instruction) or ``if`` (thesis Algorithm 2: the first
    ``train_episodes`` episodes are instructed, the MLN models are learned
    from what the robot read, and from then on the person points only when
    ``cutoff`` allows it -- by default never again; ``confidence``, ``ties``
    and ``structure`` (the MLNs' clauses: templates, or structure learning on
    what the robot read) as :class:`mlnlite.instruct.sorter.controller.Algorithm2`'s;
    learned structure falls back to the templates where the instructions do not
    decide it, see :func:`learned_drop_warning`).
    """
    import gymnasium as gym

    from mlnlite.instruct import SMDPQLearner
    from mlnlite.instruct.control import FollowInstructions
    from robot import ENV_ID

    if instructor == "person" and not gui and person is None:
        raise MLNValueError("The 'person' instructor needs the window (--gui).")
    if person is not None and instructor != "person":
        raise MLNValueError("A 'person' callable goes with instructor='person'.")
    if learner not in ("follow", "if"):
        raise MLNValueError(f"The learner must be 'follow' or 'if'. Got {learner!r} instead.")
    if learner == "if":
        from mlnlite.instruct.sorter.controller import Algorithm2

        controller: Any = Algorithm2(
            n_train=train_episodes, confidence=confidence, ties=ties, structure=structure
        )
        _apply_learned_structure_rule(controller)
        if cutoff is None:
            cutoff = train_episodes  # Algorithm 2: instructions in the training episodes
    else:
        controller = FollowInstructions()
    recorder = None
    if out_dir:
        every = frame_every if frame_every is not None else (2.0 if gui else 0.5)
        recorder = Recorder(every=every, window=gui)
    env = gym.make(ENV_ID, gui=gui, max_steps=max_steps, pointing_noise=pointing_noise,
                   on_tick=recorder, random_start=random_start)
    stats: list[EpisodeStats] = []
    try:
        wrapped = _stats_wrapper(env, stats, recorder)
        if instructor == "person":
            from robot.window import KeyboardPerson

            chooser = person if person is not None else KeyboardPerson(env.unwrapped.sim)
            pointing = PointingInstructor(wrapped, person=chooser, cutoff=cutoff)
        else:
            inner = make_instructor(instructor, wrapped, zeta=zeta, cutoff=cutoff)
            pointing = PointingInstructor(wrapped, inner)
        q_learner = SMDPQLearner(seed=seed)

        def progress(n: int) -> None:
            if log is not None:
                st = stats[-1]
                log(
                    f"episode {st.episode}: {st.options} options, return {st.return_:g}, "
                    f"{'solved' if st.solved else 'not solved'}, {st.sim_seconds:.1f} sim s, "
                    f"{st.wall_seconds:.1f} wall s"
                    + (f", failures: {'; '.join(st.failures)}" if st.failures else "")
                )
                if recorder is not None and st.episode == 0:
                    recorder.max_frames = len(recorder.frames)  # only the first episode

        q_learner.fit(wrapped, episodes, controller=controller, instructor=pointing,
                      env_seed=seed, progress=progress)
        saved = recorder.save(out_dir) if recorder is not None and out_dir else None
        reads = pointing.log
        used = getattr(controller, "models_used_", None) or None
        return {
            "episodes": stats,
            "history": q_learner.history_,
            # Algorithm 2 only: per episode, decisions by instruction, pi, Phi, Q, exploration
            "model_sources": getattr(controller, "model_sources_", None),
            "pointing": reads,
            "pointing_errors": sum(r["meant"] != r["read"] for r in reads),
            "saved": saved,
            # Algorithm 2 only: the clause source of each fit of the models, or None;
            # "templates" where learned structure was asked for but the instructions
            # did not decide it (learned_drop_warning).
            "models_used": used,
            "model_warning": (
                learned_drop_warning([]) if structure == "learned" and used
                and "templates" in used else None
            ),
        }
    finally:
        env.close()


def _apply_learned_structure_rule(controller: Any) -> None:
    """Make Algorithm 2 fit the templates where learned structure is undecided.

    Each fit's clause source is appended to ``controller.models_used_``
    (``learned_drop_warning`` states the rule).
    """
    fit = controller.fit_models
    controller.models_used_ = []

    def fit_models(learner: Any) -> None:
        ds = learner.instructions_
        wanted = controller.structure
        undecided = learned_drop_warning(ds.states[: len(ds)]) is not None
        controller.structure = "templates" if wanted == "learned" and undecided else wanted
        # From one instructed episode the unlinked pairs of the Sorter's search overfit
        # (seed 0 learns "at a basket, go to no object of its colour", wrong when two
        # objects share one; bench/RESULTS.md session 7): the robot keeps session 6's
        # connected-clause search.
        controller.structure_options = {"unlinked_pairs": False}
        try:
            fit(learner)
        finally:
            controller.models_used_.append(controller.structure)
            controller.structure = wanted

    controller.fit_models = fit_models


def learned_drop_warning(states: Any) -> str | None:
    """Return why learned structure is not used on these instructions, or None.

    The robot's rule: Algorithm 2 learns its clauses (``structure="learned"``)
    only from instructions that decide the Drop model's colour rule, that is
    where some instructed state has two objects of one colour; otherwise it
    uses the templates, and the run says so (``model_warning``). Without such a
    state, "drop into the basket matching the carried object" and "no drop into
    a basket matching an object not carried" fit every instruction equally
    (``Drop(x)``, see ``mlnlite.instruct.sorter.mln_models``), and the structure
    search took the second in 5/5 samples of one or two random-start episodes of
    the abstract Sorter, the first in 9/9 samples with a shared colour
    (bench/RESULTS.md, session 6). The second forbids every drop in a colouring
    where two objects share a colour, so such an episode was not solved.
    """
    for s in states:
        objects = np.asarray(s)[COL : COL + 3]
        if len(set(objects.tolist())) < 3:
            return None
    return (
        "models: the hand-written templates, not learned structure: no two objects share "
        "a colour in the instructions, which then do not decide the learned Drop model's "
        "colour rule (bench/RESULTS.md, session 6)."
    )


def mean_seconds(stats: list[EpisodeStats]) -> dict[str, tuple[float, float, float, int]]:
    """Return per option name the mean simulated, wall and CPU seconds, and the count."""
    acc: dict[str, list[tuple[float, float, float]]] = {}
    for st in stats:
        for name, sim_s, wall_s, cpu_s in st.per_option:
            acc.setdefault(name, []).append((sim_s, wall_s, cpu_s))
    out = {}
    for name, rows in sorted(acc.items()):
        arr = np.array(rows)
        out[name] = (*(float(v) for v in arr.mean(axis=0)), len(rows))
    return out


__all__ = [
    "EpisodeStats",
    "PointingInstructor",
    "Recorder",
    "SorterPolicy",
    "learned_drop_warning",
    "make_instructor",
    "mean_seconds",
    "phi_reading",
    "pi_reading",
    "run",
]
