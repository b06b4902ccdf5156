"""The e-stop behaves the same on every backend: it stops motion and speech, latches, and is published once."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from nicol.hardware.commands import CommandStatus
from nicol.hardware.emulated.robot import build_emulated_robot
from nicol.hardware.interfaces import Robot, RobotEvent
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot

PERIOD_S = 0.02
SMALL_CAMERA = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=2.5, near_m=0.03)
REACH = {"right": [1.2, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1], "left": [-1.2, -0.3, 0.2, -0.5, -0.2, -0.1, -0.1, 0.1]}


def _sim() -> Robot:
    return SimRobot(SimConfig(cameras=CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA)))


BACKENDS: dict[str, Callable[[], Robot]] = {"sim": _sim, "emulated": build_emulated_robot}


@pytest.fixture(params=sorted(BACKENDS))
def robot(request: pytest.FixtureRequest) -> Iterator[Robot]:
    with BACKENDS[request.param]() as connected:
        yield connected


def _events(robot: Robot) -> list[RobotEvent]:
    events: list[RobotEvent] = []
    robot.subscribe(events.append)
    return events


def test_stop_all_stops_motion_and_speech_and_refuses_everything_new(robot: Robot) -> None:
    events = _events(robot)
    arm = robot.arms["right"].move_to(REACH["right"])
    head = robot.head.move_to(0.4, 0.5)
    hand = robot.hands["left"].close(0.6)
    speech = robot.speaker.say("Hello, I will hand you the cup now")
    for _ in range(5):
        robot.clock.advance(PERIOD_S)
    assert robot.estop_reason() is None
    robot.stop_all("operator pressed stop")
    assert robot.estop_reason() == "operator pressed stop"
    for handle in (arm, head, hand):  # the caller stopped them: cancelled, saying why
        assert handle.status is CommandStatus.CANCELLED and handle.reason == "e-stop: operator pressed stop"
    assert speech.status is CommandStatus.CANCELLED
    refused = [
        robot.arms["left"].move_to(REACH["left"]),
        robot.arms["right"].move_to(REACH["right"]),
        robot.head.move_to(0.0, 0.6),
        robot.hands["right"].open(),
        robot.hands["right"].close(),
        robot.hands["left"].set_targets({"index": 0.0}),
        robot.speaker.say("Are you there?"),
    ]
    for handle in refused:
        assert handle.status is CommandStatus.FAILED and handle.reason == "e-stop: operator pressed stop", handle
    held = robot.arms["right"].read_positions()
    for _ in range(25):
        robot.clock.advance(PERIOD_S)
    np.testing.assert_allclose(robot.arms["right"].read_positions(), held, atol=0.02)  # it stays where it stopped
    robot.stop_all("pressed again")
    assert robot.estop_reason() == "operator pressed stop"
    estops = [event for event in events if event.kind == "estop"]
    assert [(event.subject, event.detail) for event in estops] == [("robot", "operator pressed stop")]


def test_a_stop_triggered_from_another_thread_acts_before_the_next_period(robot: Robot) -> None:
    events = _events(robot)
    move = robot.arms["left"].move_to(REACH["left"])
    speech = robot.speaker.say("A long sentence that the stop will cut short")
    robot.clock.advance(PERIOD_S)
    button = threading.Thread(target=robot.estop.trigger, args=("console stop",))
    button.start()
    button.join()
    robot.clock.advance(PERIOD_S)  # a stop the program did not ask for: the running command fails
    assert move.status is CommandStatus.FAILED and move.reason == "e-stop: console stop"
    assert speech.status is CommandStatus.CANCELLED
    assert robot.speaker.say("again").reason == "e-stop: console stop"
    assert [event.detail for event in events if event.kind == "estop"] == ["console stop"]


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_the_latch_holds_until_disconnect(backend: str) -> None:
    robot = BACKENDS[backend]()
    with robot:
        robot.stop_all("end of session")
        for _ in range(3):
            robot.clock.advance(PERIOD_S)
        assert robot.arms["right"].move_to(REACH["right"]).status is CommandStatus.FAILED
    assert robot.estop_reason() == "end of session"  # still readable for the run's summary


def test_a_new_sim_session_starts_released() -> None:
    robot = _sim()
    with robot:
        robot.stop_all("end of session")
    with robot:
        assert robot.estop_reason() is None
        assert robot.arms["right"].move_to(REACH["right"]).status is CommandStatus.RUNNING


def test_an_estopped_hand_keeps_its_grip() -> None:
    with build_emulated_robot() as robot:
        events = _events(robot)
        robot.nicol.place_object("right", contact_rad=0.2)
        close = robot.hands["right"].close()
        while not close.done:
            robot.clock.advance(PERIOD_S)
        assert close.succeeded and robot.hands["right"].holding() is not None
        robot.stop_all("participant reached in")
        opened = robot.hands["right"].open()
        assert opened.status is CommandStatus.FAILED and opened.reason == "e-stop: participant reached in"
        assert robot.hands["right"].holding() is not None
        assert "released" not in [event.kind for event in events]
