"""The bus layer over dynamixel-sdk against the byte-level emulator: every instruction, every fault, bounded time."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator

import pytest

from nicol.config.errors import NicolError
from nicol.hardware.emulated.dynamixel_bus import DynamixelBusEmulator
from nicol.hardware.emulated.emulated_time import EmulatedTime
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.real.control_tables import PH42_020_S300_R, PH54_200_S500_R, RH8D_ACTUATOR
from nicol.hardware.real.dynamixel_bus import (
    BusCommunicationError,
    BusPortError,
    DeviceError,
    DynamixelBus,
    ServoLabel,
)

TIMEOUT_S = 0.03
POSITION = PH54_200_S500_R.register("present_position")
GOAL = PH54_200_S500_R.register("goal_position")
TORQUE = PH54_200_S500_R.register("torque_enable")
SPEED = PH54_200_S500_R.register("profile_velocity")
LABELS = {
    1: ServoLabel("r_joint1", PH54_200_S500_R),
    5: ServoLabel("r_joint5", PH42_020_S300_R),
    32: ServoLabel("r_joint7", RH8D_ACTUATOR),
}


@pytest.fixture
def clock() -> EmulatedTime:
    return EmulatedTime()


@pytest.fixture
def emulator(clock: EmulatedTime) -> Iterator[DynamixelBusEmulator]:
    servos = [
        EmulatedServo(1, PH54_200_S500_R, position_rad=0.5),
        EmulatedServo(5, PH42_020_S300_R),
        EmulatedServo(32, RH8D_ACTUATOR),
    ]
    with DynamixelBusEmulator(servos, time=clock) as running:
        yield running


@pytest.fixture
def bus(emulator: DynamixelBusEmulator) -> Iterator[DynamixelBus]:
    with DynamixelBus(emulator.port, reply_timeout_s=TIMEOUT_S, retries=2, servos=LABELS) as opened:
        yield opened


def test_ping_read_write(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    assert bus.ping(1) == 2020
    assert bus.ping(5) == 2000
    assert bus.read(1, POSITION) == PH54_200_S500_R.ticks_from_rad(0.5)
    bus.write(1, GOAL, -1234)
    assert emulator.servo(1).get("goal_position") == -1234
    assert [write.value for write in emulator.servo(1).goal_writes()] == [-1234]


def test_goal_reached_at_the_profile_velocity_on_the_emulated_clock(
    bus: DynamixelBus, emulator: DynamixelBusEmulator, clock: EmulatedTime
) -> None:
    start = bus.read(1, POSITION)
    bus.write(1, SPEED, PH54_200_S500_R.speed_raw_from_rad_s(0.5))
    bus.write(1, TORQUE, 1)
    bus.write(1, GOAL, start + PH54_200_S500_R.ticks_from_rad(1.0))
    clock.advance(1.0)  # 0.5 rad/s for 1 s: half way
    halfway = PH54_200_S500_R.rad_from_ticks(bus.read(1, POSITION) - start)
    assert halfway == pytest.approx(0.5, abs=0.002)
    assert bus.read(1, PH54_200_S500_R.register("moving")) == 1
    clock.advance(5.0)
    assert bus.read(1, POSITION) == start + PH54_200_S500_R.ticks_from_rad(1.0)
    assert bus.read(1, PH54_200_S500_R.register("moving")) == 0


def test_no_motion_without_torque(bus: DynamixelBus, clock: EmulatedTime) -> None:
    start = bus.read(1, POSITION)
    bus.write(1, GOAL, start + 100_000)
    clock.advance(10.0)
    assert bus.read(1, POSITION) == start


def test_sync_write_and_sync_read(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    bus.sync_write(GOAL, {1: 1000, 5: -2000})
    bus.ping(1)  # a sync write has no reply: a round trip after it shows it has been served
    assert emulator.servo(1).get("goal_position") == 1000
    assert emulator.servo(5).get("goal_position") == -2000
    replies = bus.sync_read(*PH54_200_S500_R.state_span, [1, 5])
    assert set(replies) == {1, 5}
    assert all(len(data) == 10 for data in replies.values())
    assert POSITION.decode(replies[1][6:]) == PH54_200_S500_R.ticks_from_rad(0.5)


def test_byte_stuffing_on_the_wire(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    """A goal whose bytes contain FF FF FD is stuffed by the SDK and unstuffed by the emulator (and back)."""
    value = int.from_bytes(b"\xff\xff\xfd\x00", "little", signed=True)
    bus.write(1, GOAL, value)
    assert emulator.servo(1).get("goal_position") == value
    assert bus.read(1, GOAL) == value


def test_scan_lists_models_and_firmware(bus: DynamixelBus) -> None:
    found = bus.scan(range(0, 40))
    assert [(item.dxl_id, item.model) for item in found] == [
        (1, "PH54-200-S500-R"),
        (5, "PH42-020-S300-R"),
        (32, None),  # the RH8D's model number is not published: listed as unknown
    ]
    assert found[0].firmware_version == 45


def test_silent_servo_times_out_in_bounded_time(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    emulator.servo(5).silent = True
    started = time.monotonic()
    with pytest.raises(BusCommunicationError, match=r"r_joint5 \(ID 5 on .*\): read .* after 3 tries: no status"):
        bus.read(5, POSITION)
    assert time.monotonic() - started < 3 * TIMEOUT_S + 0.5
    with pytest.raises(BusCommunicationError) as caught:
        bus.sync_read(*PH54_200_S500_R.state_span, [1, 5])
    assert caught.value.dxl_id == 5 and caught.value.joint == "r_joint5" and caught.value.port == emulator.port
    assert isinstance(caught.value, NicolError) and not isinstance(caught.value, DeviceError)


def test_corrupt_crc_is_a_communication_error(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    emulator.servo(1).corrupt_crc = True
    with pytest.raises(BusCommunicationError, match="corrupt status packet"):
        bus.ping(1)
    emulator.servo(1).corrupt_crc = False
    assert bus.ping(1) == 2020


def test_a_late_reply_within_the_timeout_is_fine(emulator: DynamixelBusEmulator) -> None:
    emulator.servo(1).reply_delay_s = 0.05
    with DynamixelBus(emulator.port, reply_timeout_s=0.5, retries=0, servos=LABELS) as patient:
        assert patient.ping(1) == 2020
        assert patient.retries_used == 0


def test_a_reply_later_than_the_timeout_is_retried(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    servo = emulator.servo(1)
    servo.reply_delay_s, servo.late_replies = 1.5 * TIMEOUT_S, 1  # arrives while the retry waits
    assert bus.read(1, POSITION) == PH54_200_S500_R.ticks_from_rad(0.5)
    assert bus.retries_used >= 1


def test_always_late_fails_after_the_retries(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    emulator.servo(1).reply_delay_s = 4 * TIMEOUT_S
    started = time.monotonic()
    with pytest.raises(BusCommunicationError, match="timeout"):
        bus.ping(1)
    assert time.monotonic() - started < 3 * TIMEOUT_S + 0.5


def test_overload_is_a_device_error_with_the_hardware_status(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    emulator.servo(5).overload()
    with pytest.raises(DeviceError, match=r"r_joint5 \(ID 5 on .*\) reports overload") as caught:
        bus.sync_read(*PH54_200_S500_R.state_span, [1, 5])
    assert caught.value.hardware_error == 0x20 and caught.value.error_byte & 0x80
    assert not isinstance(caught.value, BusCommunicationError)
    assert not emulator.servo(5).torque_enabled
    bus.reboot(5)
    assert bus.ping(5) == 2000  # cleared by the reboot


def test_port_vanishing_mid_run(bus: DynamixelBus, emulator: DynamixelBusEmulator) -> None:
    assert bus.ping(1) == 2020
    emulator.unplug()
    with pytest.raises(BusPortError, match="the port failed during") as caught:
        bus.sync_read(*PH54_200_S500_R.state_span, [1])
    assert isinstance(caught.value, BusCommunicationError)
    bus.close()
    bus.close()
    assert not os.path.exists(emulator.port)
    with pytest.raises(BusPortError, match=f"cannot open DYNAMIXEL bus {emulator.port}"):
        bus.open()


def test_missing_port_and_bad_arguments() -> None:
    with pytest.raises(BusPortError, match="cannot open DYNAMIXEL bus /dev/nicol-dxl-missing"):
        DynamixelBus("/dev/nicol-dxl-missing").open()
    with pytest.raises(BusPortError, match="baud rate 12345 is not supported"):
        DynamixelBus("/dev/null", 12345).open()
    with pytest.raises(BusPortError, match="is not open"):
        DynamixelBus("/dev/null").ping(1)
    with pytest.raises(ValueError, match="reply_timeout_s"):
        DynamixelBus("/dev/null", reply_timeout_s=0)


def test_bytes_are_counted(bus: DynamixelBus) -> None:
    bus.ping(1)
    assert bus.bytes_written == 10  # FF FF FD 00 ID LEN LEN INST CRC CRC
    assert bus.bytes_read == 14  # the status packet: + error byte, model number, firmware
