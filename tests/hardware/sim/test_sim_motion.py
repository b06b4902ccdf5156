"""Arms and head on the simulator: limits, speed caps, trajectories, determinism."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from nicol.hardware.commands import CommandStatus
from nicol.hardware.errors import CommandError
from nicol.hardware.safety import JointTrajectory
from nicol.hardware.sim.robot import SimRobot

from .conftest import small_config

PERIOD_S = 0.02


def run_until_done(robot: SimRobot, handle: object, timeout_s: float = 20.0) -> None:
    while not handle.done and robot.clock.now_s() < timeout_s:  # type: ignore[attr-defined]
        robot.clock.advance(PERIOD_S)


def test_targets_outside_the_limits_are_clamped_logged_and_never_exceeded(
    robot: SimRobot, caplog: pytest.LogCaptureFixture
) -> None:
    arm = robot.arms["right"]
    lower, upper = robot.world.kinematics.limits(arm.joint_names)
    asked = np.array([3.5, -2.5, 1.25, -0.8, 2.0, -1.1, 1.5, -1.5])  # joint1, 2, 5, 7, 8 beyond; inside the fence
    with caplog.at_level(logging.WARNING, logger="nicol.safety"):
        handle = arm.move_to(asked, speed_rad_s=1.0)
    sent = handle.sent.targets.targets_rad
    assert handle.sent.targets.clamped_joints == ("r_joint1", "r_joint2", "r_joint5", "r_joint7", "r_joint8")
    assert np.all(sent >= lower) and np.all(sent <= upper)
    assert sent[0] == upper[0] and sent[7] == lower[7]
    assert "r_joint1 target 3.5000 rad outside its limits" in caplog.text
    worst_excess = 0.0
    while not handle.done:
        robot.clock.advance(PERIOD_S)
        positions = arm.read_positions()
        worst_excess = max(worst_excess, float(np.max(positions - upper)), float(np.max(lower - positions)))
    assert handle.status is CommandStatus.SUCCEEDED
    assert worst_excess < 0.01
    np.testing.assert_allclose(arm.read_positions(), sent, atol=0.01)


def test_speed_cap_holds_even_when_a_faster_move_is_asked(robot: SimRobot) -> None:
    arm = robot.arms["right"]
    cap = robot.config.speed_caps.arm_speed_rad_s
    handle = arm.move_to([1.2, 0.8, -0.6, 1.0, 0.5, 0.5, 0.2, 0.1], speed_rad_s=10.0)
    assert handle.sent.speed_rad_s == cap
    previous, previous_s = arm.read_positions(), robot.clock.now_s()
    fastest = 0.0
    while not handle.done:
        robot.clock.advance(PERIOD_S)
        now, now_s = arm.read_positions(), robot.clock.now_s()
        fastest = max(fastest, float(np.max(np.abs(now - previous))) / (now_s - previous_s))
        previous, previous_s = now, now_s
    assert handle.succeeded
    assert cap * 0.8 < fastest <= cap * 1.05  # it moves near the cap, never meaningfully above it


def test_negative_speed_is_refused(robot: SimRobot) -> None:
    with pytest.raises(CommandError, match="speed must be a positive number"):
        robot.arms["left"].move_to(np.zeros(8), speed_rad_s=-1.0)


def test_trajectory_is_followed_and_slowed_to_the_cap(robot: SimRobot) -> None:
    arm = robot.arms["left"]
    start = arm.read_positions()
    goal = start + np.array([0.3, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    handle = arm.follow(JointTrajectory(np.array([0.1, 0.2]), np.array([(start + goal) / 2, goal])))
    needed_s = 0.8 / robot.config.speed_caps.arm_speed_rad_s
    assert handle.sent.duration_s == pytest.approx(needed_s)
    run_until_done(robot, handle)
    assert handle.succeeded
    np.testing.assert_allclose(arm.read_positions(), goal, atol=0.01)


def test_stop_cancels_the_move_and_holds(robot: SimRobot) -> None:
    arm = robot.arms["right"]
    handle = arm.move_to([1.2, 0.8, -0.6, 1.0, 0.5, 0.5, 0.2, 0.1])
    robot.clock.advance(0.5)
    arm.stop()
    assert handle.status is CommandStatus.CANCELLED
    held = arm.read_positions()
    robot.clock.advance(1.0)
    np.testing.assert_allclose(arm.read_positions(), held, atol=0.02)


def test_head_turns_within_its_limits(robot: SimRobot) -> None:
    handle = robot.head.move_to(3.0, -2.0)
    assert handle.sent.targets.clamped_joints == ("joint_head_z", "joint_head_y")
    run_until_done(robot, handle)
    yaw, pitch = robot.head.read()
    assert yaw == pytest.approx(np.pi / 2, abs=0.01) and pitch == pytest.approx(-0.583, abs=0.01)


def _record(seed: int) -> np.ndarray:
    with SimRobot(small_config(seed=seed)) as robot:
        robot.arms["right"].move_to([1.2, 0.8, -0.6, 1.0, 0.5, 0.5, 0.2, 0.1])
        robot.arms["left"].move_to([-1.2, -0.8, 0.6, -1.0, -0.5, -0.5, -0.2, -0.1])
        samples = []
        for _ in range(60):
            robot.clock.advance(PERIOD_S)
            samples.append(np.concatenate([robot.arms["right"].read_positions(), robot.arms["left"].read_positions()]))
        samples.append(robot.world.object_pose("grasp_object").position_m)
        return np.concatenate(samples)


def test_same_seed_gives_the_same_trajectory_bit_for_bit() -> None:
    first, second = _record(7), _record(7)
    assert first.tobytes() == second.tobytes()


def test_speech_completes_on_the_sim_clock(robot: SimRobot) -> None:
    handle = robot.speaker.say("Hello, nice to meet you")
    assert not handle.done
    robot.clock.advance(handle.sent.duration_s - 0.1)
    assert not handle.done
    robot.clock.advance(0.2)
    assert handle.succeeded
    assert any(event.kind == "robot_said" for event in robot.world.events)
