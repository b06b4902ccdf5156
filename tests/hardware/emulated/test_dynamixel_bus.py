"""The bus emulator on its pty, byte for byte: who answers a ping, and the status a mistake earns."""

from __future__ import annotations

import os
import select
import termios
import time
import tty
from collections.abc import Iterator

import pytest

from nicol.hardware.emulated.dynamixel_bus import DynamixelBusEmulator
from nicol.hardware.emulated.protocol import (
    BROADCAST_ID,
    ERROR_INSTRUCTION,
    INSTRUCTION_PING,
    INSTRUCTION_STATUS,
    Instruction,
    PacketParser,
    build_packet,
)
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.real.control_tables import PH54_200_S500_R

REPLY_TIMEOUT_S = 2.0


def _exchange(port: str, packet: bytes, replies: int) -> list[Instruction]:
    """Send `packet` to the bus and frame the status packets that come back (at most `replies`, bounded wait)."""
    fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd, termios.TCSANOW)
        os.write(fd, packet)
        parser, found = PacketParser(), []
        deadline_s = time.monotonic() + REPLY_TIMEOUT_S
        while len(found) < replies and (left_s := deadline_s - time.monotonic()) > 0:
            readable, _, _ = select.select([fd], [], [], left_s)
            if readable:
                found.extend(parser.feed(os.read(fd, 256)))
        return found
    finally:
        os.close(fd)


@pytest.fixture
def bus() -> Iterator[DynamixelBusEmulator]:
    servos = [EmulatedServo(dxl_id, PH54_200_S500_R) for dxl_id in (1, 2, 3)]
    servos[1].silent = True
    with DynamixelBusEmulator(servos) as emulator:
        yield emulator


def test_a_broadcast_ping_is_answered_by_every_servo_that_is_not_silent(bus: DynamixelBusEmulator) -> None:
    replies = _exchange(bus.port, build_packet(BROADCAST_ID, INSTRUCTION_PING, b""), replies=2)
    assert [(reply.dxl_id, reply.instruction) for reply in replies] == [
        (1, INSTRUCTION_STATUS),
        (3, INSTRUCTION_STATUS),
    ]
    model_number = bus.servo(1).get("model_number")
    assert replies[0].parameters[:3] == bytes([0, model_number & 0xFF, model_number >> 8])


def test_an_unknown_instruction_earns_an_instruction_error(bus: DynamixelBusEmulator) -> None:
    (reply,) = _exchange(bus.port, build_packet(1, 0x7F, b""), replies=1)
    assert reply.parameters[0] == ERROR_INSTRUCTION
