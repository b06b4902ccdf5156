"""Each part's fault is an incident when it happens, naming the part, and stops what the part was doing.

The real driver stack on the emulators, stepped on the emulated clock: a fault is switched on while a skill action
drives the part, and the `part_fault` incident must come within `NOTICED_WITHIN_S` of robot time.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from nicol.hardware.emulated.robot import EmulatedRobot
from nicol.hardware.interfaces import INCIDENT_KINDS, RobotEvent
from nicol.hardware.model.parts import HOME_ARM_RAD
from nicol.skills.action import CommandAction, SkillAction, SkillStatus
from nicol.skills.toolbox import Skills

PERIOD_S = 0.02
NOTICED_WITHIN_S = 0.5
REACH = [1.2, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1]


def _incidents(robot: EmulatedRobot) -> list[RobotEvent]:
    events: list[RobotEvent] = []
    robot.subscribe(events.append)
    return events


def _part_faults(events: list[RobotEvent], subject: str) -> list[RobotEvent]:
    return [event for event in events if event.kind == "part_fault" and event.subject == subject]


def _tick_until(robot: EmulatedRobot, done: Callable[[], bool], max_s: float) -> None:
    started = robot.clock.now_s()
    while not done() and robot.clock.now_s() - started < max_s:
        robot.clock.advance(PERIOD_S)


def _poll(robot: EmulatedRobot, action: SkillAction[object], seconds: float) -> None:
    """Tick and poll the action as a leaf does, for `seconds` of robot time or until it ends."""
    _tick_until(robot, lambda: action.poll() is not SkillStatus.RUNNING, seconds)


def test_part_fault_is_an_incident_kind() -> None:
    assert "part_fault" in INCIDENT_KINDS


def _silent(robot: EmulatedRobot, joint: str) -> None:
    robot.nicol.servo(joint).silent = True


def _late(robot: EmulatedRobot, joint: str) -> None:
    robot.nicol.servo(joint).reply_delay_s = 0.3


def _overload(robot: EmulatedRobot, joint: str) -> None:
    robot.nicol.servo(joint).overload()


@pytest.mark.parametrize(("joint", "fault"), [("r_joint4", _late), ("r_joint2", _silent), ("r_joint5", _overload)])
def test_an_arm_joint_fault_is_an_incident_naming_the_joint_and_fails_the_motion(
    robot: EmulatedRobot, joint: str, fault: Callable[[EmulatedRobot, str], None]
) -> None:
    events = _incidents(robot)
    reach = CommandAction("reach", robot.arms["right"].move_to(REACH))
    _poll(robot, reach, 0.2)
    fault_s = robot.clock.now_s()
    fault(robot, joint)
    _poll(robot, reach, 1.0)
    found = _part_faults(events, joint)
    assert len(found) == 1, [event for event in events if event.kind in INCIDENT_KINDS]
    assert found[0].time_s - fault_s <= NOTICED_WITHIN_S
    assert reach.status is SkillStatus.FAILED
    assert reach.reason.startswith(f"right arm: {joint} is out of action: {joint} (ID "), reach.reason
    held = robot.arms["right"].read_positions()
    robot.clock.advance(0.5)
    assert np.allclose(robot.arms["right"].read_positions()[:6], held[:6], atol=0.02)  # it holds
    assert robot.arms["left"].move_to(HOME_ARM_RAD["left"]).status.value == "running"  # the other arm goes on


def test_an_overloaded_finger_is_an_incident_at_once_and_fails_the_hand_command_naming_the_finger(
    robot: EmulatedRobot,
) -> None:
    events = _incidents(robot)
    close = CommandAction("close the right hand", robot.hands["right"].close())
    _poll(robot, close, 0.3)
    fault_s = robot.clock.now_s()
    robot.nicol.servo("index", "right").overload()  # the RH8D actuator drops its torque; no alert bit
    _poll(robot, close, NOTICED_WITHIN_S)
    found = _part_faults(events, "right hand index")
    assert len(found) == 1 and found[0].time_s - fault_s <= NOTICED_WITHIN_S, events
    assert "torque" in found[0].detail
    assert close.status is SkillStatus.FAILED
    assert close.reason.startswith("right hand: index is out of action: "), close.reason
    assert "torque is off" in close.reason and "overload" in close.reason
    wrist = robot.arms["right"].move_to(REACH)  # joints 7 and 8 are on the hand's bus
    assert wrist.status.value == "failed" and wrist.reason.startswith("right arm: bus right_hand stopped: index (ID")
    assert robot.hands["left"].close(0.5).status.value == "running"  # the other hand is untouched


def test_an_overloaded_finger_of_an_idle_hand_is_an_incident_too(robot: EmulatedRobot) -> None:
    events = _incidents(robot)
    robot.clock.advance(0.1)
    fault_s = robot.clock.now_s()
    robot.nicol.servo("thumb_flexion", "left").overload()
    _tick_until(robot, lambda: bool(_part_faults(events, "left hand thumb_flexion")), 1.0)
    found = _part_faults(events, "left hand thumb_flexion")
    assert found and found[0].time_s - fault_s <= NOTICED_WITHIN_S
    refused = robot.hands["left"].close()
    assert refused.status.value == "failed" and "thumb_flexion" in refused.reason


def _unplug_head(robot: EmulatedRobot) -> None:
    robot.nicol.buses["head"].unplug()


def _silence_head(robot: EmulatedRobot) -> None:
    robot.nicol.servo("joint_head_y").silent = True


@pytest.mark.parametrize("fault", [_unplug_head, _silence_head], ids=["unplugged", "silent"])
def test_a_head_fault_is_an_incident_naming_the_head_and_fails_the_gaze(
    robot: EmulatedRobot, fault: Callable[[EmulatedRobot], None]
) -> None:
    events = _incidents(robot)
    skills = Skills(robot, np.random.default_rng(0))
    look = skills.social.look_at([0.9, 0.4, 1.4])
    _poll(robot, look, 0.1)
    assert look.status is SkillStatus.RUNNING
    fault_s = robot.clock.now_s()
    fault(robot)
    _poll(robot, look, NOTICED_WITHIN_S)
    found = _part_faults(events, "head")
    assert len(found) == 1 and found[0].time_s - fault_s <= NOTICED_WITHIN_S, events
    assert look.status is SkillStatus.FAILED and "head: " in look.reason, look.reason


@pytest.mark.parametrize("fault", [_unplug_head, _silence_head], ids=["unplugged", "silent"])
def test_a_fault_of_the_idle_head_is_an_incident_when_it_happens(
    robot: EmulatedRobot, fault: Callable[[EmulatedRobot], None]
) -> None:
    events = _incidents(robot)
    robot.clock.advance(0.1)
    fault_s = robot.clock.now_s()
    fault(robot)
    _tick_until(robot, lambda: bool(_part_faults(events, "head")), 1.0)
    found = _part_faults(events, "head")
    assert found and found[0].time_s - fault_s <= NOTICED_WITHIN_S


@pytest.mark.parametrize("fault", ["unplug", "go_silent", "reply_garbage"])
def test_a_face_board_fault_is_an_incident_when_it_happens_and_the_face_then_refuses_at_once(
    robot: EmulatedRobot, fault: str
) -> None:
    events = _incidents(robot)
    skills = Skills(robot, np.random.default_rng(0))
    smile = skills.social.show_expression("happiness", 1)
    assert smile.status is SkillStatus.SUCCEEDED
    robot.clock.advance(0.1)
    fault_s = robot.clock.now_s()
    getattr(robot.nicol.face_board, fault)()
    _tick_until(robot, lambda: bool(_part_faults(events, "face")), 1.0)
    found = _part_faults(events, "face")
    assert len(found) == 1 and found[0].time_s - fault_s <= NOTICED_WITHIN_S, events
    assert "face board" in found[0].detail
    frown = skills.social.show_expression("sadness", 1)
    assert frown.status is SkillStatus.FAILED and "face board" in frown.reason
    _tick_until(robot, lambda: False, 1.0)
    assert len(_part_faults(events, "face")) == 1  # one incident per fault, not one per look


def test_a_face_board_that_answers_again_is_used_again(robot: EmulatedRobot) -> None:
    events = _incidents(robot)
    robot.nicol.face_board.go_silent()
    _tick_until(robot, lambda: bool(_part_faults(events, "face")), 1.0)
    robot.nicol.face_board.behave()
    _tick_until(robot, lambda: any(event.kind == "part_recovered" for event in events), 1.0)
    assert [event.subject for event in events if event.kind == "part_recovered"] == ["face"]
    assert robot.face.show(robot.face.current).succeeded
