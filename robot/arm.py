"""The 5-DOF arm: inverse kinematics, collision checks and RRT-Connect in joint space.

The thesis planned its arm with an RRT planner in OpenRAVE (4.4.1); here
:func:`rrt_connect` (LaValle and Kuffner's bidirectional RRT) plans in the arm's
5-D joint space, with every configuration and every edge checked against the
world by pybullet's distance queries (:class:`CollisionChecker`). The inverse
kinematics is closed-form: a 5-DOF arm can hold its gripper pointing straight
down at any reachable point (yaw from the target's bearing, a planar two-link
solution for shoulder and elbow, the wrist pitch making the three pitches sum
to pi).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from robot import assets
from robot.libraries import import_pybullet

pb = import_pybullet()  # quietly: pybullet prints its build time when imported

LIMITS = np.array(assets.ARM_LIMITS)


def ik_down(
    target: Sequence[float], base_pose: Sequence[float], roll: float = 0.0
) -> np.ndarray | None:
    """Return arm angles putting the grasp point at ``target`` (world) pointing down, or None.

    ``base_pose`` is the base's ``(x, y, yaw)``; the elbow-up solution is returned,
    None when the point is out of reach or a joint limit is passed.
    """
    bx, by, byaw = base_pose
    dx, dy = target[0] - bx, target[1] - by
    c, s = math.cos(byaw), math.sin(byaw)
    px = c * dx + s * dy - assets.ARM_MOUNT[0]
    py = -s * dx + c * dy - assets.ARM_MOUNT[1]
    q1 = math.atan2(py, px)
    r = math.hypot(px, py)
    zw = target[2] + assets.L_GRASP - assets.SHOULDER_Z  # wrist axis above the shoulder
    l1, l2 = assets.L_UPPER, assets.L_FORE
    d2 = r * r + zw * zw
    cos3 = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(cos3) > 1.0:
        return None
    q3 = math.acos(cos3)
    q2 = math.atan2(r, zw) - math.atan2(l2 * math.sin(q3), l1 + l2 * math.cos(q3))
    q4 = math.pi - q2 - q3
    q = np.array([q1, q2, q3, q4, roll])
    if np.any(q < LIMITS[:, 0]) or np.any(q > LIMITS[:, 1]):
        return None
    return q


def grasp_point(sim: object) -> np.ndarray:
    """Return the world position of the grasp point between the fingers (forward kinematics)."""
    pos, orn = sim.link_pose(sim.ee_link)  # type: ignore[attr-defined]
    rot = np.array(pb.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)
    return pos + rot @ np.array([0.0, 0.0, assets.PALM_H + assets.GRASP_DEPTH])


# The arm's rest and carrying pose: the gripper pointing down above the base's
# front left corner, out of the camera's line of sight to the thing in front
# and clear of the mast and of things on the floor.
_HOME_REL = (assets.ARM_MOUNT[0] + 0.03, 0.12, 0.50)
HOME = tuple(float(v) for v in ik_down(_HOME_REL, (0.0, 0.0, 0.0)))  # type: ignore[arg-type]


@dataclass
class CollisionChecker:
    """Checks arm configurations against the world with pybullet distance queries.

    Parameters
    ----------
    sim : RobotSim
        The world; its arm joints are set instantly for each query and restored
        by :meth:`restore`.
    ignore : iterable of int
        Bodies the arm may touch (the object being grasped).
    margin : float
        A configuration is free when every arm link (and a held body) is more than
        ``margin`` from every other body and from the robot's base, mast and camera.
    """

    sim: object
    ignore: Iterable[int] = ()
    margin: float = 0.01

    def __post_init__(self) -> None:
        s = self.sim
        self._c = s.cid  # type: ignore[attr-defined]
        self._robot = s.robot  # type: ignore[attr-defined]
        link = s.link  # type: ignore[attr-defined]
        self._moving = {link[n] for n in ("upper_arm", "forearm", "wrist", "palm",
                                          "finger_left_link", "finger_right_link")}
        self._body_links = [link[n] for n in ("base", "mast", "camera", "wheel_left_link",
                                              "wheel_right_link")]
        # The upper arm is mounted on the turret next to the base: only its far links
        # can hit the base, so skip the pairs that touch by construction.
        self._self_pairs = [
            (a, b)
            for a in (link["forearm"], link["wrist"], link["palm"], link["finger_left_link"],
                      link["finger_right_link"])
            for b in self._body_links
        ] + [(link["upper_arm"], link["mast"]), (link["upper_arm"], link["camera"])]
        held = s.held  # type: ignore[attr-defined]
        skip = set(self.ignore) | {self._robot}
        if held is not None:
            skip.add(held)
        self._held = held
        n = pb.getNumBodies(physicsClientId=self._c)
        bodies = [pb.getBodyUniqueId(i, physicsClientId=self._c) for i in range(n)]
        # Bodies without a collision shape (the person, drawn for the camera) are skipped.
        self._obstacles = [
            b for b in bodies
            if b not in skip and pb.getCollisionShapeData(b, -1, physicsClientId=self._c)
        ]
        self._saved = s.arm_q()  # type: ignore[attr-defined]

    def free(self, q: np.ndarray) -> bool:
        """Return whether configuration ``q`` keeps the margin everywhere."""
        s, c, m = self.sim, self._c, self.margin
        s.set_arm_configuration(q)  # type: ignore[attr-defined]
        if self._held is not None:
            s.place_held_at_hand()  # type: ignore[attr-defined]
        for body in self._obstacles:
            for pt in pb.getClosestPoints(self._robot, body, m, physicsClientId=c):
                if pt[3] in self._moving:
                    return False
            if self._held is not None and pb.getClosestPoints(self._held, body, m,
                                                              physicsClientId=c):
                return False
        for a, b in self._self_pairs:
            if pb.getClosestPoints(self._robot, self._robot, m, linkIndexA=a, linkIndexB=b,
                                   physicsClientId=c):
                return False
        if self._held is not None:
            for b in self._body_links:
                if pb.getClosestPoints(self._held, self._robot, m, linkIndexB=b,
                                       physicsClientId=c):
                    return False
        return True

    def edge_free(self, a: np.ndarray, b: np.ndarray, resolution: float = 0.015) -> bool:
        """Return whether the straight joint-space segment a -> b is free at ``resolution`` rad."""
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution)))
        return all(self.free(a + (b - a) * (k / n)) for k in range(1, n + 1))

    def restore(self) -> None:
        """Put the arm (and a held body) back where it was before the queries."""
        self.sim.set_arm_configuration(self._saved)  # type: ignore[attr-defined]
        if self._held is not None:
            self.sim.place_held_at_hand()  # type: ignore[attr-defined]


class PlanningError(RuntimeError):
    """No collision-free arm path was found (the failure reported in ``info``)."""


def rrt_connect(
    checker: CollisionChecker,
    start: np.ndarray,
    goal: np.ndarray,
    rng: np.random.Generator,
    step: float = 0.25,
    max_iters: int = 3000,
    resolution: float = 0.015,
) -> list[np.ndarray]:
    """Plan a collision-free joint-space path from ``start`` to ``goal`` with RRT-Connect.

    Returns the shortcut-smoothed list of waypoints (``start`` first, ``goal`` last).
    Raises :class:`PlanningError` when ``start`` or ``goal`` is in collision or no
    path is found in ``max_iters`` extensions.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if not checker.free(start):
        raise PlanningError("the arm's start configuration is in collision")
    if not checker.free(goal):
        raise PlanningError("the arm's goal configuration is in collision")
    if checker.edge_free(start, goal, resolution):
        return [start, goal]
    trees = ([start], [goal])
    parents: tuple[list[int], list[int]] = ([-1], [-1])
    lo, hi = LIMITS[:, 0], LIMITS[:, 1]

    def nearest(tree: list[np.ndarray], q: np.ndarray) -> int:
        return int(np.argmin(np.max(np.abs(np.asarray(tree) - q), axis=1)))

    def extend(t: int, q: np.ndarray) -> tuple[str, int]:
        tree = trees[t]
        i = nearest(tree, q)
        d = q - tree[i]
        dist = float(np.max(np.abs(d)))
        new = q if dist <= step else tree[i] + d * (step / dist)
        if not checker.edge_free(tree[i], new, resolution):
            return "trapped", i
        tree.append(new)
        parents[t].append(i)
        return ("reached" if dist <= step else "advanced"), len(tree) - 1

    a = 0
    for _ in range(max_iters):
        q_rand = rng.uniform(lo, hi)
        status, i_new = extend(a, q_rand)
        if status != "trapped":
            target = trees[a][i_new]
            b = 1 - a
            while True:
                status_b, j_new = extend(b, target)
                if status_b != "advanced":
                    break
            if status_b == "reached":
                path_a = _trace(trees[a], parents[a], i_new)
                path_b = _trace(trees[b], parents[b], j_new)
                path = path_a[::-1] + path_b[1:]
                if a == 1:
                    path = path[::-1]
                return shortcut(checker, path, rng, resolution=resolution)
        a = 1 - a
    raise PlanningError(f"RRT-Connect found no arm path in {max_iters} iterations")


def _trace(tree: list[np.ndarray], parents: list[int], i: int) -> list[np.ndarray]:
    out = []
    while i >= 0:
        out.append(tree[i])
        i = parents[i]
    return out


def shortcut(
    checker: CollisionChecker,
    path: list[np.ndarray],
    rng: np.random.Generator,
    tries: int = 60,
    resolution: float = 0.015,
) -> list[np.ndarray]:
    """Shorten a path by replacing sub-paths with straight segments that are free."""
    path = list(path)
    for _ in range(tries):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        if checker.edge_free(path[i], path[j], resolution):
            path = path[: i + 1] + path[j:]
    return path


def first_collision(
    checker: CollisionChecker, path: list[np.ndarray], resolution: float = 0.005
) -> np.ndarray | None:
    """Return the first configuration in collision along ``path`` (every ``resolution`` rad)."""
    for a, b in zip(path[:-1], path[1:], strict=False):
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution)))
        for k in range(n + 1):
            q = a + (b - a) * (k / n)
            if not checker.free(q):
                return q
    return None
