"""The Sorter robot as a Gymnasium env with the Sorter's option interface.

``SorterRobotEnv`` looks to a learner exactly like :class:`domains.sorter.SorterEnv`:
the same eight options, the same observation vector (robot place, carried
object, in-basket flags, six colours), the same feature space, projections and
ground predicates, so the instruction framework runs on it unchanged. Behind
that interface the robot does everything physically:

* ``reset`` lays out a seeded arena, scans it with the camera (perception never
  reads the simulator's truth) and drives to its start place; the observation's
  colours are the colours the robot *perceived*;
* ``step`` executes one option with the robot's skills (grid navigation, RRT
  arm plans, grasp and release); its duration is simulated time:
  ``info["tau"]`` is the whole simulated seconds (at least 1), the exact figure
  is ``info["sim_seconds"]``; failures (a missed grasp, an unreachable pose, no
  path, an object that fell outside the basket) are ``info["failure"]``;
* the reward is the world's: a drop earns +50 when the object truly lies in a
  basket of its box's colour, -50 in another basket; everything else -1. An
  object that falls beside every basket is lost (the robot cannot pick it up
  from the floor): its trip ends with -50, as a wrong drop's does, its
  in-basket flag is set, and ``info["failure"]`` says so.

Parameter table (``T`` = the thesis gives the value, ``ours`` = it does not):

==============  ==================  ======  =============================================
parameter       default             source  meaning
==============  ==================  ======  =============================================
draw_colors     4                   ours    scenes draw colours from the first palette ids
random_start    True                ours    draw colours and the start object at each reset
start_colors    (0, 1, 2, 1, 2, 0)  ours    O1 O2 O3 B1 B2 B3 when ``random_start`` is False
start_robot     0 (at O1)           T       the start place when ``random_start`` is False
gamma           0.99                ours    discount per simulated second
reward_match    +50                 T       drop into a basket of the box's colour
reward_wrong    -50                 T       drop into a basket of another colour (or, ours,
                                            beside every basket: the object is lost)
reward_action   -1                  T       every other option
max_steps       40                  ours    options before an episode is truncated
gui             False               ours    open a pybullet window
person_spot     0                   ours    index into :data:`robot.pointing.PERSON_SPOTS`
pointing_noise  0.02                ours    tracker noise per joint coordinate (m)
==============  ==================  ======  =============================================
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from domains._base import check_float, check_int
from domains.features import Projection
from domains.sorter import (
    BOTAT,
    CARRY,
    COL,
    ENTITIES,
    INB,
    N_OBS,
    OPTIONS,
    SorterEnv,
    atoms_to_db,
    has_solution,
    sorter_atoms,
)
from mlnlite.errors import MLNValueError, check_param
from robot.acting import SorterRobot, record_library
from robot.libraries import import_open3d
from robot.perception import ArenaBelief, Recogniser
from robot.pointing import PERSON_SPOTS, PointingPerson, Skeleton, pointed_entity
from robot.scene import N_COLORS, random_scene
from robot.sim import TIME_STEP, RobotSim

o3d = import_open3d()  # libusb from its wheel, log at errors only

PICKUP, DROP = 0, 1
_LIBRARIES: dict[tuple[int, int, float], list[tuple[str, float, np.ndarray]]] = {}


def shared_library(sim: RobotSim) -> list[tuple[str, float, np.ndarray]]:
    """Return the recorded descriptor library for this camera (recorded once per process)."""
    key = (sim.width, sim.height, sim.fov)
    if key not in _LIBRARIES:
        if sim.gui:  # record headless: the window would redraw every recorded scene
            with RobotSim(width=sim.width, height=sim.height, fov=sim.fov) as headless:
                _LIBRARIES[key] = record_library(headless)
        else:
            _LIBRARIES[key] = record_library(sim)
    return _LIBRARIES[key]


class SorterRobotEnv(gym.Env[np.ndarray, np.int64]):
    """The Sorter domain played by the simulated robot; keywords as in the module's table.

    ``reset(options={"colors": (o1, o2, o3, b1, b2, b3), "robot": i})`` fixes the
    scene's colours and the start place, as for :class:`domains.sorter.SorterEnv`.
    Call :meth:`close` (or use the env in a ``with`` block) to end the pybullet client.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}
    owner: ClassVar[str] = "SorterRobot"
    option_names: ClassVar[tuple[str, ...]] = OPTIONS

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        draw_colors: int = 4,
        random_start: bool = True,
        start_colors: tuple[int, ...] = (0, 1, 2, 1, 2, 0),
        start_robot: int = 0,
        gamma: float = 0.99,
        reward_match: float = 50.0,
        reward_wrong: float = -50.0,
        reward_action: float = -1.0,
        max_steps: int = 40,
        gui: bool = False,
        person_spot: int = 0,
        pointing_noise: float = 0.02,
        on_tick: Callable[[RobotSim], None] | None = None,
    ) -> None:
        o = self.owner
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise MLNValueError(
                f"The 'render_mode' parameter of {o} must be None or 'rgb_array'. "
                f"Got {render_mode!r} instead."
            )
        self.render_mode = render_mode
        self.draw_colors = check_int("draw_colors", o, draw_colors, 1, N_COLORS)
        check_param("random_start", o, random_start, isinstance(random_start, bool), "a bool")
        self.random_start = random_start
        self.start_robot = check_int("start_robot", o, start_robot, 0, 5)
        self.person_spot = check_int("person_spot", o, person_spot, 0, len(PERSON_SPOTS) - 1)
        self.pointing_noise = check_float("pointing_noise", o, pointing_noise, 0.0, 1.0)
        check_param("gui", o, gui, isinstance(gui, bool), "a bool")
        self.reward_match = check_float("reward_match", o, reward_match, -1e6, 1e6)
        self.reward_wrong = check_float("reward_wrong", o, reward_wrong, -1e6, 1e6)
        self.reward_action = check_float("reward_action", o, reward_action, -1e6, 1e6)
        # The abstract Sorter supplies the observation space, features and predicates.
        self.abstract = SorterEnv(
            n_colors=N_COLORS, draw_colors=self.draw_colors, start_colors=tuple(start_colors),
            start_robot=self.start_robot, gamma=gamma, max_steps=max(11, int(max_steps)),
        )
        self.max_steps = check_int("max_steps", o, max_steps, 11, 100_000)
        self.start_colors = self.abstract.start_colors
        self._gamma = self.abstract.gamma
        self.observation_space = self.abstract.observation_space
        self.feature_space = self.abstract.feature_space
        self.action_space = gym.spaces.Discrete(len(OPTIONS))
        self.sim = RobotSim(gui=gui)
        self.recogniser = Recogniser(shared_library(self.sim))
        self.on_tick = on_tick
        self.robot: SorterRobot | None = None
        self._state = np.zeros(N_OBS, dtype=np.int64)
        self._done = True
        self._steps = 0
        self.person: PointingPerson | None = None
        self.last_skeleton: Skeleton | None = None

    # ------------------------------------------------------------------ interface
    @property
    def gamma(self) -> float:
        """Discount per simulated second (the unit of ``info["tau"]``)."""
        return self._gamma

    @property
    def n_colors(self) -> int:
        """Size of the colour palette (the abstract Sorter's): the radix of the learners' keys."""
        return self.abstract.n_colors

    @property
    def state(self) -> np.ndarray:
        """A copy of the observation vector (the robot's belief)."""
        return self._state.copy()

    @property
    def belief(self) -> ArenaBelief | None:
        """What the last scan found (positions, colours, percepts)."""
        return None if self.robot is None else self.robot.belief

    def projection(self, names: list[str] | tuple[str, ...] | None = None) -> Projection:
        """Return the projection onto the named features (as for the abstract Sorter)."""
        return self.feature_space.projection(names)

    def features(self, obs: np.ndarray | None = None) -> dict[str, int | tuple[int, ...]]:
        """Return the (current) state as ``{feature name: value}``."""
        return self.feature_space.as_dict(self._state if obs is None else obs)

    def ground_atoms(
        self, obs: np.ndarray | None = None
    ) -> list[tuple[str, tuple[str, ...], bool]]:
        """Return the perceived state as the Sorter's ground predicates (thesis table 4.1)."""
        return sorter_atoms(self._state if obs is None else obs)

    def evidence(self, obs: np.ndarray | None = None) -> list[str]:
        """Return the perceived state as Alchemy ``.db`` lines, as ``SorterEnv.evidence`` does."""
        return atoms_to_db(self.ground_atoms(obs))

    # ------------------------------------------------------------------ episode
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Lay out a (seeded) arena, scan it, drive to the start place; return the belief."""
        super().reset(seed=seed)
        colors, start = self._start_options(options)
        rng = self.np_random
        if colors is None and not self.random_start:
            colors = self.start_colors
        spec = random_scene(rng, self.draw_colors, colors=colors)
        if start is None:
            start = int(rng.integers(0, 3)) if self.random_start else self.start_robot
        sub_seed = int(rng.integers(0, 2**31 - 1))
        self.sim.rng = np.random.default_rng(sub_seed)
        o3d.utility.random.seed(sub_seed % (2**31))
        self.scene = spec
        self.sim.place_scene(spec)
        self.person = PointingPerson(
            PERSON_SPOTS[self.person_spot], noise=self.pointing_noise, seed=sub_seed + 1
        )
        rest = self.person.point_at(np.array([self.person.spot[0], self.person.spot[1], 0.0]))
        self.sim.show_person(self.person.feet, rest.shoulder, rest.shoulder + [0, 0, -0.6])
        n0, wall0 = self.sim.steps, time.perf_counter()
        self.robot = SorterRobot(self.sim, self.recogniser, seed=sub_seed + 2, on_tick=self.on_tick)
        belief = self.robot.scan()
        failure = "" if belief.complete else f"scan missed {', '.join(belief.missing)}"
        res = self.robot.goto(start)
        if not res.ok:
            failure = "; ".join(f for f in (failure, f"start: {res.failure}") if f)
        s = self._state
        s[:] = 0
        s[BOTAT] = start
        s[COL : COL + 6] = np.clip(belief.colors, 0, N_COLORS - 1)
        self._done = False
        self._steps = 0
        self.last_wall_seconds = time.perf_counter() - wall0
        info = {
            "sim_seconds": (self.sim.steps - n0) * TIME_STEP,
            "failure": failure,
            "true_colors": spec.colors,
            "perceived_colors": tuple(int(c) for c in belief.colors),
        }
        return s.copy(), info

    def _start_options(
        self, options: dict[str, Any] | None
    ) -> tuple[tuple[int, ...] | None, int | None]:
        if not options:
            return None, None
        unknown = set(options) - {"colors", "robot"}
        if unknown:
            raise MLNValueError(
                f"{self.owner}.reset() options are 'colors' and 'robot'; got {sorted(unknown)}."
            )
        start = None
        if "robot" in options:
            start = check_int("robot", self.owner, options["robot"], 0, 5)
        colors = None
        if "colors" in options:
            cols = options["colors"]
            ok = (
                isinstance(cols, (tuple, list))
                and len(cols) == 6
                and all(isinstance(c, (int, np.integer)) and 0 <= c < N_COLORS for c in cols)
                and has_solution(tuple(int(c) for c in cols))
            )
            expected = f"6 colour ids in [0, {N_COLORS - 1}] giving every object a matching basket"
            check_param("colors", self.owner, cols, ok, expected)
            colors = tuple(int(c) for c in cols)
        return colors, start

    def step(
        self, action: np.int64 | int
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Execute one option physically; ``info["tau"]`` is its duration in simulated seconds."""
        if not (
            isinstance(action, (int, np.integer))
            and not isinstance(action, bool)
            and 0 <= int(action) < len(OPTIONS)
        ):
            names = ", ".join(f"{i}={n}" for i, n in enumerate(OPTIONS))
            shown = int(action) if isinstance(action, np.integer) else action
            raise MLNValueError(
                f"The action of {self.owner} must be an int in the range [0, {len(OPTIONS) - 1}]"
                f" ({names}). Got {shown!r} instead."
            )
        if self._done or self.robot is None:
            raise MLNValueError(f"{self.owner}.step() called before reset() or after the end.")
        a = int(action)
        s, robot, sim = self._state, self.robot, self.sim
        n0, wall0 = sim.steps, time.perf_counter()
        reward, failure = self.reward_action, ""
        loc, carry = int(s[BOTAT]), int(s[CARRY])
        if a == PICKUP:
            if carry == 0 and loc < 3 and s[INB + loc] == 0:
                res = robot.pickup(loc)
                failure = res.failure
                if res.ok:
                    s[CARRY] = loc + 1
        elif a == DROP:
            if carry > 0 and loc >= 3:
                o = carry - 1
                res = robot.drop(loc)
                failure = res.failure
                landed = sim.object_in_basket(o) if sim.held is None else None
                if sim.held is not None:
                    pass  # the drop pose was unreachable: the object is still in the hand
                elif landed is None:
                    # Lost to the task: the robot cannot pick things up from the floor.
                    # Its trip ends as a wrong drop's does (in-basket flag set, the
                    # wrong-drop reward), so that the episode can still end.
                    s[CARRY] = 0
                    s[INB + o] = 1
                    reward = self.reward_wrong
                    failure = failure or f"{ENTITIES[o]} fell outside the basket (lost)"
                else:
                    s[CARRY] = 0
                    s[INB + o] = 1
                    if landed != loc - 3:
                        failure = failure or (
                            f"{ENTITIES[o]} landed in {ENTITIES[3 + landed]}, not {ENTITIES[loc]}"
                        )
                    match = self.scene.colors[o] == self.scene.colors[3 + landed]
                    reward = self.reward_match if match else self.reward_wrong
        else:
            target = a - 2
            if not (target < 3 and s[INB + target] == 1):
                res = robot.goto(target)
                failure = res.failure
                if res.ok:
                    s[BOTAT] = target
        sim_seconds = (sim.steps - n0) * TIME_STEP  # from step counts: exact across runs
        # Wall time is not in ``info``: info must repeat exactly for a seeded episode.
        self.last_wall_seconds = time.perf_counter() - wall0
        tau = max(1, math.ceil(sim_seconds - 1e-9))
        self._steps += 1
        terminated = bool(s[INB] + s[INB + 1] + s[INB + 2] == 3)
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        info = {
            "tau": int(tau),
            "sim_seconds": float(sim_seconds),
            "option": OPTIONS[a],
            "failure": failure,
            "true_in_basket": tuple(sim.object_in_basket(i) for i in range(3)),
        }
        return s.copy(), float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ pointing
    def point(self, entity: int) -> tuple[int, Skeleton]:
        """Have the person point at ``entity``; return what the robot read from the gesture.

        The person points at the thing's true top (the person sees the arena); the
        robot reads the tracked skeleton and picks, among the positions *it*
        perceived, the one nearest the extended shoulder-wrist line.
        """
        if self.person is None or self.robot is None or self.robot.belief is None:
            raise MLNValueError(f"{self.owner}.point() called before reset().")
        check_int("entity", self.owner, entity, 0, 5)
        bodies = self.sim.objects + self.sim.baskets
        top = self.sim.true_position(bodies[entity])
        # The object's upper half, or the middle of a basket's opening.
        top = top + [0.0, 0.0, 0.05] if entity < 3 else np.array([top[0], top[1], 0.15])
        true = self.person.point_at(top)
        self.sim.show_person(self.person.feet, true.shoulder, true.wrist)
        seen = self.person.track(true)
        self.last_skeleton = seen
        return pointed_entity(seen, self.robot.belief.positions), seen

    # ------------------------------------------------------------------ output
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Return a third-person RGB view of the arena (``render_mode="rgb_array"``)."""
        if self.render_mode == "rgb_array":
            return self.sim.overview()
        return None

    def camera_image(self, tilt: float | None = None) -> np.ndarray:
        """Return the robot's own camera image (RGB) now, at ``tilt`` rad (default: scanning)."""
        old = self.sim.camera_tilt
        if tilt is not None:
            self.sim.camera_tilt = tilt
        try:
            return self.sim.capture().rgb
        finally:
            self.sim.camera_tilt = old

    def close(self) -> None:
        """End the pybullet client (idempotent)."""
        if hasattr(self, "sim"):
            self.sim.close()
