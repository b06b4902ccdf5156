"""The emulated NICOL: every bus on its own pty, the speaker timed on the emulated clock, the same run every time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.commands import CommandStatus
from nicol.hardware.emulated.robot import EmulatedNicol, HandoverPartner, build_emulated_robot
from nicol.hardware.errors import CommandError
from nicol.hardware.real.config import default_robot_config

REACH = [1.1, 0.2, -0.3, 0.6, 0.1, 0.2, 0.1, -0.2]


def test_every_bus_gets_its_own_port() -> None:
    nicol = EmulatedNicol().start()
    try:
        config = nicol.config
        ports = {bus.port for bus in config.buses.values()}
        assert len(ports) == len(default_robot_config().buses) == 5
        assert all(port.startswith("/dev/pts/") for port in ports)
        assert config.face_board_port == nicol.face_board.port
        assert len(nicol.buses["right_hand"].servos) == 2 + 5  # the wrist and the fingers
        assert nicol.servo("index", "left").dxl_id == 46
        with pytest.raises(CommandError, match="say which side"):
            nicol.servo("index")
        with pytest.raises(CommandError, match="no emulated servo drives 'r_joint9'"):
            nicol.servo("r_joint9")
    finally:
        nicol.stop()


def test_speech_lasts_on_the_emulated_clock_and_nobody_is_seen() -> None:
    with build_emulated_robot() as robot:
        handle = robot.speaker.say("Please take the cup")
        assert math.isclose(handle.sent.duration_s, 0.25 + 60.0 * 4 / 160.0)
        robot.clock.advance(1.0)
        assert handle.status is CommandStatus.RUNNING and 0.5 < handle.progress < 1.0
        robot.clock.advance(1.0)
        assert handle.succeeded
        cut = robot.speaker.say("A longer sentence that will be cut")
        robot.stop_all()
        assert cut.status is CommandStatus.CANCELLED
        seen = robot.human_sensor.sense()
        assert seen.face_position_m is None and seen.time_s == pytest.approx(robot.clock.now_s())


def test_the_face_board_is_driven_through_its_emulator() -> None:
    from nicol.face.presets import preset

    with build_emulated_robot() as robot:
        shown = robot.face.show(preset("happiness"))
        assert shown.succeeded
        assert robot.nicol.face_board.frame == preset("happiness")


def _run(commands: int) -> list[tuple[float, int]]:
    with build_emulated_robot() as robot:
        move = robot.arms["right"].move_to(REACH)
        for _ in range(commands):
            robot.clock.advance(0.02)
        assert move.status in (CommandStatus.RUNNING, CommandStatus.SUCCEEDED)
        robot.emulated_time.settle()  # the last tick's goals are sent, but maybe not served yet
        servo = robot.nicol.servo("r_joint4")
        return [(write.time_s, write.value) for write in servo.goal_writes()]


def test_the_same_commands_give_the_same_run() -> None:
    first, second = _run(40), _run(40)
    assert first == second
    assert len(first) > 30
    ticks = np.array([value for _, value in first])
    assert np.all(np.diff(ticks) >= 0)  # joint4 moves one way only


def test_a_handover_partner_pulls_after_the_grasp_and_takes_the_object() -> None:
    with build_emulated_robot() as robot:
        partner = HandoverPartner(robot.nicol, "right", contact_rad=0.1, pull_after_s=0.5)
        robot.add_ticker(partner.tick)
        robot.subscribe(partner.on_event)
        hand = robot.hands["right"]
        close = hand.close()
        while not close.done:
            robot.clock.advance(0.02)
        assert hand.holding() is not None and not hand.pulled
        for _ in range(30):
            robot.clock.advance(0.02)
        assert partner.pulled and hand.pulled
        release = hand.open()
        while not release.done:
            robot.clock.advance(0.02)
        assert partner.taken and release.succeeded and hand.holding() is None
        again = hand.close(0.5)
        while not again.done:
            robot.clock.advance(0.02)
        assert hand.holding() is None  # nothing left between the fingers
