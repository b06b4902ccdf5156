"""The same safety on every backend: the workspace fence refuses the same goals with the same words on the simulator
and on the real driver stack, and every change safety makes to a command is published as a `clipped` event."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from nicol.hardware.commands import CommandStatus
from nicol.hardware.emulated.robot import build_emulated_robot
from nicol.hardware.interfaces import Robot, RobotEvent
from nicol.hardware.model.parts import HOME_ARM_RAD, arm_joint_names
from nicol.hardware.model.table import load_table
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.workspace import WorkspaceConfig, WorkspaceFence

SMALL_CAMERA = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=2.5, near_m=0.03)
GOALS = 60


def _sim() -> Robot:
    return SimRobot(SimConfig(cameras=CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA)))


BACKENDS: dict[str, Callable[[], Robot]] = {"sim": _sim, "emulated": build_emulated_robot}


def _random_goals(seed: int) -> np.ndarray:
    lower, upper = load_table().limits(arm_joint_names("right"))
    return np.random.default_rng(seed).uniform(lower, upper, size=(GOALS, 8))


def _refusals(robot: Robot, goals: np.ndarray) -> list[str | None]:
    """What the right arm answers to each goal, given from where it stands (a command never moves it here)."""
    answers: list[str | None] = []
    arm = robot.arms["right"]
    for goal in goals:
        handle = arm.move_to(goal)
        answers.append(handle.reason if handle.status is CommandStatus.FAILED else None)
        arm.stop()
    return answers


def test_the_fence_refuses_the_same_goals_with_the_same_words_on_the_sim_and_the_real_drivers() -> None:
    goals = _random_goals(seed=7)
    answers = {}
    for name, build in BACKENDS.items():
        with build() as robot:
            answers[name] = _refusals(robot, goals)
    assert answers["sim"] == answers["emulated"]
    refused = [reason for reason in answers["sim"] if reason is not None]
    assert len(refused) >= GOALS // 10  # random goals do leave the workspace
    assert all(reason.startswith("right arm: workspace fence: ") for reason in refused)
    fence = WorkspaceFence.from_config("right", WorkspaceConfig())
    home = np.array(HOME_ARM_RAD["right"])
    assert answers["sim"] == [fence.path_refusal(home, [goal]) for goal in goals]


def test_a_path_that_dips_below_the_table_is_refused_even_when_its_goal_is_inside() -> None:
    fence = WorkspaceFence.from_config("right", WorkspaceConfig())
    start = np.array([1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    goal = np.array([1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    goal[0], via = 1.5, start.copy()
    via[0] = 0.6  # the shoulder swings the hand down to the table and back
    assert fence.violation(goal) is None and fence.violation(via) is not None
    assert fence.path_refusal(start, [via, goal]) is not None
    assert fence.path_refusal(start, [goal]) is None


@pytest.fixture(params=sorted(BACKENDS))
def robot(request: pytest.FixtureRequest) -> Iterator[Robot]:
    with BACKENDS[request.param]() as connected:
        yield connected


def test_every_clip_is_published_with_what_was_asked_and_what_was_sent(robot: Robot) -> None:
    events: list[RobotEvent] = []
    robot.subscribe(events.append)
    robot.arms["right"].move_to([9.0, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1], speed_rad_s=50.0)
    robot.head.move_to(3.0, 0.5)
    robot.arms["left"].move_to([0.9, 0, 0, 0, 0, 0, 0, 0])  # the left hand would swing below the table
    clipped = [(event.subject, event.detail) for event in events if event.kind == "clipped"]
    assert ("right arm", "r_joint1 target 9.0000 rad outside its limits, sent 2.5000 rad") in clipped
    assert ("right arm", "speed 50.000 rad/s above the cap, sent 0.600 rad/s") in clipped
    assert any(subject == "head" and detail.startswith("joint_head_z target 3.0000 rad") for subject, detail in clipped)
    assert any(
        subject == "left arm" and detail.startswith("refused: left arm: workspace fence") for subject, detail in clipped
    )


def test_a_hand_closes_the_same_way_on_the_sim_and_the_real_drivers() -> None:
    """Both hands take the thumb's share of a close from one place: the same command sends the same targets."""
    sent = {}
    for name, build in BACKENDS.items():
        with build() as robot:
            hand = robot.hands["right"]
            sent[name] = [hand.close(amount).sent.targets_rad for amount in (1.0, 0.5)]
    np.testing.assert_allclose(sent["sim"], sent["emulated"])
