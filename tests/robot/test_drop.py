"""Dropping: an opened hand lets the object go, however the hand turned while holding it.

The missed drop recorded in bench/RESULTS.md (session 4): Bullet keeps a cached
contact point's normal in world axes, a held object never moves against the
fingers, so after the trip's half turn the contacts between the fingers and the
object pointed the wrong way; at release one of them stopped a finger opening
and the object hung on it until the arm swung it over a basket wall.
"""

import math

import numpy as np
import pybullet as pb

from robot import assets
from robot.acting import SorterRobot
from robot.arm import ik_down
from robot.env import SorterRobotEnv
from robot.scene import BOX_SIZE, OBJECT_HEIGHT, approach_pose, random_scene
from robot.sim import TIME_STEP

# Offsets (m) of the object from the grasp point along the fingers' closing axis;
# the open hand takes up to 0.025 either way. Half of them left the object hanging
# in the open hand before the fix.
OFFSETS = np.linspace(-0.024, 0.024, 9)


def _grasp_turn_and_release(sim, offset):
    """Grasp O1 ``offset`` off centre, turn the robot half a turn, open the hand.

    Returns the finger openings after release and how far the object fell.
    """
    spec = random_scene(0)
    x, y, _ = spec.poses[0]
    sim.place_scene(type(spec)(spec.colors, spec.poses, approach_pose(0, (x, y))))
    c, obj = sim.cid, sim.objects[0]
    robot = SorterRobot(sim, None, seed=0)
    grasp = np.array([x, y, BOX_SIZE + OBJECT_HEIGHT - 0.035])
    pre = grasp + [0.0, 0.0, 0.12]
    robot._execute(robot._plan(ik_down(pre, sim.base_pose())))
    _, orn = sim.link_pose(sim.ee_link)
    closing_axis = np.array(pb.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)[:, 1]
    xy = np.array([x, y]) + offset * closing_axis[:2]
    pb.resetBasePositionAndOrientation(
        obj, [*xy, BOX_SIZE + OBJECT_HEIGHT / 2 + 0.001], [0, 0, 0, 1], physicsClientId=c
    )
    robot._execute(robot._straight(pre, grasp, ignore=(obj,)), speed=0.5)
    sim.set_fingers(0.0, force=15.0)
    sim.step(int(0.6 / TIME_STEP))
    assert all(sim.finger_contacts(obj)), offset  # a real grasp: the physics closed both
    sim.attach(obj)
    robot._execute(robot._straight(grasp, pre, ignore=(obj, sim.boxes[0])), speed=0.5)
    # The trip from a box to a basket turns the base about half a turn. Turned
    # instantly here, so that no contact between hand and object is renewed on the
    # way: the worst case of a carry.
    pos, quat = pb.getBasePositionAndOrientation(sim.robot, physicsClientId=c)
    yaw = pb.getEulerFromQuaternion(quat)[2] + math.pi
    pb.resetBasePositionAndOrientation(
        sim.robot, pos, pb.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=c
    )
    sim.place_held_at_hand()
    sim.step(24)
    z0 = sim.true_position(obj)[2]
    # What SorterRobot.drop does: open the hand, then let go.
    sim.set_fingers(assets.FINGER_TRAVEL)
    sim.step(int(0.15 / TIME_STEP))
    sim.release()
    sim.step(int(0.4 / TIME_STEP))
    fingers = [s[0] for s in pb.getJointStates(sim.robot, sim.finger_idx, physicsClientId=c)]
    return fingers, z0 - sim.true_position(obj)[2], any(sim.finger_contacts(obj))


def test_the_open_hand_lets_go_after_a_half_turn(sim):
    stuck = []
    for offset in OFFSETS:
        fingers, fell, touching = _grasp_turn_and_release(sim, float(offset))
        opened = min(fingers) > assets.FINGER_TRAVEL - 0.003
        # Let go from about 0.37 m, the object lies on the floor 0.4 s later.
        if not (opened and fell > 0.3 and not touching):
            stuck.append((round(float(offset), 3), [round(float(f), 4) for f in fingers],
                          round(float(fell), 3)))
    assert not stuck, f"held in the open hand (offset, finger openings, fall): {stuck}"


def test_the_recorded_missed_drop_now_lands_in_its_basket():
    # bench_robot.py --curve-only --curve-episodes 8 --train-episodes 1 --ties models
    # --random-colors --seed 2, episode 5 (the sixth reset after reset(seed=2); the
    # env's randomness is drawn only at reset): O1 was carried to B1 and lost.
    with SorterRobotEnv(random_start=True, max_steps=40) as env:
        env.reset(seed=2)
        for _ in range(5):
            obs, info = env.reset()
        assert obs.tolist() == [0, 0, 0, 0, 0, 2, 3, 2, 2, 2, 3], (
            "the seeded episode changed: re-derive the recorded drop"
        )
        for option in (0, 5):  # Pickup at O1, Goto(B1)
            _, _, _, _, info = env.step(option)
            assert info["failure"] == "", info
        _, reward, _, _, info = env.step(1)  # Drop
        assert info["failure"] == "" and reward == 50.0, info
        assert info["true_in_basket"][0] == 0
