"""A byte-level emulator of NICO's face board on a pseudo-terminal, for the real driver to talk to.

It serves the firmware's protocol on the pty master from a background thread: a command is the bytes that arrive
before a short quiet gap (as the firmware's read timeout frames it), the reply is the firmware's text with CRLF.
Its `port` is the pty's slave device, which `FaceBoard` opens like any serial port, so the driver under test is the
one that runs on the robot. Faults a real board shows can be switched on: `unplug()`, `go_silent()`,
`reply_garbage()`. Product code: `--backend emulated` runs on it too.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty
from collections.abc import Iterable
from types import TracebackType

from nicol.face import FaceError, FaceFrame
from nicol.face.codec import decode_part
from nicol.face.presets import CLEAR, EXPRESSION_NAMES, preset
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
_IDLE_POLL_S = 0.2  # only bounds how long `stop()` may wait when the wake-up pipe is lost
_READ_CHUNK = 4096
_RAW_PREFIX = "raw"


class FaceBoardEmulator:
    """NICO's face board on a pty: `port` to open, `frame` to see what it shows, faults to switch on."""

    def __init__(
        self, *, frame_gap_s: float = DEFAULT_FRAME_GAP_S, touch_values: Iterable[int] = (0,) * TOUCH_PAD_COUNT
    ) -> None:
        if frame_gap_s <= 0:
            raise ValueError(f"frame_gap_s must be > 0, got {frame_gap_s}")
        self._frame_gap_s = frame_gap_s
        self._lock = threading.Lock()
        self._frame = FaceFrame.blank()
        self._touch_values = _touch_tuple(touch_values)
        self._commands: list[str] = []
        self._calibrations = 0
        self._silent = False
        self._garbage = False
        self._junk = GARBAGE_REPLY
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self._wake_read_fd: int | None = None
        self._wake_write_fd: int | None = None
        self._port: str | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._unplugging = threading.Event()

    @property
    def port(self) -> str:
        """The device path the driver opens (the pty's slave)."""
        if self._port is None:
            raise RuntimeError("the face board emulator is not started: call start() first")
        return self._port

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

    @property
    def is_running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> FaceBoardEmulator:
        """Open the pty and serve the protocol until `stop()` or `unplug()`."""
        if self._thread is not None:
            raise RuntimeError("the face board emulator was started already")
        master_fd, slave_fd = os.openpty()
        tty.setraw(slave_fd)  # no echo, no CR/LF translation: the bytes on the wire are the bytes sent
        self._master_fd, self._slave_fd = master_fd, slave_fd
        self._port = os.ttyname(slave_fd)
        self._wake_read_fd, self._wake_write_fd = os.pipe()
        self._thread = threading.Thread(target=self._serve, name="face-board-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty; safe to call twice."""
        self._stopping.set()
        self._join_server()
        self._close_pty()
        for fd in (self._wake_read_fd, self._wake_write_fd):
            if fd is not None:
                os.close(fd)
        self._wake_read_fd = self._wake_write_fd = None

    def __enter__(self) -> FaceBoardEmulator:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.stop()

    def unplug(self) -> None:
        """The cable is pulled: the pty closes, so the driver's next read or write fails and the port vanishes."""
        self._unplugging.set()
        self._join_server()
        self._close_pty()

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

    def _join_server(self) -> None:
        if self._wake_write_fd is not None:
            with contextlib.suppress(OSError):  # a full or closed pipe: the server wakes on its idle poll anyway
                os.write(self._wake_write_fd, b"!")
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5 * _IDLE_POLL_S)

    def _close_pty(self) -> None:
        for fd in (self._master_fd, self._slave_fd):
            if fd is not None:
                with contextlib.suppress(OSError):  # closed already
                    os.close(fd)
        self._master_fd = self._slave_fd = None

    def _serve(self) -> None:
        master_fd, wake_fd = self._master_fd, self._wake_read_fd
        assert master_fd is not None and wake_fd is not None
        message = bytearray()
        while not (self._stopping.is_set() or self._unplugging.is_set()):
            timeout_s = self._frame_gap_s if message else _IDLE_POLL_S
            readable, _, _ = select.select([master_fd, wake_fd], [], [], timeout_s)
            if wake_fd in readable:
                break
            if master_fd in readable:
                try:
                    chunk = os.read(master_fd, _READ_CHUNK)
                except OSError:
                    chunk = b""  # no process has the slave open right now: nothing to read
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
        if silent:
            return
        reply = junk if garbage else (self._execute(command) + "\r\n").encode("ascii")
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
