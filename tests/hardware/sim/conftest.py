"""Shared set-up for the simulator tests: a small, fast configuration, and the right hand's grasp sequence."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from nicol.hardware.commands import CommandHandle
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import HOME_ARM_RAD
from nicol.hardware.safety import GuardedTargets
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.grasp import grasp_pose, solve_arm
from nicol.hardware.sim.parts import SimArm
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig

PERIOD_S = 0.02
SMALL_CAMERA = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=2.5, near_m=0.03)


def small_config(**changes: object) -> SimConfig:
    cameras = CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA)
    return SimConfig(cameras=cameras).model_copy(update=changes)


@pytest.fixture
def robot() -> Iterator[SimRobot]:
    with SimRobot(small_config()) as sim_robot:
        yield sim_robot


def run_until(robot: SimRobot, done: Callable[[], bool], timeout_s: float = 5.0) -> None:
    """Tick the simulator until `done()` (bounded: fails the test after `timeout_s` of sim time)."""
    deadline = robot.clock.now_s() + timeout_s
    while not done() and robot.clock.now_s() < deadline:
        robot.clock.advance(PERIOD_S)
    assert done(), f"not done within {timeout_s} s"


def grasp_joints(kinematics: Kinematics, item: ObjectConfig) -> tuple[np.ndarray, np.ndarray]:
    """Right arm joints 6 cm back from the grasp pose on `item`, and at it (a short, nearly straight approach)."""
    home = list(HOME_ARM_RAD["right"])
    before = solve_arm(kinematics, "right", grasp_pose(kinematics, "right", item, back_off_m=0.06), home)
    return before, solve_arm(kinematics, "right", grasp_pose(kinematics, "right", item), before)


def approach_and_close(robot: SimRobot, before: np.ndarray, at: np.ndarray) -> CommandHandle[GuardedTargets]:
    """Put the right arm at `before`, move it to `at` and close the hand there; the finished close's handle."""
    arm = robot.arms["right"]
    assert isinstance(arm, SimArm)
    arm.teleport(before)
    robot.clock.advance(0.1)
    approach = arm.move_to(at)
    run_until(robot, lambda: approach.done)
    assert approach.succeeded
    close = robot.hands["right"].close()
    run_until(robot, lambda: close.done)
    return close
