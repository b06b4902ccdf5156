"""Unit conversions of every motor model, both ways, against the figures in the manuals."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from nicol.config.errors import ConfigError
from nicol.hardware.real.control_tables import (
    CONTROL_TABLES,
    MX_64_2,
    PH42_020_S300_R,
    PH54_100_S500_R,
    PH54_200_S500_R,
    RH8D_ACTUATOR,
    Register,
    control_table,
    describe_hardware_error,
    model_by_number,
)

ALL_MODELS = sorted(CONTROL_TABLES)


@pytest.mark.parametrize(
    ("table", "ticks_at_pi"),
    [(PH54_200_S500_R, 501_923), (PH54_100_S500_R, 501_923), (PH42_020_S300_R, 303_750), (MX_64_2, 4095)],
)
def test_position_at_half_a_turn(table: object, ticks_at_pi: int) -> None:
    from nicol.hardware.real.control_tables import ControlTable

    assert isinstance(table, ControlTable)
    assert table.ticks_from_rad(math.pi) == ticks_at_pi  # MX clips 4096 to its last tick
    assert table.ticks_from_rad(0.0) == table.zero_tick


def test_ph54_and_ph42_pulses_per_revolution() -> None:
    assert PH54_200_S500_R.pulses_per_rev == 1_003_846
    assert PH42_020_S300_R.pulses_per_rev == 607_500
    assert PH54_200_S500_R.ticks_from_rad(1.0) == round(1_003_846 / (2 * math.pi))
    assert PH42_020_S300_R.rad_from_ticks(151_875) == pytest.approx(math.pi / 2)


def test_rh8d_maps_the_nicol_api_range_onto_its_ticks() -> None:
    assert RH8D_ACTUATOR.ticks_from_rad(-math.pi) == 0
    assert RH8D_ACTUATOR.ticks_from_rad(math.pi) == 4095
    assert RH8D_ACTUATOR.rad_from_ticks(2048) == 0.0


@pytest.mark.parametrize("model", ALL_MODELS)
@given(angle=st.floats(min_value=-3.0, max_value=3.0))
def test_position_round_trip_within_one_tick(model: str, angle: float) -> None:
    table = control_table(model)
    assert abs(table.rad_from_ticks(table.ticks_from_rad(angle)) - angle) <= table.rad_per_tick / 2 + 1e-12


@pytest.mark.parametrize("model", ALL_MODELS)
def test_positions_outside_the_range_are_clipped(model: str) -> None:
    table = control_table(model)
    assert table.ticks_from_rad(100.0) == table.max_tick
    assert table.ticks_from_rad(-100.0) == table.min_tick


def test_profile_velocity_in_hundredths_of_rpm() -> None:
    one_rpm_rad_s = 2 * math.pi / 60
    assert PH54_200_S500_R.speed_raw_from_rad_s(one_rpm_rad_s) == 100
    assert PH54_200_S500_R.rad_s_from_speed_raw(100) == pytest.approx(one_rpm_rad_s)
    assert MX_64_2.speed_raw_from_rad_s(one_rpm_rad_s * 0.229 * 10) == 10
    assert RH8D_ACTUATOR.rad_s_from_speed_raw(1) == pytest.approx(0.114 * one_rpm_rad_s)


@pytest.mark.parametrize("model", ALL_MODELS)
@given(speed=st.floats(min_value=0.01, max_value=6.0))
def test_speed_register_never_exceeds_the_request(model: str, speed: float) -> None:
    table = control_table(model)
    raw = table.speed_raw_from_rad_s(speed)
    assert raw >= 1  # 0 would mean "no limit" (P, X) or "full speed" (MX moving speed)
    assert table.rad_s_from_speed_raw(raw) <= max(speed, table.rad_s_from_speed_raw(1)) + 1e-12
    assert table.rad_s_from_speed_raw(raw + 1) > speed or raw == table.max_speed_raw


@pytest.mark.parametrize("model", ALL_MODELS)
def test_refuses_non_positive_speeds(model: str) -> None:
    with pytest.raises(ValueError, match="positive"):
        control_table(model).speed_raw_from_rad_s(0.0)


def test_current_units() -> None:
    assert PH54_200_S500_R.current_ma_from_raw(1234) == 1234.0  # 1 mA per step
    assert MX_64_2.current_ma_from_raw(100) == pytest.approx(336.0)
    assert RH8D_ACTUATOR.current_ma_from_raw(2048 + 100) == pytest.approx(450.0)  # 4.5 mA around 2048
    for table in CONTROL_TABLES.values():
        assert table.current_ma_from_raw(table.raw_from_current_ma(300.0)) == pytest.approx(
            300.0, abs=table.current_unit_ma
        )


def test_registers_of_the_dynamixel_p_manual() -> None:
    table = PH54_200_S500_R
    assert [table.register(name).address for name in ("torque_enable", "profile_velocity", "goal_position")] == [
        512,
        560,
        564,
    ]
    assert table.state_span == (574, 10)  # what ROBOTIS reads each cycle: current, velocity, position
    assert RH8D_ACTUATOR.register("goal_position") == Register(30, 2)
    assert RH8D_ACTUATOR.state_span == (36, 34)


def test_register_encoding_is_range_checked() -> None:
    goal = Register(564, 4, signed=True)
    assert goal.decode(goal.encode(-501_923)) == -501_923
    with pytest.raises(ValueError, match="does not fit"):
        Register(30, 2).encode(-1)


def test_lookups() -> None:
    assert model_by_number(2020) is PH54_200_S500_R
    assert model_by_number(311) is MX_64_2
    assert model_by_number(9999) is None
    with pytest.raises(ConfigError, match=r"unknown motor model 'XM430'.*PH54-200-S500-R"):
        control_table("XM430")
    with pytest.raises(ConfigError, match="has no operating mode register"):
        RH8D_ACTUATOR.register("operating_mode")


def test_hardware_error_words() -> None:
    assert describe_hardware_error(0x20) == "overload"
    assert describe_hardware_error(0x25) == "input voltage error, overheating, overload"
    assert describe_hardware_error(0x40) == "unknown bits 0x40"
