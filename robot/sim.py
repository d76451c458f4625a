"""The one owner of the pybullet client: the world, the robot's body and its sensors.

:class:`RobotSim` connects to pybullet (``DIRECT`` unless a window is asked for),
builds the arena, the robot and the pointing person, and is closed
deterministically (``close()`` or a ``with`` block). Everything else in
:mod:`robot` takes a ``RobotSim`` or plain arrays. What the robot *knows* comes
only through :meth:`RobotSim.capture` (its depth + colour camera), its odometry
(:meth:`base_pose`), its joint encoders and its finger contacts; the ground truth
(:meth:`true_pose`, :meth:`object_in_basket`) is for the world's reward and for
tests, never for perception.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet_data

from mlnlite.errors import MLNValueError
from robot import assets
from robot.arm import HOME
from robot.libraries import import_pybullet
from robot.scene import (
    BASKET_HEIGHT,
    BASKET_SIZE,
    BASKET_WALL,
    BOX_SIZE,
    OBJECT_HEIGHT,
    OBJECT_RADIUS,
    PALETTE,
    SceneSpec,
)

pb = import_pybullet()  # quietly: pybullet prints its build time when imported

TIME_STEP = 1.0 / 240.0
# The window redraws at most every 100 ms. pybullet's window thread serves API calls
# between redraws, so with its default (a redraw whenever it can) every call waits
# for a frame: 5-25 ms per call with software OpenGL (measured under xvfb, llvmpipe),
# against ~0.03 ms with this setting. A simulated episode makes ~10^5 calls.
WINDOW_OPTIONS = "--width=960 --height=540 --minGraphicsUpdateTimeMs=100"


@dataclass(frozen=True)
class Frame:
    """One camera image with what is needed to turn it into points.

    ``rgb`` is ``(H, W, 3) uint8``, ``depth`` metres along the optical axis
    (``(H, W) float32``), ``intrinsics`` ``(fx, fy, cx, cy)``, and
    ``world_to_camera`` the 4x4 extrinsic in OpenCV axes (x right, y down, z forward).
    ``self_mask`` marks pixels showing the robot's own body (a self-filter, as from
    the robot's known kinematics).
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: tuple[float, float, float, float]
    world_to_camera: np.ndarray
    self_mask: np.ndarray
    sim_time: float


class RobotSim:
    """The simulated world of the Sorter robot.

    Parameters
    ----------
    gui : bool
        Open a pybullet window (needs a display); default headless ``DIRECT``.
    width, height : int
        Camera resolution.
    fov : float
        Vertical field of view of the robot's camera, degrees.
    depth_noise : float
        Standard deviation (m) of Gaussian noise added to each depth reading.
    seed : int or None
        Seeds the sensor noise.
    window_options : str
        pybullet's GUI options (:data:`WINDOW_OPTIONS` by default).
    """

    def __init__(
        self,
        gui: bool = False,
        width: int = 320,
        height: int = 240,
        fov: float = 50.0,
        depth_noise: float = 0.002,
        seed: int | None = 0,
        window_options: str | None = None,
    ) -> None:
        self.gui = gui
        if gui and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            # pybullet's GUI would end the whole process on a missing X server.
            raise MLNValueError(
                "The pybullet window needs a display, and DISPLAY is not set; "
                "run headless (without --gui), or under xvfb-run."
            )
        if gui:
            opts = WINDOW_OPTIONS if window_options is None else window_options
            # Mesa (software OpenGL, as under xvfb) waits for a vertical blank at every
            # buffer swap unless told not to; other drivers ignore this variable.
            os.environ.setdefault("vblank_mode", "0")
            self.cid = pb.connect(pb.GUI, options=opts)
        else:
            self.cid = pb.connect(pb.DIRECT)
        if self.cid < 0:
            raise MLNValueError("pybullet could not connect to its physics server.")
        self._closed = False
        self._tmp = tempfile.TemporaryDirectory(prefix="sorter_robot_")
        self.width, self.height, self.fov = width, height, fov
        self.depth_noise = depth_noise
        self.rng = np.random.default_rng(seed)
        self.camera_tilt = math.radians(25.0)
        self.steps = 0  # physics steps taken: the simulated clock, counted exactly
        if gui:
            # No side panels and previews, no shadows (a second render pass), and no
            # dragging bodies with the mouse: a click chooses what to point at.
            for flag in (pb.COV_ENABLE_GUI, pb.COV_ENABLE_SHADOWS, pb.COV_ENABLE_MOUSE_PICKING):
                pb.configureDebugVisualizer(flag, 0, physicsClientId=self.cid)
        self._build_world()

    def _build_world(self) -> None:
        # A fresh physics world: nothing (contact caches, solver warm starts) carries
        # over from an earlier episode, so a seeded episode always runs the same.
        c = self.cid
        if self.gui:  # the window redraws after every body otherwise
            pb.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 0, physicsClientId=c)
        pb.resetSimulation(physicsClientId=c)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(TIME_STEP, physicsClientId=c)
        self.plane = pb.loadURDF("plane.urdf", physicsClientId=c)
        self._build_robot()
        self._build_things()
        self._build_person()
        self._grasp: int | None = None
        self._held: int | None = None
        if self.gui:
            # The arena from behind the scan pose (a new world resets the window's view).
            pb.resetDebugVisualizerCamera(2.3, 0, -52, [0.8, 0.4, 0.0], physicsClientId=c)
            pb.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 1, physicsClientId=c)

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the client started."""
        return self.steps * TIME_STEP

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Disconnect from pybullet and remove the generated files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            pb.disconnect(physicsClientId=self.cid)
        finally:
            self._tmp.cleanup()

    def __enter__(self) -> RobotSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    # ------------------------------------------------------------------ building
    def _build_robot(self) -> None:
        path = os.path.join(self._tmp.name, "sorter_robot.urdf")
        with open(path, "w") as fh:
            fh.write(assets.robot_urdf())
        c = self.cid
        self.robot = pb.loadURDF(path, [0, 0, assets.WHEEL_RADIUS + 0.002], physicsClientId=c)
        self.joint = {}
        self.link = {"base": -1}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=c)
            self.joint[info[1].decode()] = j
            self.link[info[12].decode()] = j
        self.arm_idx = [self.joint[n] for n in assets.ARM_JOINTS]
        self.finger_idx = [self.joint[n] for n in assets.FINGER_JOINTS]
        self.wheel_idx = [self.joint[n] for n in assets.WHEEL_JOINTS]
        self.ee_link = self.link["palm"]
        self.camera_link = self.link["camera"]
        for name in ("caster_front", "caster_rear"):
            pb.changeDynamics(
                self.robot, self.link[name], lateralFriction=0.0, rollingFriction=0.0,
                spinningFriction=0.0, physicsClientId=c,
            )
        for j in self.wheel_idx:
            pb.changeDynamics(self.robot, j, lateralFriction=1.2, physicsClientId=c)
        # Low finger friction: the hold is the grasp constraint (see attach), and a
        # released object must slide out of the open hand.
        for j in self.finger_idx:
            pb.changeDynamics(self.robot, j, lateralFriction=0.4, physicsClientId=c)
        # Wheels are driven by velocity motors; switch off the default joint motors elsewhere.
        for j in self.wheel_idx:
            pb.setJointMotorControl2(
                self.robot, j, pb.VELOCITY_CONTROL, targetVelocity=0, force=30, physicsClientId=c
            )

    def _box_body(self, half: list[float], rgba: list[float], mass: float, pos: list[float]) -> int:
        c = self.cid
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        return pb.createMultiBody(mass, col, vis, pos, physicsClientId=c)

    def _build_things(self) -> None:
        c = self.cid
        h = BOX_SIZE / 2
        self.boxes = [self._box_body([h, h, h], [1, 1, 1, 1], 0.0, [0, 0, h]) for _ in range(3)]
        self.objects = []
        for _ in range(3):
            col = pb.createCollisionShape(
                pb.GEOM_CYLINDER, radius=OBJECT_RADIUS, height=OBJECT_HEIGHT, physicsClientId=c
            )
            vis = pb.createVisualShape(
                pb.GEOM_CYLINDER, radius=OBJECT_RADIUS, length=OBJECT_HEIGHT,
                rgbaColor=[0.55, 0.55, 0.55, 1], physicsClientId=c,
            )
            body = pb.createMultiBody(0.05, col, vis, [0, 0, 1], physicsClientId=c)
            # A body at rest in the hand would fall asleep and then hang in the air
            # when let go: objects never sleep.
            pb.changeDynamics(body, -1, lateralFriction=0.8,
                              activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                              physicsClientId=c)
            self.objects.append(body)
        self.baskets = [self._basket_body() for _ in range(3)]

    def _basket_body(self) -> int:
        # An open box: a floor and four walls as one fixed multibody.
        c = self.cid
        s, w, ht = BASKET_SIZE / 2, BASKET_WALL / 2, BASKET_HEIGHT / 2
        halves = [[s, s, w], [w, s, ht], [w, s, ht], [s - 2 * w, w, ht], [s - 2 * w, w, ht]]
        offsets = [[0, 0, w], [s - w, 0, ht], [-s + w, 0, ht], [0, s - w, ht], [0, -s + w, ht]]
        cols = [pb.createCollisionShape(pb.GEOM_BOX, halfExtents=hh, physicsClientId=c)
                for hh in halves]
        viss = [pb.createVisualShape(pb.GEOM_BOX, halfExtents=hh, rgbaColor=[1, 1, 1, 1],
                                     physicsClientId=c) for hh in halves]
        n = len(halves) - 1
        return pb.createMultiBody(
            0.0, cols[0], viss[0], [0, 0, 0],
            linkMasses=[0.0] * n, linkCollisionShapeIndices=cols[1:],
            linkVisualShapeIndices=viss[1:], linkPositions=offsets[1:],
            linkOrientations=[[0, 0, 0, 1]] * n, linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=c,
        )

    def _build_person(self) -> None:
        # A visual-only stick figure (no collision): torso, head, pointing arm.
        c = self.cid
        skin, shirt = [0.9, 0.75, 0.6, 1], [0.2, 0.3, 0.6, 1]
        self.person_parts = []
        for kind, dims, rgba in (
            ("torso", (0.12, 1.0), shirt), ("head", (0.11,), skin),
            ("upper", (0.035, 0.30), shirt), ("fore", (0.03, 0.30), skin),
        ):
            if len(dims) == 1:
                vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=dims[0], rgbaColor=rgba,
                                           physicsClientId=c)
            else:
                vis = pb.createVisualShape(pb.GEOM_CAPSULE, radius=dims[0], length=dims[1],
                                           rgbaColor=rgba, physicsClientId=c)
            body = pb.createMultiBody(0, -1, vis, [0, 0, -5], physicsClientId=c)
            self.person_parts.append((kind, body))

    # ------------------------------------------------------------------ scene
    def place_scene(self, spec: SceneSpec) -> None:
        """Rebuild the world with boxes, objects, baskets and the robot where ``spec`` says."""
        c = self.cid
        self._build_world()
        for i in range(3):
            x, y, yaw = spec.poses[i]
            q = pb.getQuaternionFromEuler([0, 0, yaw])
            pb.resetBasePositionAndOrientation(self.boxes[i], [x, y, BOX_SIZE / 2], q,
                                               physicsClientId=c)
            pb.resetBasePositionAndOrientation(
                self.objects[i], [x, y, BOX_SIZE + OBJECT_HEIGHT / 2 + 0.001], [0, 0, 0, 1],
                physicsClientId=c,
            )
            pb.resetBaseVelocity(self.objects[i], [0, 0, 0], [0, 0, 0], physicsClientId=c)
            self._colour(self.boxes[i], spec.colors[i])
        for i in range(3):
            x, y, yaw = spec.poses[3 + i]
            q = pb.getQuaternionFromEuler([0, 0, yaw])
            pb.resetBasePositionAndOrientation(self.baskets[i], [x, y, 0], q, physicsClientId=c)
            self._colour(self.baskets[i], spec.colors[3 + i])
        self.reset_robot(spec.robot)
        self.step(60)

    def _colour(self, body: int, color_id: int) -> None:
        rgba = [*PALETTE[color_id].tolist(), 1.0]
        n = pb.getNumJoints(body, physicsClientId=self.cid)
        for link in range(-1, n):
            pb.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=self.cid)

    def reset_robot(self, pose: tuple[float, float, float]) -> None:
        """Put the robot at ``(x, y, yaw)`` with the arm tucked and the hand open."""
        x, y, yaw = pose
        q = pb.getQuaternionFromEuler([0, 0, yaw])
        c = self.cid
        pb.resetBasePositionAndOrientation(
            self.robot, [x, y, assets.WHEEL_RADIUS + 0.001], q, physicsClientId=c
        )
        pb.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for j, v in zip(self.arm_idx, HOME, strict=True):
            pb.resetJointState(self.robot, j, v, physicsClientId=c)
        for j in self.finger_idx:
            pb.resetJointState(self.robot, j, assets.FINGER_TRAVEL, physicsClientId=c)
        self.hold_arm(HOME)
        self.set_fingers(assets.FINGER_TRAVEL)
        self.set_wheels(0.0, 0.0)

    # ------------------------------------------------------------------ time
    def step(self, n: int = 1) -> None:
        """Advance the simulation ``n`` fixed steps of ``TIME_STEP`` seconds."""
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.cid)
        self.steps += n

    # ------------------------------------------------------------------ base
    def base_pose(self) -> tuple[float, float, float]:
        """Return the base's ``(x, y, yaw)`` (the robot's odometry)."""
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        return float(pos[0]), float(pos[1]), float(yaw)

    def set_wheels(self, left: float, right: float) -> None:
        """Command the wheel angular velocities (rad/s)."""
        for j, v in zip(self.wheel_idx, (left, right), strict=True):
            pb.setJointMotorControl2(
                self.robot, j, pb.VELOCITY_CONTROL, targetVelocity=v, force=30,
                physicsClientId=self.cid,
            )

    # ------------------------------------------------------------------ arm
    def arm_q(self) -> np.ndarray:
        """Return the five arm joint angles."""
        states = pb.getJointStates(self.robot, self.arm_idx, physicsClientId=self.cid)
        return np.array([s[0] for s in states])

    def finger_q(self) -> float:
        """Return the mean finger opening (m from the centre)."""
        states = pb.getJointStates(self.robot, self.finger_idx, physicsClientId=self.cid)
        return float(np.mean([s[0] for s in states]))

    def hold_arm(self, q: np.ndarray | tuple[float, ...]) -> None:
        """Command the arm's position servos to ``q``."""
        pb.setJointMotorControlArray(
            self.robot, self.arm_idx, pb.POSITION_CONTROL, targetPositions=list(q),
            forces=[60.0] * 5, positionGains=[0.3] * 5, physicsClientId=self.cid,
        )

    def set_fingers(self, opening: float, force: float = 20.0) -> None:
        """Command both fingers to ``opening`` (m from the centre)."""
        pb.setJointMotorControlArray(
            self.robot, self.finger_idx, pb.POSITION_CONTROL, targetPositions=[opening] * 2,
            forces=[force] * 2, physicsClientId=self.cid,
        )

    def set_arm_configuration(self, q: np.ndarray | tuple[float, ...]) -> None:
        """Set the arm joints instantly (no dynamics): for collision checks and planning."""
        for j, v in zip(self.arm_idx, q, strict=True):
            pb.resetJointState(self.robot, j, float(v), physicsClientId=self.cid)

    def link_pose(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """Return a robot link's world position and quaternion (its URDF frame)."""
        st = pb.getLinkState(self.robot, link, computeForwardKinematics=True,
                             physicsClientId=self.cid)
        return np.array(st[4]), np.array(st[5])

    def finger_contacts(self, body: int) -> tuple[bool, bool]:
        """Return whether each finger touches ``body`` (the gripper's contact sensors)."""
        out = []
        for j in self.finger_idx:
            pts = pb.getContactPoints(self.robot, body, linkIndexA=j, physicsClientId=self.cid)
            out.append(len(pts) > 0)
        return out[0], out[1]

    def attach(self, body: int) -> None:
        """Hold ``body`` rigidly in the hand where it is now.

        Friction grasps of small cylinders slip in pybullet while the base drives,
        so once both fingers touch the object it is fixed to the palm (a common
        grasp-assist); whether the fingers touch is decided by the physics.

        While it is held, the object does not collide with the hand, and the
        fingers hold where they closed. Bullet keeps a cached contact point's
        normal in world axes and only refreshes its position; a held object never
        moves against the fingers, so its contacts with them are never renewed,
        and when the hand turns (the base turns about 180 degrees from a box to a
        basket) their normals end up the wrong way round. At release such a
        contact pulls the object against a finger: the finger cannot open (the
        contact takes its motor's 20 N) and carries the object off with it.
        Switching the hand's collisions off drops the cached contacts; the grasp
        constraint holds the object meanwhile, and :meth:`release` switches them
        back on, so the object meets the open fingers with fresh contacts.
        """
        c = self.cid
        ee_pos, ee_orn = self.link_pose(self.ee_link)
        ob_pos, ob_orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(ee_pos.tolist(), ee_orn.tolist())
        rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, ob_pos, ob_orn)
        self._grasp = pb.createConstraint(
            self.robot, self.ee_link, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_pos, [0, 0, 0],
            rel_orn, [0, 0, 0, 1], physicsClientId=c,
        )
        pb.changeConstraint(self._grasp, maxForce=200, physicsClientId=c)
        self._held = body
        self._held_rel = (rel_pos, rel_orn)
        self._hand_collides_with(body, False)
        closed = [s[0] for s in pb.getJointStates(self.robot, self.finger_idx, physicsClientId=c)]
        pb.setJointMotorControlArray(
            self.robot, self.finger_idx, pb.POSITION_CONTROL, targetPositions=closed,
            forces=[20.0] * 2, physicsClientId=c,
        )

    def release(self) -> None:
        """Let go of a held body (if any); it collides with the hand again."""
        if self._grasp is not None:
            pb.removeConstraint(self._grasp, physicsClientId=self.cid)
        if self._held is not None:
            self._hand_collides_with(self._held, True)
        self._grasp, self._held = None, None

    def _hand_collides_with(self, body: int, enable: bool) -> None:
        # Disabling a pair also removes its cached contact points (see attach).
        for link in (self.ee_link, *self.finger_idx):
            pb.setCollisionFilterPair(self.robot, body, link, -1, int(enable),
                                      physicsClientId=self.cid)

    @property
    def held(self) -> int | None:
        """The body id held in the hand, or None."""
        return self._held

    def place_held_at_hand(self) -> None:
        """Move a held body to its grasp pose relative to the palm (after instant arm moves)."""
        if self._held is None:
            return
        ee_pos, ee_orn = self.link_pose(self.ee_link)
        pos, orn = pb.multiplyTransforms(ee_pos.tolist(), ee_orn.tolist(), *self._held_rel)
        pb.resetBasePositionAndOrientation(self._held, pos, orn, physicsClientId=self.cid)

    # ------------------------------------------------------------------ sensors
    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the camera's eye position and its 3x3 rotation (columns: right, down, forward)."""
        eye, _ = self.link_pose(self.camera_link)
        _, _, yaw = self.base_pose()
        t = self.camera_tilt
        fwd = np.array([math.cos(yaw) * math.cos(t), math.sin(yaw) * math.cos(t), -math.sin(t)])
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        return eye + 0.035 * fwd, np.column_stack([right, down, fwd])

    def capture(self, near: float = 0.1, far: float = 5.0) -> Frame:
        """Render the robot's depth + colour camera (tilt :attr:`camera_tilt`)."""
        c = self.cid
        eye, rot = self.camera_pose()
        fwd, up = rot[:, 2], -rot[:, 1]
        view = pb.computeViewMatrix(eye.tolist(), (eye + fwd).tolist(), up.tolist(),
                                    physicsClientId=c)
        w, h = self.width, self.height
        proj = pb.computeProjectionMatrixFOV(self.fov, w / h, near, far, physicsClientId=c)
        _, _, rgba, zbuf, seg = pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=c
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(h, w)
        depth = far * near / (far - (far - near) * zbuf)
        if self.depth_noise > 0:
            depth = depth + self.rng.normal(0.0, self.depth_noise, depth.shape)
        depth[zbuf >= 1.0 - 1e-7] = 0.0  # nothing seen: no reading
        seg = np.asarray(seg, dtype=np.int64).reshape(h, w)
        self_mask = (seg & ((1 << 24) - 1)) == self.robot
        fy = (h / 2) / math.tan(math.radians(self.fov) / 2)
        cam_to_world = np.eye(4)
        cam_to_world[:3, :3], cam_to_world[:3, 3] = rot, eye
        return Frame(
            rgb=rgba[:, :, :3].copy(),
            depth=depth.astype(np.float32),
            intrinsics=(fy, fy, w / 2 - 0.5, h / 2 - 0.5),
            world_to_camera=np.linalg.inv(cam_to_world),
            self_mask=self_mask,
            sim_time=self.sim_time,
        )

    def overview(self, width: int = 480, height: int = 360) -> np.ndarray:
        """Render a third-person view of the arena (for frames and GIFs, not for perception)."""
        c = self.cid
        view = pb.computeViewMatrixFromYawPitchRoll([0.8, 0.45, 0.3], 4.3, 0, -50, 0, 2,
                                                    physicsClientId=c)
        proj = pb.computeProjectionMatrixFOV(55, width / height, 0.1, 20, physicsClientId=c)
        _, _, rgba, _, _ = pb.getCameraImage(
            width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=c,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def window_frame(self) -> np.ndarray:
        """Return what the pybullet window shows now (its camera, rendered by its OpenGL).

        Only with the window (``gui=True``); the frame has the window's size.
        """
        if not self.gui:
            raise MLNValueError("window_frame() needs the pybullet window (gui=True).")
        c = self.cid
        cam = pb.getDebugVisualizerCamera(physicsClientId=c)
        width, height, view, proj = int(cam[0]), int(cam[1]), cam[2], cam[3]
        _, _, rgba, _, _ = pb.getCameraImage(
            width, height, view, proj, renderer=pb.ER_BULLET_HARDWARE_OPENGL,
            flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=c,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    # ------------------------------------------------------------------ person
    def show_person(self, feet: np.ndarray, shoulder: np.ndarray, wrist: np.ndarray) -> None:
        """Draw the person standing at ``feet`` with the pointing arm shoulder -> wrist."""
        c = self.cid
        elbow = (shoulder + wrist) / 2

        def put(body: int, a: np.ndarray, b: np.ndarray) -> None:
            mid, d = (a + b) / 2, b - a
            d = d / (np.linalg.norm(d) + 1e-12)
            axis = np.cross([0, 0, 1.0], d)
            s = np.linalg.norm(axis)
            if s < 1e-9:
                q = [0, 0, 0, 1]
            else:
                ang = math.atan2(s, d[2])
                q = pb.getQuaternionFromAxisAngle((axis / s).tolist(), ang)
            pb.resetBasePositionAndOrientation(body, mid.tolist(), q, physicsClientId=c)

        parts = dict(self.person_parts)
        hip = np.array([feet[0], feet[1], 0.55])
        neck = np.array([feet[0], feet[1], shoulder[2]])
        put(parts["torso"], hip, neck)
        pb.resetBasePositionAndOrientation(parts["head"], (neck + [0, 0, 0.22]).tolist(),
                                           [0, 0, 0, 1], physicsClientId=c)
        put(parts["upper"], shoulder, elbow)
        put(parts["fore"], elbow, wrist)

    # ------------------------------------------------------------------ ground truth
    def true_position(self, body: int) -> np.ndarray:
        """Return a body's true world position (for the world's reward and for tests only)."""
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        return np.array(pos)

    def true_velocity_small(self, body: int, tol: float = 0.02) -> bool:
        """Return whether a body has (nearly) come to rest (m/s)."""
        lin, _ = pb.getBaseVelocity(body, physicsClientId=self.cid)
        return float(np.linalg.norm(lin)) < tol

    def object_in_basket(self, obj: int) -> int | None:
        """Return the index of the basket the object truly lies in, or None (world truth)."""
        p = self.true_position(self.objects[obj])
        for b, body in enumerate(self.baskets):
            q = self.true_position(body)
            half = BASKET_SIZE / 2 - BASKET_WALL
            _, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            yaw = pb.getEulerFromQuaternion(orn)[2]
            d = p[:2] - q[:2]
            local = np.array([math.cos(yaw) * d[0] + math.sin(yaw) * d[1],
                              -math.sin(yaw) * d[0] + math.cos(yaw) * d[1]])
            if np.all(np.abs(local) < half) and p[2] < BASKET_HEIGHT + 0.05:
                return b
        return None
