"""One emulated servo: it follows its goal at the profile velocity, draws current under a grip, overloads."""

from __future__ import annotations

import math

import pytest

from nicol.hardware.emulated.emulated_time import EmulatedTime
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.real.control_tables import PH54_200_S500_R, RH8D_ACTUATOR


def test_servo_moves_at_its_profile_velocity() -> None:
    time = EmulatedTime()
    servo = EmulatedServo(1, PH54_200_S500_R)
    servo.advance_to(time.now_s())
    servo.write_memory(560, PH54_200_S500_R.register("profile_velocity").encode(573), time.now_s())  # ~0.6 rad/s
    servo.write_memory(512, b"\x01", 0.0)
    servo.write_memory(564, PH54_200_S500_R.register("goal_position").encode(PH54_200_S500_R.ticks_from_rad(1.0)), 0.0)
    time.advance(0.5)
    servo.advance_to(time.now_s())
    assert servo.position_rad == pytest.approx(PH54_200_S500_R.rad_s_from_speed_raw(573) * 0.5, abs=1e-4)
    assert servo.get("moving") == 1 and servo.get("present_velocity") == 573


def test_current_rises_under_a_grip_and_a_pull() -> None:
    servo = EmulatedServo(36, RH8D_ACTUATOR, position_rad=-math.pi)
    servo.advance_to(0.0)
    servo.write_memory(24, b"\x01", 0.0)
    servo.write_memory(32, RH8D_ACTUATOR.register("target_speed").encode(200), 0.0)
    servo.place_object(0.0, stiffness_ma_per_rad=1000.0)
    servo.write_memory(30, RH8D_ACTUATOR.register("goal_position").encode(RH8D_ACTUATOR.ticks_from_rad(0.5)), 0.0)
    servo.advance_to(10.0)
    servo.advance_to(10.05)  # at rest against the object
    assert servo.position_rad == pytest.approx(0.0, abs=0.002)  # stopped at the object
    pressing_ma = RH8D_ACTUATOR.current_ma_from_raw(servo.get("present_current"))
    assert pressing_ma == pytest.approx(12.0 + 500.0, abs=10.0)
    servo.pull_object(0.2, extra_current_ma=150.0)
    servo.advance_to(10.1)
    assert servo.position_rad == pytest.approx(-0.2, abs=0.002)
    assert RH8D_ACTUATOR.current_ma_from_raw(servo.get("present_current")) > pressing_ma + 150.0


def test_overload_drops_torque_until_reboot() -> None:
    servo = EmulatedServo(1, PH54_200_S500_R)
    servo.write_memory(512, b"\x01", 0.0)
    servo.overload()
    assert servo.error_byte() == 0x80 and servo.hardware_error == 0x20 and not servo.torque_enabled
    servo.write_memory(512, b"\x01", 0.0)
    assert not servo.torque_enabled
    servo.reboot()
    assert servo.error_byte() == 0
