"""Goal ticks are rounded toward the inside of a joint's limits: a goal at a limit never lands past it."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.real.arm import joint_guard
from nicol.hardware.real.config import default_robot_config
from nicol.hardware.real.servo_bus import JointServo, set_goals


def test_a_goal_at_either_limit_converts_to_a_tick_within_the_limit() -> None:
    rng = np.random.default_rng(3)
    config = default_robot_config()
    checked = 0
    for side in ("right", "left"):
        joints = config.arms[side].joints
        for _ in range(25):
            variants = [
                joint.model_copy(
                    update={"offset_rad": float(rng.uniform(-0.5, 0.5)), "direction": int(rng.choice([1, -1]))}
                )
                for joint in joints
            ]
            servos = [JointServo(joint) for joint in variants]
            guard = joint_guard(f"{side} arm", servos, 0.6)
            for servo, lower, upper in zip(servos, guard.lower_rad, guard.upper_rad, strict=True):
                for limit in (lower, upper):
                    reached = servo.joint_rad_from_tick(servo.goal_tick(float(limit)))
                    assert lower - 1e-12 <= reached <= upper + 1e-12, (servo.name, limit, reached)
                    assert abs(reached - limit) <= servo.table.rad_per_tick + 1e-12  # one tick at most inside
                    checked += 1
    assert checked == 2 * 25 * 8 * 2


def test_goals_inside_the_limits_still_round_to_the_nearest_tick() -> None:
    servo = JointServo(default_robot_config().arms["right"].joints[0])
    joint_guard("right arm", [servo], 0.6)
    for goal in np.linspace(0.1, 2.4, 17):
        exact = servo.joint_rad_from_tick(servo.goal_tick(float(goal)))
        assert abs(exact - goal) <= servo.table.rad_per_tick / 2 + 1e-12


def test_set_goals_gives_each_servo_its_own_value_and_refuses_a_count_that_does_not_match() -> None:
    servos = [JointServo(joint) for joint in default_robot_config().arms["right"].joints]
    set_goals(servos, np.linspace(-0.4, 0.3, len(servos)))
    assert [servo.goal_rad for servo in servos] == list(np.linspace(-0.4, 0.3, len(servos)))
    assert all(type(servo.goal_rad) is float for servo in servos)
    with pytest.raises(ValueError, match="zip"):
        set_goals(servos, [0.0])
