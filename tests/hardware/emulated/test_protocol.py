"""The Protocol 2.0 codec against dynamixel-sdk and the manual: CRC, byte stuffing, framing a byte stream."""

from __future__ import annotations

from dynamixel_sdk import PacketHandler
from hypothesis import given
from hypothesis import strategies as st

from nicol.hardware.emulated.protocol import INSTRUCTION_READ, PacketParser, build_packet, crc16, stuff, unstuff


@given(st.binary(min_size=1, max_size=64))
def test_crc_matches_the_sdk(data: bytes) -> None:
    assert crc16(data) == PacketHandler(2.0).updateCRC(0, list(data), len(data))


def test_crc_of_the_manual_example() -> None:
    # e-manual, Protocol 2.0: the Read instruction to ID 1 for 4 bytes at 132 ends in CRC bytes 1D 15.
    assert crc16(bytes.fromhex("FFFFFD000107000284000400")) == 0x151D


@given(st.binary(max_size=40))
def test_stuffing_round_trip(body: bytes) -> None:
    stuffed = stuff(body)
    assert unstuff(stuffed) == body
    assert b"\xff\xff\xfd\xfd" in stuffed or b"\xff\xff\xfd" not in body


def test_parser_frames_split_packets_and_drops_bad_crc() -> None:
    parser = PacketParser()
    good = build_packet(1, INSTRUCTION_READ, bytes([0x84, 0, 4, 0]))
    bad = build_packet(2, INSTRUCTION_READ, bytes([0x84, 0, 4, 0]), corrupt_crc=True)
    assert parser.feed(b"\x00\x13" + good[:5]) == []
    found = parser.feed(good[5:] + bad + good)
    assert [(item.dxl_id, item.instruction, item.parameters) for item in found] == [
        (1, INSTRUCTION_READ, bytes([0x84, 0, 4, 0])),
        (1, INSTRUCTION_READ, bytes([0x84, 0, 4, 0])),
    ]
    assert parser.dropped_crc == 1
