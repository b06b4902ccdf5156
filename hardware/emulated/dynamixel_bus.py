"""A byte-level DYNAMIXEL Protocol 2.0 bus on a pseudo-terminal, for the real drivers to talk to.

A background thread serves the pty's master: it frames instruction packets (header FF FF FD 00, length, CRC-16
with the DYNAMIXEL polynomial 0x8005, byte stuffing), lets each addressed servo act on its control table
(`nicol.hardware.real.control_tables`, the same data the drivers use) and answers with status packets. Servos move
toward their goal at the profile velocity over an `EmulatedTime` the caller advances, so a test steps motion
without waiting. Faults a real bus shows can be switched on per servo (`silent`, `corrupt_crc`, `reply_delay_s`,
`overload()`) or for the whole bus (`unplug()`). Product code: `--backend emulated` runs on it.
"""

from __future__ import annotations

import math
import os
import select
import threading
from collections.abc import Iterable
from dataclasses import dataclass

from nicol.hardware.emulated.pty_server import IDLE_POLL_S, PtyServer
from nicol.hardware.real.control_tables import STATUS_ALERT_BIT, ControlTable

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
HARDWARE_ERROR_OVERLOAD = 0x20
DEFAULT_FIRMWARE_VERSION = 45
DEFAULT_IDLE_CURRENT_MA = 12.0
DEFAULT_MOVING_CURRENT_MA = 60.0
DEFAULT_MAX_SPEED_RAD_S = 6.0  # how fast a servo runs when its speed register says "no limit"
DEFAULT_IDLE_WAIT_S = 1.0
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


class EmulatedTime:
    """The emulator's clock: it moves only when `advance` is called (thread-safe)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = start_s
        self._lock = threading.Lock()

    def now_s(self) -> float:
        with self._lock:
            return self._now_s

    def advance(self, period_s: float) -> None:
        if period_s < 0:
            raise ValueError(f"emulated time cannot go back: {period_s} s")
        with self._lock:
            self._now_s += period_s


@dataclass(frozen=True)
class RegisterWrite:
    """One value a servo received: when (emulated time), which register, the raw value, and where the servo was."""

    time_s: float
    register: str
    value: int
    position_tick: int


class EmulatedServo:
    """One servo: a control table in memory, a position that follows the goal, current, and switchable faults."""

    def __init__(
        self,
        dxl_id: int,
        table: ControlTable,
        *,
        position_rad: float = 0.0,
        model_number: int | None = None,
        firmware_version: int = DEFAULT_FIRMWARE_VERSION,
        max_speed_rad_s: float = DEFAULT_MAX_SPEED_RAD_S,
    ) -> None:
        self.dxl_id = dxl_id
        self.table = table
        self.memory = bytearray(table.size_bytes)
        self.max_speed_rad_s = max_speed_rad_s
        self._position_tick = float(table.ticks_from_rad(position_rad))
        self._velocity_tick_s = 0.0
        self._updated_s: float | None = None
        self._by_address = {register.address: name for name, register in table.registers.items()}
        self.writes: list[RegisterWrite] = []
        # Faults
        self.silent = False  # answers nothing (unpowered, wrong ID, broken cable to it)
        self.corrupt_crc = False  # answers with a wrong CRC
        self.reply_delay_s = 0.0  # answers this late (wall time)
        self.late_replies: int | None = None  # how many of the next replies are late (None: all)
        # A grip: an object stops the motion at `contact_tick`; pressing on it draws current.
        self._contact_tick: float | None = None
        self._closing_sign = 1
        self._stiffness_ma_per_tick = 0.0
        self._extra_current_ma = 0.0
        self._set("model_number", model_number if model_number is not None else (table.model_number or 0))
        self._set("firmware_version", firmware_version)
        self._set("id", dxl_id)
        for name, value in table.eeprom_defaults.items():
            self._set(name, value)
        if table.has("max_position_limit"):
            self._set("max_position_limit", table.max_tick)
            self._set("min_position_limit", table.min_tick)
        if table.has("torque_limit"):
            self._set("torque_limit", 1023)
        self._set("goal_position", int(self._position_tick))
        self._refresh_present()

    # --- registers -----------------------------------------------------------------------------------------------
    def _set(self, name: str, value: int) -> None:
        register = self.table.register(name)
        self.memory[register.address : register.end] = register.encode(value)

    def get(self, name: str) -> int:
        """A register's raw value as the servo holds it now."""
        register = self.table.register(name)
        return register.decode(self.memory[register.address : register.end])

    @property
    def torque_enabled(self) -> bool:
        return bool(self.get("torque_enable"))

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status") if self.table.has("hardware_error_status") else 0

    @property
    def position_tick(self) -> float:
        return self._position_tick

    @property
    def position_rad(self) -> float:
        return self.table.rad_from_ticks(round(self._position_tick))

    def goal_writes(self) -> list[RegisterWrite]:
        return [write for write in self.writes if write.register == "goal_position"]

    # --- faults and the world ------------------------------------------------------------------------------------
    def overload(self) -> None:
        """The servo detects overload: it sets its Hardware Error Status, drops torque and flags every reply."""
        if self.table.has("hardware_error_status"):
            self._set("hardware_error_status", self.hardware_error | HARDWARE_ERROR_OVERLOAD)
        self._set("torque_enable", 0)

    def place_object(self, contact_rad: float, *, closing: int = 1, stiffness_ma_per_rad: float = 900.0) -> None:
        """Put an object in the way: motion in the `closing` direction (+1 more ticks) stops at `contact_rad`."""
        if closing not in (1, -1):
            raise ValueError(f"closing is +1 or -1, got {closing}")
        self._contact_tick = float(self.table.ticks_from_rad(contact_rad))
        self._closing_sign = closing
        self._stiffness_ma_per_tick = stiffness_ma_per_rad * self.table.rad_per_tick
        self._extra_current_ma = 0.0

    def pull_object(self, drag_rad: float, extra_current_ma: float = 0.0) -> None:
        """Someone pulls the held object: the contact moves back by `drag_rad` and the current rises."""
        if self._contact_tick is None:
            raise ValueError(f"servo {self.dxl_id} holds no object to pull")
        self._contact_tick -= self._closing_sign * drag_rad / self.table.rad_per_tick
        self._extra_current_ma = extra_current_ma

    def remove_object(self) -> None:
        self._contact_tick = None
        self._extra_current_ma = 0.0

    # --- motion --------------------------------------------------------------------------------------------------
    def _speed_tick_s(self) -> float:
        raw = self.get(self.table.speed_register)
        if raw == 0:  # 0 means "no limit" (P / X profile velocity) or "full speed" (MX moving speed)
            speed_rad_s = self.max_speed_rad_s
        else:
            speed_rad_s = min(self.table.rad_s_from_speed_raw(raw), self.max_speed_rad_s)
        return speed_rad_s / self.table.rad_per_tick

    def advance_to(self, now_s: float) -> None:
        """Move toward the goal at the profile velocity for the time passed since the last update."""
        if self._updated_s is None:
            self._updated_s = now_s
        dt = now_s - self._updated_s
        self._updated_s = now_s
        before = self._position_tick
        if dt > 0 and self.torque_enabled and not self.hardware_error:
            goal = float(self.get("goal_position"))
            target = goal
            if self._contact_tick is not None:
                limit = self._contact_tick
                target = min(goal, limit) if self._closing_sign > 0 else max(goal, limit)
            step = self._speed_tick_s() * dt
            remaining = target - self._position_tick
            self._position_tick = (
                target if abs(remaining) <= step else self._position_tick + math.copysign(step, remaining)
            )
        if self._contact_tick is not None:  # dragged back by a pull even when not driving
            if self._closing_sign > 0:
                self._position_tick = min(self._position_tick, self._contact_tick)
            else:
                self._position_tick = max(self._position_tick, self._contact_tick)
        self._velocity_tick_s = (self._position_tick - before) / dt if dt > 0 else 0.0
        self._refresh_present()

    def _current_ma(self) -> float:
        if not self.torque_enabled:
            return 0.0
        current = DEFAULT_MOVING_CURRENT_MA if self._velocity_tick_s else DEFAULT_IDLE_CURRENT_MA
        if self._contact_tick is not None:
            goal = float(self.get("goal_position"))
            pressing_ticks = max(0.0, self._closing_sign * (goal - self._contact_tick))
            current += self._stiffness_ma_per_tick * pressing_ticks + self._extra_current_ma
        return current

    def _refresh_present(self) -> None:
        tick = round(self._position_tick)
        self._set("present_position", max(self.table.min_tick, min(self.table.max_tick, tick)))
        current_register = self.table.register("present_current")
        raw_current = self.table.raw_from_current_ma(self._current_ma())
        bits = 8 * current_register.size
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if current_register.signed else (0, (1 << bits) - 1)
        self._set("present_current", max(low, min(high, raw_current)))
        goal = self.get("goal_position")
        self._set("moving", int(tick != goal and self.torque_enabled))
        if self.table.has("present_velocity"):
            rpm = self._velocity_tick_s * self.table.rad_per_tick * 60.0 / (2.0 * math.pi)
            self._set("present_velocity", round(rpm / self.table.speed_unit_rpm))

    # --- instructions --------------------------------------------------------------------------------------------
    def read_memory(self, address: int, length: int) -> bytes | None:
        if address < 0 or length <= 0 or address + length > len(self.memory):
            return None
        return bytes(self.memory[address : address + length])

    def write_memory(self, address: int, data: bytes, now_s: float) -> int:
        """Write bytes; returns a status error number (0: done)."""
        if address < 0 or address + len(data) > len(self.memory):
            return ERROR_ACCESS
        self.memory[address : address + len(data)] = data
        for name, register in self.table.registers.items():
            if address <= register.address and register.end <= address + len(data):
                self.writes.append(RegisterWrite(now_s, name, self.get(name), round(self._position_tick)))
        if self.torque_enabled and self.hardware_error:  # torque stays off until the servo is rebooted
            self._set("torque_enable", 0)
        self._refresh_present()
        return 0

    def reboot(self) -> None:
        if self.table.has("hardware_error_status"):
            self._set("hardware_error_status", 0)
        self._set("torque_enable", 0)
        self._refresh_present()

    def error_byte(self, error_number: int = 0) -> int:
        return error_number | (STATUS_ALERT_BIT if self.hardware_error else 0)


class DynamixelBusEmulator(PtyServer):
    """A bus of emulated servos on a pty: `port` to open, `servo(id)` to inspect or break one."""

    def __init__(self, servos: Iterable[EmulatedServo], *, time: EmulatedTime | None = None) -> None:
        super().__init__("DYNAMIXEL bus emulator")
        self._servos = {servo.dxl_id: servo for servo in servos}
        self.time = time or EmulatedTime()
        self._lock = threading.Lock()
        self._parser = PacketParser()
        self._idle = threading.Condition(self._lock)
        self._processing = False
        self.instructions_received = 0
        self.bytes_received = 0
        self.bytes_sent = 0

    @property
    def lock(self) -> threading.Lock:
        """Hold it to change servos while the bus is served (the server thread takes it per packet)."""
        return self._lock

    @property
    def servos(self) -> dict[int, EmulatedServo]:
        return dict(self._servos)

    def servo(self, dxl_id: int) -> EmulatedServo:
        return self._servos[dxl_id]

    def wait_served(self, bytes_sent: int, timeout_s: float = DEFAULT_IDLE_WAIT_S) -> bool:
        """Wait until the first `bytes_sent` bytes from the driver have been received and served.

        A Sync Write has no reply to wait for; the emulated time should move only once it is served, so that a goal
        lands at the tick it was sent in, whatever the thread scheduling (a pty delivers bytes asynchronously).
        False if that did not happen within `timeout_s` (or the emulator is not running).
        """
        with self._idle:
            return self._idle.wait_for(
                lambda: not self.is_running or (self.bytes_received >= bytes_sent and not self._processing),
                timeout=timeout_s,
            )

    def _serve(self, master_fd: int, wake_fd: int) -> None:
        while self._serving:
            woken, chunk = self._wait_readable(master_fd, wake_fd, IDLE_POLL_S)
            if woken:
                return
            if chunk is None:
                continue
            with self._lock:  # counted and marked busy at once, so `wait_served` never sees the bytes unserved
                self._processing = True
                self.bytes_received += len(chunk)
            try:
                with self._lock:
                    instructions = self._parser.feed(chunk)
                for instruction in instructions:
                    if not self._handle(master_fd, wake_fd, instruction):
                        return
            finally:
                with self._idle:
                    self._processing = False
                    self._idle.notify_all()
        with self._idle:
            self._idle.notify_all()  # whoever waits for this bus: it serves no more

    def _handle(self, master_fd: int, wake_fd: int, instruction: Instruction) -> bool:
        """Execute one instruction and send the replies; False when the bus is being stopped."""
        with self._lock:
            self.instructions_received += 1
            now_s = self.time.now_s()
            for servo in self._servos.values():
                servo.advance_to(now_s)
            replies = self._execute(instruction, now_s)
        for servo, packet in replies:
            delay_s = servo.reply_delay_s if servo.late_replies != 0 else 0.0
            if servo.late_replies:
                servo.late_replies -= 1
            if delay_s > 0:
                readable, _, _ = select.select([wake_fd], [], [], delay_s)
                if readable:
                    return False
            try:
                os.write(master_fd, packet)
            except OSError:
                return True  # the driver went away mid-reply
            self.bytes_sent += len(packet)
        return True

    def _status(self, servo: EmulatedServo, parameters: bytes = b"", error_number: int = 0) -> bytes:
        return build_packet(
            servo.dxl_id,
            INSTRUCTION_STATUS,
            bytes([servo.error_byte(error_number)]) + parameters,
            corrupt_crc=servo.corrupt_crc,
        )

    def _execute(self, instruction: Instruction, now_s: float) -> list[tuple[EmulatedServo, bytes]]:
        kind, params = instruction.instruction, instruction.parameters
        if kind == INSTRUCTION_SYNC_WRITE:
            self._sync_write(params, now_s)
            return []
        if kind == INSTRUCTION_SYNC_READ:
            return self._sync_read(params)
        if instruction.dxl_id == BROADCAST_ID:
            if kind == INSTRUCTION_PING:
                return [
                    (servo, self._ping_reply(servo)) for _, servo in sorted(self._servos.items()) if not servo.silent
                ]
            return []
        servo = self._servos.get(instruction.dxl_id)
        if servo is None or servo.silent:
            return []
        if kind == INSTRUCTION_PING:
            return [(servo, self._ping_reply(servo))]
        if kind == INSTRUCTION_READ:
            if len(params) != 4:
                return [(servo, self._status(servo, error_number=ERROR_DATA_LENGTH))]
            address, length = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
            data = servo.read_memory(address, length)
            if data is None:
                return [(servo, self._status(servo, error_number=ERROR_ACCESS))]
            return [(servo, self._status(servo, data))]
        if kind == INSTRUCTION_WRITE:
            if len(params) < 3:
                return [(servo, self._status(servo, error_number=ERROR_DATA_LENGTH))]
            error_number = servo.write_memory(params[0] | (params[1] << 8), params[2:], now_s)
            return [(servo, self._status(servo, error_number=error_number))]
        if kind == INSTRUCTION_REBOOT:
            servo.reboot()
            return [(servo, self._status(servo))]
        return [(servo, self._status(servo, error_number=ERROR_INSTRUCTION))]

    def _ping_reply(self, servo: EmulatedServo) -> bytes:
        model_number = servo.get("model_number")
        return self._status(servo, bytes([model_number & 0xFF, model_number >> 8, servo.get("firmware_version")]))

    def _sync_write(self, params: bytes, now_s: float) -> None:
        if len(params) < 4:
            return
        address, length = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
        block = 1 + length
        body = params[4:]
        for offset in range(0, len(body) - block + 1, block):
            servo = self._servos.get(body[offset])
            if servo is not None and not servo.silent:
                servo.write_memory(address, body[offset + 1 : offset + block], now_s)

    def _sync_read(self, params: bytes) -> list[tuple[EmulatedServo, bytes]]:
        if len(params) < 5:
            return []
        address, length = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
        replies = []
        for dxl_id in params[4:]:
            servo = self._servos.get(dxl_id)
            if servo is None or servo.silent:
                break  # each servo waits for the one before it to answer: a missing one ends the chain
            data = servo.read_memory(address, length)
            replies.append((servo, self._status(servo, data) if data is not None else self._status(servo, b"", 7)))
        return replies
