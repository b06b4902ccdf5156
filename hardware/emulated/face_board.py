"""A byte-level emulator of NICO's face board on a pseudo-terminal, for the real driver to talk to.

It serves the firmware's protocol on the pty master from a background thread: a command is the bytes that arrive
before a short quiet gap (as the firmware's read timeout frames it), the reply is the firmware's text with CRLF.
Its `port` is the pty's slave device, which `FaceBoard` opens like any serial port, so the driver under test is the
one that runs on the robot. Faults a real board shows can be switched on: `unplug()`, `go_silent()`,
`reply_garbage()`. Product code: `--backend emulated` runs on it too.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterable

from nicol.face import FaceError, FaceFrame
from nicol.face.codec import decode_part
from nicol.face.presets import CLEAR, EXPRESSION_NAMES, preset
from nicol.hardware.emulated.pty_server import IDLE_POLL_S, PtyServer
from nicol.hardware.errors import require_positive
from nicol.hardware.real.face_board import (
    COMMAND_CALIBRATE,
    COMMAND_READ_TOUCH,
    REPLY_CALIBRATED,
    REPLY_CLEARING,
    REPLY_SHOWING,
    REPLY_UNKNOWN,
    TOUCH_PAD_COUNT,
    raw_reply,
)

DEFAULT_FRAME_GAP_S = 0.004  # the firmware's serial read timeout (4 ms)
GARBAGE_REPLY = b"\x00\xfe\x13#@!\xff~\x1b\r\n"
_RAW_PREFIX = "raw"


class FaceBoardEmulator(PtyServer):
    """NICO's face board on a pty: `port` to open, `frame` to see what it shows, faults to switch on."""

    def __init__(
        self, *, frame_gap_s: float = DEFAULT_FRAME_GAP_S, touch_values: Iterable[int] = (0,) * TOUCH_PAD_COUNT
    ) -> None:
        super().__init__("face board emulator")
        require_positive("frame_gap_s", frame_gap_s)
        self._frame_gap_s = frame_gap_s
        self._lock = threading.Lock()
        self._served = threading.Condition(self._lock)
        self._answered = 0  # commands served (answered, or ignored while silent)
        self._frame = FaceFrame.blank()
        self._touch_values = _touch_tuple(touch_values)
        self._commands: list[str] = []
        self._calibrations = 0
        self._silent = False
        self._garbage = False
        self._junk = GARBAGE_REPLY

    @property
    def frame(self) -> FaceFrame:
        """What the emulated LEDs show now."""
        with self._lock:
            return self._frame

    @property
    def commands(self) -> tuple[str, ...]:
        """Every command received so far, in order, as text."""
        with self._lock:
            return tuple(self._commands)

    @property
    def calibrations(self) -> int:
        """How many times `capca` was received."""
        with self._lock:
            return self._calibrations

    @property
    def touch_values(self) -> tuple[int, int, int, int]:
        with self._lock:
            return self._touch_values

    @touch_values.setter
    def touch_values(self, values: Iterable[int]) -> None:
        checked = _touch_tuple(values)
        with self._lock:
            self._touch_values = checked

    def wait_served(self, commands: int, timeout_s: float = 1.0) -> bool:
        """Wait until the first `commands` commands sent to the board have been served (their replies written);
        False when that did not happen within `timeout_s` or the board is not running (unplugged, stopped)."""
        with self._served:
            return self._served.wait_for(lambda: not self.is_running or self._answered >= commands, timeout=timeout_s)

    def go_silent(self) -> None:
        """Keep reading commands but answer none (a hung firmware)."""
        with self._lock:
            self._silent, self._garbage = True, False

    def reply_garbage(self, junk: bytes = GARBAGE_REPLY) -> None:
        """Answer every command with `junk` (wrong baud rate, electrical noise, another device on the port)."""
        with self._lock:
            self._silent, self._garbage, self._junk = False, True, bytes(junk)

    def behave(self) -> None:
        """Back to normal replies after `go_silent()` or `reply_garbage()`."""
        with self._lock:
            self._silent = self._garbage = False

    def _serve(self, master_fd: int, wake_fd: int) -> None:
        message = bytearray()
        while self._serving:
            woken, chunk = self._wait_readable(master_fd, wake_fd, self._frame_gap_s if message else IDLE_POLL_S)
            if woken:
                break
            if chunk:
                message.extend(chunk)
                continue
            if message:  # quiet for one frame gap: the command is complete
                self._answer(master_fd, bytes(message))
                message.clear()

    def _answer(self, master_fd: int, message: bytes) -> None:
        command = message.decode("ascii", errors="replace")
        with self._lock:
            self._commands.append(command)
            silent, garbage, junk = self._silent, self._garbage, self._junk
        try:
            if not silent:
                self._reply(master_fd, junk if garbage else (self._execute(command) + "\r\n").encode("ascii"))
        finally:
            with self._served:
                self._answered += 1
                self._served.notify_all()

    def _reply(self, master_fd: int, reply: bytes) -> None:
        try:
            while reply:
                written = os.write(master_fd, reply)
                reply = reply[written:]
        except OSError:
            pass  # the driver went away mid-reply; the firmware would not notice either

    def _execute(self, command: str) -> str:
        """Do what the firmware does for one command and return its reply line."""
        if command in EXPRESSION_NAMES:
            self._set_frame(preset(command))
            return f"{REPLY_SHOWING}{command}"
        if command == CLEAR:
            self._set_frame(FaceFrame.blank())
            return REPLY_CLEARING
        if command == COMMAND_READ_TOUCH:
            return " ".join(str(value) for value in self.touch_values)
        if command == COMMAND_CALIBRATE:
            with self._lock:
                self._calibrations += 1
            return REPLY_CALIBRATED
        if command.startswith(_RAW_PREFIX):
            return self._execute_raw(command)
        return REPLY_UNKNOWN

    def _execute_raw(self, command: str) -> str:
        try:
            part, bitmap = decode_part(command)
        except FaceError:
            return REPLY_UNKNOWN  # stricter than the firmware, which would draw a half-parsed pattern
        with self._lock:
            current = self._frame
            parts = {"brow_left": current.brow_left, "brow_right": current.brow_right, "mouth": current.mouth}
            parts[part] = bitmap
            self._frame = FaceFrame(parts["brow_left"], parts["brow_right"], parts["mouth"])
        return raw_reply(part, bytes.fromhex(command[4:]))

    def _set_frame(self, frame: FaceFrame) -> None:
        with self._lock:
            self._frame = frame


def _touch_tuple(values: Iterable[int]) -> tuple[int, int, int, int]:
    as_tuple = tuple(int(value) for value in values)
    if len(as_tuple) != TOUCH_PAD_COUNT:
        raise ValueError(f"the face board has {TOUCH_PAD_COUNT} touch pads, got {len(as_tuple)} values")
    first, second, third, fourth = as_tuple
    return first, second, third, fourth
