"""DYNAMIXEL Protocol 2.0 on the wire: packets (header FF FF FD 00, id, length, instruction, parameters, CRC-16
with the polynomial 0x8005), byte stuffing, and a parser that frames instruction packets out of a byte stream.

Only the emulator speaks it byte by byte; the real drivers go through dynamixel-sdk, and the tests check the two
agree.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
INSTRUCTION_PING = 0x01
INSTRUCTION_READ = 0x02
INSTRUCTION_WRITE = 0x03
INSTRUCTION_REBOOT = 0x08
INSTRUCTION_STATUS = 0x55
INSTRUCTION_SYNC_READ = 0x82
INSTRUCTION_SYNC_WRITE = 0x83
ERROR_INSTRUCTION = 0x02
ERROR_DATA_LENGTH = 0x05
ERROR_ACCESS = 0x07
_MAX_PACKET_BYTES = 1024


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """CRC-16 of Protocol 2.0 (polynomial 0x8005, initial value 0, no reflection)."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte stuffing: an FF FF FD inside a packet's instruction and parameters gets an extra FD."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if byte == 0xFD and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    out = bytearray()
    index = 0
    while index < len(body):
        out.append(body[index])
        if out[-3:] == b"\xff\xff\xfd" and index + 1 < len(body) and body[index + 1] == 0xFD:
            index += 1  # drop the stuffed FD
        index += 1
    return bytes(out)


def build_packet(dxl_id: int, instruction: int, parameters: bytes, *, corrupt_crc: bool = False) -> bytes:
    """A complete Protocol 2.0 packet (instruction or status) with stuffing and CRC."""
    body = stuff(bytes([instruction]) + parameters)
    length = len(body) + 2
    packet = HEADER + bytes([dxl_id, length & 0xFF, length >> 8]) + body
    crc = crc16(packet) ^ (0xFFFF if corrupt_crc else 0)
    return packet + bytes([crc & 0xFF, crc >> 8])


@dataclass(frozen=True)
class Instruction:
    dxl_id: int
    instruction: int
    parameters: bytes


class PacketParser:
    """Frames instruction packets out of a byte stream; packets with a bad CRC are dropped as a servo drops them."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.dropped_crc = 0

    def feed(self, data: bytes) -> list[Instruction]:
        self._buffer.extend(data)
        found: list[Instruction] = []
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                del self._buffer[: max(0, len(self._buffer) - 3)]  # keep a possible partial header
                return found
            del self._buffer[:start]
            if len(self._buffer) < 7:
                return found
            length = self._buffer[5] | (self._buffer[6] << 8)
            if length < 3 or length > _MAX_PACKET_BYTES:
                del self._buffer[:1]
                continue
            total = 7 + length
            if len(self._buffer) < total:
                return found
            packet = bytes(self._buffer[:total])
            received_crc = packet[-2] | (packet[-1] << 8)
            if crc16(packet[:-2]) != received_crc:
                self.dropped_crc += 1
                del self._buffer[:1]
                continue
            del self._buffer[:total]
            body = unstuff(packet[7:-2])
            found.append(Instruction(packet[4], body[0], body[1:]))
