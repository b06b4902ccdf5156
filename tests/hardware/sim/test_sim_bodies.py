"""NICOL's bodies in pybullet: merged fixed links, and every frame still where the model puts it."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.errors import SimulationError
from nicol.hardware.model.parts import FACE_DISPLAY_LINK, SIDES, arm_joint_names, hand_joint_names
from nicol.hardware.sim.robot import SimRobot

FRAME_TOLERANCE = 1e-5  # pybullet keeps poses in single precision


def test_fixed_links_are_merged_so_only_moving_links_are_simulated(robot: SimRobot) -> None:
    client, bodies = robot.world.client, robot.world.bodies
    assert client.getNumJoints(bodies.frame) == 2  # head yaw and pitch
    for side in SIDES:
        assert client.getNumJoints(bodies.arms[side]) == 8
        assert client.getNumJoints(bodies.hands[side]) == len(hand_joint_names(side))
    for frame in ("r_tool0", "left_eye_cam", "head_tool1_link", FACE_DISPLAY_LINK, "realsense_color_optical_frame"):
        assert frame in bodies.merged
    with pytest.raises(SimulationError, match="merged into a moving link"):
        bodies.link("r_tool0")


def test_every_frame_equals_the_kinematic_model(robot: SimRobot) -> None:
    world = robot.world
    rng = np.random.default_rng(3)
    names = [*arm_joint_names("right"), *arm_joint_names("left"), "joint_head_z", "joint_head_y"]
    names += [*hand_joint_names("right"), *hand_joint_names("left")]
    lower, upper = world.kinematics.limits(names)
    for _ in range(3):
        values = dict(zip(names, rng.uniform(lower, upper).tolist(), strict=True))
        world.reset_joints(values)
        world.kinematics.set_joints(values)
        world.prepare_render()  # the hands follow their palms
        frames = [*world.bodies.links, *world.bodies.merged]
        worst = max(
            float(np.abs(world.frame_pose(name).matrix() - world.kinematics.frame_pose(name)).max()) for name in frames
        )
        assert worst < FRAME_TOLERANCE
    assert len(frames) == len(world.kinematics.table.links) + 1  # every link of the table, and the face panel
