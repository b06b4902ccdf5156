"""Property: whatever stream of commands arrives, no servo receives a goal outside its limits or above the speed cap.

Checked where it matters, in the goal registers the emulated servos received, converted back to joint radians.
"""

from __future__ import annotations

import contextlib
import itertools

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nicol.hardware.emulated.robot import EmulatedRobot, build_emulated_robot
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.errors import CommandError
from nicol.hardware.model.parts import HOME_ARM_RAD
from nicol.hardware.real.config import JointConfig
from nicol.hardware.safety import JointTrajectory

PERIOD_S = 0.02
ARM_OFFSETS = st.lists(st.floats(min_value=-1.5, max_value=1.5), min_size=8, max_size=8)
SPEEDS = st.one_of(st.none(), st.floats(min_value=0.05, max_value=8.0))
COMMANDS = st.one_of(
    st.tuples(st.just("move"), ARM_OFFSETS, SPEEDS, st.integers(1, 30)),
    st.tuples(st.just("follow"), ARM_OFFSETS, st.floats(min_value=0.05, max_value=2.0), st.integers(1, 30)),
    st.tuples(st.just("stop"), st.just([0.0] * 8), st.none(), st.integers(1, 5)),
    st.tuples(
        st.just("hand"),
        st.lists(st.floats(min_value=-6.0, max_value=6.0), min_size=5, max_size=5),
        SPEEDS,
        st.integers(1, 20),
    ),
)


def _joint_rad(joint: JointConfig, tick: int) -> float:
    return (joint.table.rad_from_ticks(tick) - joint.offset_rad) * joint.direction


def _check_goals(joint: JointConfig, servo: EmulatedServo, lower: float, upper: float, cap_rad_s: float) -> None:
    writes = servo.goal_writes()
    tick_rad = joint.table.rad_per_tick
    assert writes, f"{joint.name} never got a goal"
    for write in writes:
        value = _joint_rad(joint, write.value)
        assert lower - tick_rad <= value <= upper + tick_rad, f"{joint.name} goal {value} outside [{lower}, {upper}]"
    for before, after in itertools.pairwise(writes):
        if abs(after.value - after.position_tick) <= 1:
            continue  # a hold: the goal is where the servo already is
        step_rad = abs(_joint_rad(joint, after.value) - _joint_rad(joint, before.value))
        allowed_rad = cap_rad_s * (after.time_s - before.time_s) * 1.05 + 2 * tick_rad
        assert step_rad <= allowed_rad, f"{joint.name} jumped {step_rad} rad: {before} -> {after}"
    speed_raw = [write.value for write in servo.writes if write.register == joint.table.speed_register]
    assert speed_raw and all(1 <= raw <= joint.table.speed_raw_from_rad_s(cap_rad_s) for raw in speed_raw)


def _drive(robot: EmulatedRobot, commands: list[tuple[str, list[float], float | None, int]]) -> None:
    arm, hand = robot.real_arms["right"], robot.real_hands["right"]
    home = np.array(HOME_ARM_RAD["right"])
    for kind, values, number, ticks in commands:
        if kind == "move":
            arm.move_to(home + np.array(values), number)
        elif kind == "follow":
            assert number is not None
            middle = home + 0.5 * np.array(values)
            arm.follow(JointTrajectory(np.array([number, 2 * number]), np.array([middle, home + np.array(values)])))
        elif kind == "stop":
            arm.stop()
        else:
            hand.set_targets(values)
        for _ in range(ticks):
            robot.clock.advance(PERIOD_S)


@settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(commands=st.lists(COMMANDS, min_size=1, max_size=6))
def test_no_goal_outside_limits_or_above_the_speed_cap(
    commands: list[tuple[str, list[float], float | None, int]],
) -> None:
    robot = build_emulated_robot()
    with robot:
        # A command refused outright sends nothing; nothing may be out of bounds.
        with contextlib.suppress(CommandError):
            _drive(robot, commands)
        guard, hand_guard = robot.real_arms["right"].guard, robot.real_hands["right"].guard
        caps = robot.config.speed_caps
    config = robot.config
    for index, joint in enumerate(config.arms["right"].joints):
        servo = robot.nicol.servo(joint.name)
        _check_goals(joint, servo, guard.lower_rad[index], guard.upper_rad[index], caps.arm_speed_rad_s)
    for index, dof in enumerate(config.hands["right"].dofs):
        servo = robot.nicol.servo(dof.name, "right")
        _check_goals(dof, servo, hand_guard.lower_rad[index], hand_guard.upper_rad[index], caps.hand_speed_rad_s)
