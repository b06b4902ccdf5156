"""Every fault the emulators offer, on the real driver stack: detected, reported once, stopped, and cheap.

Time passes only through `robot.clock.advance` (the emulated clock): no test waits for motion. How much a dead bus
costs is counted in the instructions its emulator receives, which the wall time follows.
"""

from __future__ import annotations

import re
import signal

import numpy as np
import pytest

from nicol.face.presets import preset
from nicol.hardware.commands import CommandHandle, CommandStatus
from nicol.hardware.emulated.robot import EmulatedRobot, build_emulated_robot
from nicol.hardware.interfaces import RobotEvent
from nicol.hardware.model.parts import HOME_ARM_RAD, arm_joint_names

PERIOD_S = 0.02
REACH = [1.2, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1]


def _events(robot: EmulatedRobot) -> list[RobotEvent]:
    events: list[RobotEvent] = []
    robot.subscribe(events.append)
    return events


def _advance(robot: EmulatedRobot, seconds: float) -> None:
    for _ in range(round(seconds / PERIOD_S)):
        robot.clock.advance(PERIOD_S)


def _until_done(robot: EmulatedRobot, handle: CommandHandle[object], max_s: float) -> float:
    """Advance until the handle is done; the robot time it took [s]."""
    started = robot.clock.now_s()
    while not handle.done and robot.clock.now_s() - started < max_s:
        robot.clock.advance(PERIOD_S)
    return robot.clock.now_s() - started


def _kinds(events: list[RobotEvent], kind: str) -> list[RobotEvent]:
    return [event for event in events if event.kind == kind]


def test_a_silent_servo_faults_its_bus_once_and_the_dead_bus_is_not_reread_every_tick(robot: EmulatedRobot) -> None:
    events = _events(robot)
    move = robot.arms["right"].move_to(REACH)
    _advance(robot, 0.2)
    robot.nicol.servo("r_joint2").silent = True
    emulator = robot.nicol.buses["right_arm"]
    robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.FAILED and "r_joint2 (ID 2" in move.reason
    before = emulator.instructions_received
    _advance(robot, 4.0)  # 200 ticks
    probes = emulator.instructions_received - before
    assert 3 <= probes <= 12  # single-attempt probes at growing intervals, not 3 tries x 200 ticks
    faults = _kinds(events, "bus_fault")
    port = robot.config.buses["right_arm"].port
    assert len(faults) == 1 and faults[0].subject == port and "bus right_arm faulted: r_joint2" in faults[0].detail
    errors = _kinds(events, "bus_error")
    assert 1 <= len(errors) <= 6  # rate-limited: at most one a second
    assert all(event.subject == port and "r_joint2 (ID 2" in event.detail for event in errors)
    assert any("more since the last report" in event.detail for event in errors)
    refused = robot.arms["right"].move_to(HOME_ARM_RAD["right"])
    assert refused.status is CommandStatus.FAILED and "r_joint2" in refused.reason
    other = robot.arms["left"].move_to(HOME_ARM_RAD["left"])
    assert other.status is CommandStatus.RUNNING  # the other buses still work
    robot.nicol.servo("r_joint2").silent = False
    _advance(robot, 1.1)  # the next probe finds it answering
    assert _kinds(events, "bus_recovered")
    again = robot.arms["right"].move_to(HOME_ARM_RAD["right"])
    _until_done(robot, again, 5.0)
    assert again.succeeded


@pytest.mark.parametrize(
    ("fault", "expected"),
    [
        ("corrupt_crc", r"r_joint3 \(ID 3 on .*\): sync read failed after 3 tries: corrupt status packet"),
        ("silent", r"r_joint3 \(ID 3 on .*\): sync read failed after 3 tries: no status packet"),
    ],
)
def test_communication_faults_are_published_as_bus_errors_naming_the_servo(
    robot: EmulatedRobot, fault: str, expected: str
) -> None:
    events = _events(robot)
    setattr(robot.nicol.servo("r_joint3"), fault, True)
    robot.clock.advance(PERIOD_S)
    errors = _kinds(events, "bus_error")
    assert len(errors) == 1 and re.search(expected, errors[0].detail), errors
    assert errors[0].subject == robot.config.buses["right_arm"].port


def test_a_servo_answering_after_its_timeout_is_stopped_at_once_and_never_trusted_while_late(
    robot: EmulatedRobot,
) -> None:
    events = _events(robot)
    move = robot.arms["right"].move_to(REACH)
    _advance(robot, 0.2)
    robot.nicol.servo("r_joint4").reply_delay_s = 0.3  # three times the emulated bus's reply timeout
    spent_s = _until_done(robot, move, 1.0)
    assert move.status is CommandStatus.FAILED and "r_joint4 (ID 4" in move.reason
    assert spent_s <= 1.0
    _advance(robot, 2.0)
    assert not _kinds(events, "bus_recovered")  # late replies are never read as answers to later requests
    assert robot.arms["right"].move_to(REACH).status is CommandStatus.FAILED
    assert robot.buses["right_arm"].bus.late_bytes > 0  # the late replies were dropped
    robot.nicol.servo("r_joint4").reply_delay_s = 0.0
    _advance(robot, 1.5)
    assert _kinds(events, "bus_recovered")
    again = robot.arms["right"].move_to(HOME_ARM_RAD["right"])
    _until_done(robot, again, 5.0)
    assert again.succeeded


def test_replies_late_within_the_timeout_overrun_the_tick_and_stop_the_part_within_a_second(
    robot: EmulatedRobot,
) -> None:
    events = _events(robot)
    move = robot.arms["right"].move_to(REACH)
    _advance(robot, 0.1)
    robot.nicol.servo("r_joint5").reply_delay_s = 0.05  # within the 0.1 s reply timeout, over the 0.02 s period
    spent_s = _until_done(robot, move, 2.0)
    assert move.status is CommandStatus.FAILED
    assert "r_joint5 (ID 5" in move.reason and "replies arrive late" in move.reason, move.reason
    assert spent_s <= 1.0
    _advance(robot, 2.0)  # still late: the probes do not count it as answering
    assert len(_kinds(events, "bus_fault")) == 1 and not _kinds(events, "bus_recovered")
    robot.nicol.servo("r_joint5").reply_delay_s = 0.0
    _advance(robot, 1.5)
    assert _kinds(events, "bus_recovered")


def test_an_overloaded_arm_servo_reports_its_hardware_error(robot: EmulatedRobot) -> None:
    events = _events(robot)
    move = robot.arms["right"].move_to(REACH)
    _advance(robot, 0.2)
    robot.nicol.servo("r_joint2").overload()
    robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.FAILED and "r_joint2 (ID 2" in move.reason and "overload" in move.reason
    assert "overload" in _kinds(events, "bus_fault")[0].detail


def test_an_overloaded_finger_fails_the_hand_command_naming_the_finger(robot: EmulatedRobot) -> None:
    hand = robot.real_hands["right"]
    close = hand.close()
    _advance(robot, 0.3)
    robot.nicol.servo("index", "right").overload()  # the RH8D actuator drops its torque
    spent_s = _until_done(robot, close, 10.0)
    assert close.status is CommandStatus.FAILED
    assert close.reason.startswith("right hand: index is "), close.reason
    assert "torque is off" in close.reason and "overload" in close.reason
    timeout_s = robot.config.control.finger_settle_timeout_s
    travel_s = 2 * np.pi / robot.config.speed_caps.hand_speed_rad_s
    assert spent_s <= travel_s + timeout_s + 0.2
    assert robot.hands["left"].close(0.5).status is CommandStatus.RUNNING  # the other hand is untouched


def test_a_finger_that_settles_late_but_within_the_timeout_succeeds(robot: EmulatedRobot) -> None:
    robot.nicol.servo("middle", "left").max_speed_rad_s = 2.0  # slower than the hand's 3 rad/s cap
    close = robot.hands["left"].close(0.8)
    _until_done(robot, close, 6.0)
    assert close.succeeded


def test_an_unplugged_bus_faults_once_and_the_robot_goes_on(robot: EmulatedRobot) -> None:
    events = _events(robot)
    head = robot.head.move_to(0.3, 0.6)
    robot.clock.advance(PERIOD_S)
    robot.nicol.buses["head"].unplug()
    _advance(robot, 2.0)
    assert head.status is CommandStatus.FAILED and "the port failed" in head.reason
    assert len(_kinds(events, "bus_fault")) == 1 and len(_kinds(events, "bus_error")) <= 3
    arm = robot.arms["left"].move_to([-1.2, -0.3, 0.2, -0.5, -0.2, -0.1, -0.1, 0.1])
    _until_done(robot, arm, 5.0)
    assert arm.succeeded


@pytest.mark.parametrize("fault", ["unplug", "go_silent", "reply_garbage"])
def test_a_failing_face_board_fails_the_face_command_and_nothing_else(robot: EmulatedRobot, fault: str) -> None:
    getattr(robot.nicol.face_board, fault)()
    shown = robot.face.show(preset("happiness"))
    assert shown.status is CommandStatus.FAILED and "face board" in shown.reason
    move = robot.arms["right"].move_to(REACH)
    _until_done(robot, move, 5.0)
    assert move.succeeded


def _interrupt_inside(robot: EmulatedRobot, bus: str, method: str) -> None:
    """The next `method` call of the bus's port raises KeyboardInterrupt, as Ctrl-C landing inside the SDK does."""
    handler = robot.buses[bus].bus._handler()
    original = getattr(handler, method)
    calls = [0]

    def interrupted(*args: object) -> object:
        calls[0] += 1
        if calls[0] == 1:
            raise KeyboardInterrupt
        return original(*args)

    setattr(handler, method, interrupted)


@pytest.mark.parametrize("method", ["readPort", "writePort"])
def test_ctrl_c_inside_a_transfer_leaves_the_port_free_and_every_servo_holding(method: str) -> None:
    robot = build_emulated_robot()
    servos = []
    with pytest.raises(KeyboardInterrupt), robot:
        servos = [robot.nicol.servo(name) for name in arm_joint_names("right")[:6]]
        robot.arms["right"].move_to(REACH)
        _advance(robot, 0.3)
        _interrupt_inside(robot, "right_arm", method)
        interrupted_s = robot.nicol.time.now_s()
        _advance(robot, 0.1)
    assert not robot.is_connected
    assert not robot.buses["right_arm"].bus.is_open
    for servo in servos:
        assert servo.torque_enabled
        assert servo.get("goal_position") == servo.get("present_position"), servo.dxl_id
        assert servo.goal_writes()[-1].time_s >= interrupted_s  # the hold goal was sent at disconnect


def test_a_dead_servo_does_not_cost_the_others_on_its_bus_their_hold_goals() -> None:
    robot = build_emulated_robot()
    with robot:
        servos = [robot.nicol.servo(name) for name in arm_joint_names("right")[:6]]
        robot.arms["right"].move_to(REACH)
        _advance(robot, 0.3)
        robot.nicol.servo("r_joint6").silent = True
        _advance(robot, 0.2)
        disconnect_s = robot.nicol.time.now_s()
    for servo in servos[:5]:
        assert servo.goal_writes()[-1].time_s == disconnect_s, servo.dxl_id  # a hold goal, sent at disconnect
        assert abs(servo.get("goal_position") - servo.get("present_position")) <= 1, servo.dxl_id


class _TerminatedError(Exception):
    """What a SIGTERM-style handler raises to end a run."""


def test_a_signal_landing_inside_a_bus_transfer_leaves_every_servo_holding() -> None:
    robot = build_emulated_robot()
    servos = []
    signaled_s = 0.0
    previous = signal.signal(signal.SIGALRM, _raise_terminated)
    try:
        with pytest.raises(_TerminatedError), robot:
            servos = [robot.nicol.servo(name) for name in arm_joint_names("right")[:6]]
            robot.arms["right"].move_to(REACH)
            _advance(robot, 0.3)
            robot.nicol.servo("r_joint1").reply_delay_s = 0.08  # the driver waits inside the SDK for it ...
            robot.nicol.servo("r_joint1").late_replies = 1
            signaled_s = robot.nicol.time.now_s()
            signal.setitimer(signal.ITIMER_REAL, 0.02)  # ... when the signal arrives
            _advance(robot, 0.2)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    assert not robot.is_connected
    for servo in servos:
        assert servo.torque_enabled
        assert servo.get("goal_position") == servo.get("present_position"), servo.dxl_id
        assert servo.goal_writes()[-1].time_s >= signaled_s  # the hold goal was sent at disconnect


def _raise_terminated(signum: int, frame: object) -> None:
    raise _TerminatedError
