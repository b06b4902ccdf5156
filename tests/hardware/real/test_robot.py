"""The real driver stack on the emulated NICOL: connect, move, read back, grasp, e-stop, fence, and every bus fault.

Time passes only through `robot.clock.advance`, which moves the emulators' clock: no test waits for motion.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from nicol.hardware.commands import CommandHandle, CommandStatus
from nicol.hardware.emulated.robot import (
    EmptyRoom,
    EmulatedNicol,
    EmulatedRobot,
    EmulatedTimeSource,
    TimedSpeaker,
    build_emulated_robot,
)
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import RobotEvent
from nicol.hardware.model.parts import HAND_DOF_NAMES, HOME_ARM_RAD, arm_joint_names
from nicol.hardware.real.camera import CameraError, OpenCvCamera
from nicol.hardware.real.config import BusConfig, CameraDeviceConfig
from nicol.hardware.real.control_tables import PH54_200_S500_R, RH8D_ACTUATOR
from nicol.hardware.real.dynamixel_bus import BusPortError
from nicol.hardware.real.face_board import FaceBoard
from nicol.hardware.real.robot import RealRobot, WallTime, build_real_robot
from nicol.hardware.safety import JointTrajectory

PERIOD_S = 0.02
REACH = [1.2, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1]


def run_until_done(robot: EmulatedRobot, handle: CommandHandle[object], max_s: float = 5.0) -> None:
    steps = 0
    while not handle.done and steps * PERIOD_S < max_s:
        robot.clock.advance(PERIOD_S)
        steps += 1


def right_arm_servos(robot: EmulatedRobot) -> list[EmulatedServo]:
    return [robot.nicol.servo(name) for name in arm_joint_names("right")]


def emulated_positions(servos: list[EmulatedServo]) -> np.ndarray:
    return np.array([servo.position_tick for servo in servos])


def test_connect_puts_torque_on_holds_and_sets_the_speed_cap(robot: EmulatedRobot) -> None:
    for _, joint in robot.config.all_joints():
        servo = robot.nicol.servo(joint.name, "right" if joint.bus == "right_hand" else "left")
        assert servo.torque_enabled, joint.name
        assert servo.get("goal_position") == servo.get("present_position"), joint.name
    shoulder = robot.nicol.servo("r_joint1")
    assert shoulder.get("operating_mode") == 3
    assert shoulder.get("profile_velocity") == PH54_200_S500_R.speed_raw_from_rad_s(0.6)
    assert robot.nicol.servo("index", "left").get("target_speed") == RH8D_ACTUATOR.speed_raw_from_rad_s(3.0)
    np.testing.assert_allclose(robot.arms["right"].read_positions(), HOME_ARM_RAD["right"], atol=1e-4)
    np.testing.assert_allclose(robot.hands["left"].read(), -math.pi, atol=1e-3)


def test_move_and_read_back(robot: EmulatedRobot) -> None:
    arm = robot.arms["right"]
    handle = arm.move_to(REACH, speed_rad_s=0.5)
    assert handle.sent.speed_rad_s == 0.5
    run_until_done(robot, handle)
    assert handle.status is CommandStatus.SUCCEEDED
    np.testing.assert_allclose(arm.read_positions(), REACH, atol=0.02)
    from_emulator = robot.nicol.joint_positions_rad(robot.config.arms["right"].joints)
    np.testing.assert_allclose(from_emulator, arm.read_positions(), atol=1e-3)
    # the largest step, joint4's 0.5 rad, at 0.5 rad/s: 1 s of emulated time
    assert 1.0 - 1e-9 <= robot.clock.now_s() <= 1.1


def test_speed_and_limits_are_clamped_and_reported(robot: EmulatedRobot) -> None:
    handle = robot.arms["right"].move_to([9.0, 0, 0, 0, 0, 0, 0, 0], speed_rad_s=50.0)
    assert handle.sent.speed_rad_s == 0.6
    assert handle.sent.targets.clamped_joints == ("r_joint1",)
    assert handle.sent.targets.targets_rad[0] == 2.5


def test_follow_a_trajectory(robot: EmulatedRobot) -> None:
    arm = robot.arms["left"]
    start = np.array(HOME_ARM_RAD["left"])
    steps = np.array([[0, 0.1, 0, 0, 0, 0, 0, 0], [0, 0.2, -0.1, 0, 0, 0, 0.1, 0]])
    waypoints = start + steps
    handle = arm.follow(JointTrajectory(np.array([0.5, 1.0]), waypoints))
    run_until_done(robot, handle)
    assert handle.succeeded
    np.testing.assert_allclose(arm.read_positions(), waypoints[-1], atol=0.02)


def test_head_moves(robot: EmulatedRobot) -> None:
    handle = robot.head.move_to(0.4, 0.3)
    run_until_done(robot, handle)
    assert handle.succeeded
    np.testing.assert_allclose(robot.head.read(), [0.4, 0.3], atol=0.01)


def test_grasp_holds_at_the_grip_current_and_notices_a_pull(robot: EmulatedRobot) -> None:
    events: list[RobotEvent] = []
    robot.subscribe(events.append)
    hand = robot.real_hands["right"]
    robot.nicol.place_object("right", contact_rad=0.2)
    handle = hand.close()
    run_until_done(robot, handle)
    assert handle.succeeded and hand.holding() is not None and not hand.pulled
    np.testing.assert_allclose(hand.read(), 0.2, atol=0.01)  # the fingers rest on the object
    grip_ma = hand.config.grip_current_ma
    assert np.all(hand.read_currents_ma() >= grip_ma)
    assert np.all(hand.read_currents_ma() < grip_ma + 60.0)  # holds without squeezing harder
    for _ in range(10):
        robot.clock.advance(PERIOD_S)
    assert not hand.pulled  # holding still is not a pull
    robot.nicol.pull_object("right", drag_rad=0.3, extra_current_ma=200.0)
    robot.clock.advance(PERIOD_S)
    assert hand.pulled
    assert [event.kind for event in events] == ["grasped", "pulled"]
    robot.nicol.take_object("right")
    release = hand.open()
    run_until_done(robot, release)
    assert release.succeeded and hand.holding() is None and not hand.pulled


def test_closing_on_nothing_closes_fully_and_holds_nothing(robot: EmulatedRobot) -> None:
    hand = robot.hands["left"]
    handle = hand.close(0.5)
    run_until_done(robot, handle)
    assert handle.succeeded and hand.holding() is None
    np.testing.assert_allclose(hand.read()[1:], 0.0, atol=0.01)
    with pytest.raises(CommandError, match="no DoF pinky"):
        hand.set_targets({"pinky": 0.0})
    assert hand.dof_names == HAND_DOF_NAMES


def test_software_estop_stops_everything_within_one_tick(robot: EmulatedRobot) -> None:
    arm_move = robot.arms["right"].move_to(REACH)
    head_move = robot.head.move_to(0.5, 0.0)
    for _ in range(10):
        robot.clock.advance(PERIOD_S)
    robot.estop.trigger("test stop")
    robot.clock.advance(PERIOD_S)
    assert arm_move.status is CommandStatus.FAILED and "e-stop: test stop" in arm_move.reason
    assert head_move.status is CommandStatus.FAILED
    servos = right_arm_servos(robot)
    robot.emulated_time.settle()  # what the stopping tick sent is counted before the check
    writes = [len(servo.goal_writes()) for servo in servos]
    robot.clock.advance(PERIOD_S)  # the servos finish the step they were given
    held = emulated_positions(servos)
    for _ in range(20):
        robot.clock.advance(PERIOD_S)
    assert [len(servo.goal_writes()) for servo in servos] == writes  # nothing sent since the stop
    np.testing.assert_allclose(emulated_positions(servos), held, atol=1.0)  # within one motor tick
    refused = robot.arms["right"].move_to(REACH)
    assert refused.status is CommandStatus.FAILED and "e-stop" in refused.reason
    robot.estop.reset()
    again = robot.arms["right"].move_to(REACH)
    run_until_done(robot, again)
    assert again.succeeded


def test_a_physical_button_hook(robot: EmulatedRobot) -> None:
    pressed = [False]
    robot.estop.add_input("mushroom", lambda: pressed[0])
    move = robot.arms["left"].move_to([-1.2, 0.3, 0, 0, 0, 0, 0, 0])
    robot.clock.advance(PERIOD_S)
    pressed[0] = True
    robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.FAILED and "mushroom" in move.reason
    with pytest.raises(CommandError, match="still pressed"):
        robot.estop.reset()
    pressed[0] = False
    robot.estop.reset()
    assert not robot.estop.engaged


def test_the_fence_refuses_a_hand_below_the_table(robot: EmulatedRobot) -> None:
    below = [0.9, 0, 0, 0, 0, 0, 0, 0]  # swings the hand down to about z = 0.75 m
    handle = robot.arms["right"].move_to(below)
    assert handle.status is CommandStatus.FAILED
    assert "workspace fence" in handle.reason and "below the table top" in handle.reason
    waypoints = np.array([HOME_ARM_RAD["right"], below])
    follow = robot.arms["right"].follow(JointTrajectory(np.array([1.0, 2.0]), waypoints))
    assert follow.status is CommandStatus.FAILED and "workspace fence" in follow.reason
    assert not right_arm_servos(robot)[0].goal_writes()[1:]  # nothing was sent after connect


Fault = Callable[[EmulatedRobot], None]


def _nothing(robot: EmulatedRobot) -> None:
    """A fault that lasts: the servo stays broken while the test watches the arm."""


def _silent(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint2").silent = True


def _answers_again(robot: EmulatedRobot) -> None:
    for name in ("r_joint2", "r_joint3", "r_joint4"):
        servo = robot.nicol.servo(name)
        servo.silent = servo.corrupt_crc = False
        servo.reply_delay_s = 0.0


def _corrupt(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint3").corrupt_crc = True


def _late(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint4").reply_delay_s = 0.3  # three times the emulated bus's reply timeout


def _overload(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint2").overload()


def _unplug(robot: EmulatedRobot) -> None:
    robot.nicol.buses["right_arm"].unplug()


def _wrist_silent(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint7").silent = True


@pytest.mark.parametrize(
    ("fault", "expected", "afterwards"),
    [
        (_silent, r"r_joint2 \(ID 2 on .*\): sync read failed after 3 tries: no status packet", _answers_again),
        (_corrupt, r"r_joint3 \(ID 3 on .*\): sync read failed after 3 tries: corrupt status packet", _answers_again),
        (_late, r"r_joint4 \(ID 4 on .*\): sync read failed", _answers_again),
        (_overload, r"r_joint2 \(ID 2 on .*\) reports overload", _nothing),
        (_unplug, r"the port failed during sync read", _nothing),
        (_wrist_silent, r"r_joint7 \(ID 32 on .*\): sync read failed", _nothing),
    ],
    ids=["silent", "corrupt-crc", "late", "overload", "port-vanished", "wrist-on-hand-bus"],
)
def test_a_bus_fault_during_motion_fails_the_move_and_stops_the_arm(
    robot: EmulatedRobot, fault: Fault, expected: str, afterwards: Fault
) -> None:
    move = robot.arms["right"].move_to(REACH)
    for _ in range(10):
        robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.RUNNING
    fault(robot)
    robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.FAILED
    assert re.search(expected, move.reason), move.reason
    refused = robot.arms["right"].move_to(HOME_ARM_RAD["right"])
    assert refused.status is CommandStatus.FAILED and refused.reason
    afterwards(robot)
    servos = right_arm_servos(robot)
    for _ in range(3):
        robot.clock.advance(PERIOD_S)
    stopped = emulated_positions(servos)
    for _ in range(5):
        robot.clock.advance(PERIOD_S)
    np.testing.assert_allclose(emulated_positions(servos), stopped, atol=1.0)  # the arm stays stopped
    assert robot.arms["left"].move_to(HOME_ARM_RAD["left"]).status is CommandStatus.RUNNING  # other buses still work


def test_a_transient_fault_clears_when_the_servo_answers_again(robot: EmulatedRobot) -> None:
    move = robot.arms["right"].move_to(REACH)
    robot.clock.advance(PERIOD_S)
    robot.nicol.servo("r_joint5").silent = True
    robot.clock.advance(PERIOD_S)
    assert move.status is CommandStatus.FAILED
    robot.nicol.servo("r_joint5").silent = False
    robot.clock.advance(PERIOD_S)
    again = robot.arms["right"].move_to(REACH)
    run_until_done(robot, again)
    assert again.succeeded


def test_disconnect_holds_even_after_ctrl_c() -> None:
    robot = build_emulated_robot()
    servos: list[EmulatedServo] = []
    with pytest.raises(KeyboardInterrupt), robot:
        servos = right_arm_servos(robot)
        robot.arms["right"].move_to(REACH)
        for _ in range(10):
            robot.clock.advance(PERIOD_S)
        raise KeyboardInterrupt
    assert not robot.is_connected
    for servo in servos:
        assert servo.torque_enabled and servo.get("goal_position") == servo.get("present_position")
    robot.disconnect()  # twice is fine


def test_wall_time_keeps_the_rate_and_counts_overruns() -> None:
    now = [10.0]
    slept: list[float] = []

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        now[0] += seconds

    wall = WallTime(clock=lambda: now[0], sleep=sleep)
    wall.wait(0.02)
    now[0] += 0.005  # the tick took 5 ms
    wall.wait(0.02)
    assert slept == pytest.approx([0.02, 0.015])
    now[0] += 0.05  # a tick far too long
    wall.wait(0.02)
    assert wall.overruns == 1 and len(slept) == 2


def test_build_real_robot_leaves_it_unconnected() -> None:
    from nicol.hardware.emulated.emulated_time import EmulatedTime
    from nicol.hardware.real.config import default_robot_config

    time = EmulatedTime()
    robot = build_real_robot(default_robot_config(), human_sensor=EmptyRoom(time), speaker=TimedSpeaker(time))
    assert robot.backend == "real" and not robot.is_connected
    robot.disconnect()  # nothing to close yet


def test_a_missing_port_is_named_and_nothing_stays_open() -> None:
    nicol = EmulatedNicol().start()
    try:
        config = nicol.config
        broken = config.model_copy(update={"buses": {**config.buses, "head": BusConfig(port="/dev/nicol-dxl-missing")}})
        robot = RealRobot(
            broken,
            speaker=TimedSpeaker(nicol.time),
            human_sensor=EmptyRoom(nicol.time),
            face_board=FaceBoard(config.face_board_port, reset_wait_s=0.0),
            cameras={},
            time_source=EmulatedTimeSource(nicol.time),
        )
        with pytest.raises(BusPortError, match="cannot open DYNAMIXEL bus /dev/nicol-dxl-missing"):
            robot.connect()
        assert not robot.is_connected
        assert all(not bus.bus.is_open for bus in robot.buses.values())
    finally:
        nicol.stop()


def test_a_camera_that_fails_to_open_closes_the_ones_already_open(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    video = tmp_path / "eye.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
    writer.write(np.zeros((24, 32, 3), dtype=np.uint8))
    writer.release()
    closed: list[str] = []
    real_close = OpenCvCamera.close

    def recording_close(camera: OpenCvCamera) -> None:
        closed.append(camera.name)
        real_close(camera)

    monkeypatch.setattr(OpenCvCamera, "close", recording_close)
    nicol = EmulatedNicol().start()
    try:
        config = nicol.config
        cameras = {
            "left_eye": CameraDeviceConfig(device=str(video), width_px=32, height_px=24),
            "right_eye": CameraDeviceConfig(device="/dev/nicol-camera-missing"),
        }
        robot = RealRobot(
            config.model_copy(update={"cameras": cameras}),
            speaker=TimedSpeaker(nicol.time),
            human_sensor=EmptyRoom(nicol.time),
            face_board=FaceBoard(config.face_board_port, reset_wait_s=0.0),
            time_source=EmulatedTimeSource(nicol.time),
        )
        with pytest.raises(CameraError, match="camera right_eye: cannot open device"):
            robot.connect()
        assert closed == ["left_eye"] and not robot.is_connected
        assert all(not bus.bus.is_open for bus in robot.buses.values()) and not robot.face_board.is_connected
    finally:
        nicol.stop()
