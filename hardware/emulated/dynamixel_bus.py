"""A byte-level DYNAMIXEL Protocol 2.0 bus on a pseudo-terminal, for the real drivers to talk to.

A background thread serves the pty's master: it frames instruction packets (`nicol.hardware.emulated.protocol`),
lets each addressed servo act on its control table (`nicol.hardware.emulated.servo`) and answers with status
packets. Servos move toward their goal over an `EmulatedTime` the caller advances, so a test steps motion without
waiting. Faults a real bus shows can be switched on per servo (`silent`, `corrupt_crc`, `reply_delay_s`,
`overload()`) or for the whole bus (`unplug()`). Product code: `--backend emulated` runs on it.
"""

from __future__ import annotations

import os
import select
import threading
from collections.abc import Iterable

from nicol.hardware.emulated.emulated_time import EmulatedTime
from nicol.hardware.emulated.protocol import (
    BROADCAST_ID,
    ERROR_ACCESS,
    ERROR_DATA_LENGTH,
    ERROR_INSTRUCTION,
    INSTRUCTION_PING,
    INSTRUCTION_READ,
    INSTRUCTION_REBOOT,
    INSTRUCTION_STATUS,
    INSTRUCTION_SYNC_READ,
    INSTRUCTION_SYNC_WRITE,
    INSTRUCTION_WRITE,
    Instruction,
    PacketParser,
    build_packet,
)
from nicol.hardware.emulated.pty_server import IDLE_POLL_S, PtyServer
from nicol.hardware.emulated.servo import EmulatedServo

DEFAULT_IDLE_WAIT_S = 1.0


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
