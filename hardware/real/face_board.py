"""Driver for NICO's face board (a Teensy LC behind the head shell) over USB serial.

The protocol is plain ASCII with no terminator: the firmware frames a command by a short read timeout, so the driver
sends one command, waits for its CRLF-terminated reply and checks it before sending the next. Every read is bounded:
a board that is unplugged, silent or confused becomes a `FaceBoardError` that names the port and the command, never
a hang. Wire-level strings (commands and the replies the firmware prints) live here and nowhere above.

A control loop checks the board without waiting on it: `start_poll()` sends a touch-pad read, `poll_reply()` looks,
never waiting, whether its reply has come; the next command finishes a poll still open.
"""

from __future__ import annotations

import contextlib
import math
import re
import time
from collections.abc import Callable, Iterable
from types import TracebackType
from typing import Any, Protocol

import serial
from serial.tools import list_ports as serial_list_ports

from nicol.config.errors import NicolError
from nicol.face import FaceFrame
from nicol.face.codec import FacePart, decode_command, encode_frame
from nicol.face.presets import CLEAR, EXPRESSION_NAMES, preset
from nicol.hardware.errors import require_non_negative, require_positive
from nicol.hardware.real.port_errors import port_failure_reason

BAUD_RATE = 115200
MANUFACTURER_MARK = "duino"  # Teensyduino / Arduino: the USB manufacturer string of the face board
DEFAULT_RESET_WAIT_S = 2.0  # opening the port resets the board; it listens again after about 2 s
DEFAULT_REPLY_TIMEOUT_S = 1.0
READ_POLL_S = 0.016  # one bounded serial read, the firmware's own framing timeout
_DRAIN_MAX_READS = 64

# What the firmware prints (each line ends in CRLF).
REPLY_SHOWING = "Showing "
REPLY_CLEARING = "Clearing LCDs"
REPLY_MOUTH = "Displaying on mouth:"
REPLY_BROW = "Displaying on eyebrow "
REPLY_CALIBRATED = "Capacitive pads callibrated"  # sic: the firmware's spelling
REPLY_UNKNOWN = "Unknown command. Will not show anything"
COMMAND_CLEAR = CLEAR
COMMAND_READ_TOUCH = "caprt"
COMMAND_CALIBRATE = "capca"
TOUCH_PAD_COUNT = 4
_BROW_SIDE: dict[FacePart, str] = {"brow_left": "l", "brow_right": "r"}
_TOUCH_REPLY = re.compile(r"(?:[A-Za-z ]+:)?\s*(-?\d+)[\s,;]+(-?\d+)[\s,;]+(-?\d+)[\s,;]+(-?\d+)\s*")


class FaceBoardError(NicolError):
    """The face board could not do what was asked; `port` and `command` say where and what."""

    def __init__(self, message: str, *, port: str | None = None, command: str | None = None) -> None:
        super().__init__(message)
        self.port = port
        self.command = command


class FaceBoardPortError(FaceBoardError):
    """No face board port was found, or the port could not be opened."""


class FaceBoardDisconnectedError(FaceBoardError):
    """The port failed while in use: the board was unplugged or reset."""


class FaceBoardTimeoutError(FaceBoardError):
    """The board did not answer a command within the reply timeout."""


class FaceBoardReplyError(FaceBoardError):
    """The board answered with something other than the reply the command calls for; `reply` holds it."""

    def __init__(self, message: str, *, reply: bytes | str, port: str | None = None, command: str | None = None):
        super().__init__(message, port=port, command=command)
        self.reply = reply


class FaceBoardUnknownCommandError(FaceBoardError):
    """The board answered `Unknown command`: it received something it does not understand."""


class PortInfo(Protocol):
    """What the driver reads of a serial port listing (pyserial's `ListPortInfo` fits)."""

    @property
    def device(self) -> str: ...

    @property
    def manufacturer(self) -> str | None: ...


PortLister = Callable[[], Iterable[PortInfo]]


def list_serial_ports() -> list[PortInfo]:
    """The serial ports the operating system knows, as pyserial lists them."""
    return list(serial_list_ports.comports())


def find_face_board_port(list_ports: PortLister = list_serial_ports) -> str:
    """The device of the first port (by name) whose USB manufacturer contains "duino", like NICO's own software."""
    ports = sorted(list_ports(), key=lambda port: port.device)
    for port in ports:
        if MANUFACTURER_MARK in (port.manufacturer or "").lower():
            return port.device
    seen = ", ".join(f"{port.device} ({port.manufacturer or 'no manufacturer'})" for port in ports) or "none"
    raise FaceBoardPortError(
        f"no face board found: no serial port has a USB manufacturer containing {MANUFACTURER_MARK!r} "
        f"(ports seen: {seen}); pass the port explicitly"
    )


def raw_reply(part: FacePart, data: bytes) -> str:
    """The line the firmware prints after a raw command: each byte as its index, a space and unpadded hex."""
    echoed = "".join(f"{index} {byte:X}" for index, byte in enumerate(data))
    prefix = REPLY_MOUTH if part == "mouth" else f"{REPLY_BROW}{_BROW_SIDE[part]} "
    return f"{prefix}{echoed} "


class FaceBoard:
    """NICO's face board: shows frames and presets, reads the four touch pads.

    `port` None finds the board by its USB manufacturer (`list_ports` is injectable for tests). `sleep` and `clock`
    are injectable too, so tests wait neither for the board's reset nor longer than the bounded serial reads.
    """

    def __init__(
        self,
        port: str | None = None,
        *,
        reply_timeout_s: float = DEFAULT_REPLY_TIMEOUT_S,
        reset_wait_s: float = DEFAULT_RESET_WAIT_S,
        list_ports: PortLister = list_serial_ports,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        require_positive("reply_timeout_s", reply_timeout_s)
        require_non_negative("reset_wait_s", reset_wait_s)
        self._requested_port = port
        self._port = port
        self._reply_timeout_s = reply_timeout_s
        self._reset_wait_s = reset_wait_s
        self._list_ports = list_ports
        self._sleep = sleep
        self._clock = clock
        self._serial: Any = None
        self._pending = bytearray()
        self._shown: FaceFrame | None = None
        self._polling = False
        self.commands_sent = 0  # commands written to the port (an emulator serves as many)

    @property
    def port(self) -> str | None:
        """The serial device in use (found on `connect()` when none was given)."""
        return self._port

    @property
    def is_connected(self) -> bool:
        return self._serial is not None

    @property
    def shown_frame(self) -> FaceFrame | None:
        """The frame the board confirmed showing last, None before the first."""
        return self._shown

    def connect(self) -> None:
        """Open the port and wait out the board's reset; does nothing when already connected."""
        if self._serial is not None:
            return
        port = self._requested_port or find_face_board_port(self._list_ports)
        self._port = port
        try:
            self._serial = serial.Serial(
                port=port, baudrate=BAUD_RATE, timeout=READ_POLL_S, write_timeout=self._reply_timeout_s
            )
        except (serial.SerialException, OSError, ValueError) as error:
            raise FaceBoardPortError(
                f"cannot open face board port {port}: {port_failure_reason(error)}", port=port
            ) from None
        self._pending.clear()
        if self._reset_wait_s > 0:
            self._sleep(self._reset_wait_s)
        self._drain(command=None)

    def disconnect(self) -> None:
        """Close the port; safe to call twice or after the board vanished."""
        connection, self._serial = self._serial, None
        self._pending.clear()
        self._polling = False
        if connection is None:
            return
        with contextlib.suppress(serial.SerialException, OSError):  # the port is gone already (unplugged)
            connection.close()

    def __enter__(self) -> FaceBoard:
        self.connect()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.disconnect()

    def show(self, frame: FaceFrame) -> None:
        """Show a frame: sends rawl, rawr and rawm and checks that the board echoes each one's bytes."""
        encoded = encode_frame(frame)
        for command in (encoded.brow_left, encoded.brow_right, encoded.mouth):
            part, data = decode_command(command)
            self._expect(command, raw_reply(part, data))
        self._shown = frame

    def show_preset(self, name: str) -> None:
        """Show one of the seven expressions (or `clear`) by name, as the firmware draws it."""
        key = name.strip().lower()
        frame = preset(key)  # FaceError listing the valid names before anything is sent
        if key == CLEAR:
            self.clear()
            return
        if key not in EXPRESSION_NAMES:  # pragma: no cover - every preset but clear is an expression
            raise FaceBoardError(f"{key!r} is not a board expression", port=self._port, command=key)
        self._expect(key, f"{REPLY_SHOWING}{key}")
        self._shown = frame

    def clear(self) -> None:
        """Switch every LED off."""
        self._expect(COMMAND_CLEAR, REPLY_CLEARING)
        self._shown = FaceFrame.blank()

    def read_touch(self) -> tuple[int, int, int, int]:
        """The four capacitive touch pads' readings."""
        return self._touch_readings(self.send_command(COMMAND_READ_TOUCH))

    def start_poll(self) -> None:
        """Send a touch-pad read that checks the board answers, without waiting for its reply (`poll_reply`)."""
        self._finish_poll()
        self._write(COMMAND_READ_TOUCH)
        self._polling = True

    def poll_reply(self) -> bool:
        """Whether the poll's reply has come (and is four touch readings), without waiting; FaceBoardError when the
        port failed or the reply is not one. True when no poll is open."""
        if not self._polling:
            return True
        connection = self._require_connection(COMMAND_READ_TOUCH)
        try:
            waiting = connection.in_waiting
            if waiting:
                self._pending.extend(connection.read(waiting))
        except (serial.SerialException, OSError) as error:
            self._polling = False
            raise self._disconnected(COMMAND_READ_TOUCH, error) from None
        if b"\n" not in self._pending:
            return False
        self._polling = False
        self._touch_readings(self._take_line(COMMAND_READ_TOUCH))
        return True

    def abandon_poll(self) -> None:
        """Give up waiting for the poll's reply; should it come later, it is dropped before the next command."""
        self._polling = False

    def _finish_poll(self) -> None:
        if self._polling:
            self._polling = False
            self._touch_readings(self._read_line(COMMAND_READ_TOUCH))

    def _touch_readings(self, reply: str) -> tuple[int, int, int, int]:
        match = _TOUCH_REPLY.fullmatch(reply)
        if match is None:
            raise FaceBoardReplyError(
                f"face board on {self._port} answered {COMMAND_READ_TOUCH!r} with {reply!r}, "
                f"expected {TOUCH_PAD_COUNT} touch readings",
                reply=reply,
                port=self._port,
                command=COMMAND_READ_TOUCH,
            )
        first, second, third, fourth = (int(value) for value in match.groups())
        return first, second, third, fourth

    def calibrate(self) -> None:
        """Re-zero the touch pads (do it with no hand on the head)."""
        self._expect(COMMAND_CALIBRATE, REPLY_CALIBRATED)

    def send_command(self, command: str) -> str:
        """Send one command and return the first line of the reply (without CRLF).

        Raises FaceBoardUnknownCommandError when the board does not understand it.
        """
        self._require_connection(command)
        if not command or not command.isascii() or any(char in command for char in "\r\n"):
            raise FaceBoardError(f"a face board command is one line of ASCII, got {command!r}", port=self._port)
        self._finish_poll()
        self._write(command)
        reply = self._read_line(command)
        if reply.startswith(REPLY_UNKNOWN):
            raise FaceBoardUnknownCommandError(
                f"face board on {self._port} does not know the command {command!r} (it answered {reply!r})",
                port=self._port,
                command=command,
            )
        return reply

    def _write(self, command: str) -> None:
        """Drop what nobody asked for, then send one command."""
        connection = self._require_connection(command)
        self._drain(command)
        try:
            connection.write(command.encode("ascii"))
            connection.flush()
        except serial.SerialTimeoutException:
            raise FaceBoardTimeoutError(
                f"face board on {self._port} did not accept {command!r} within {self._reply_timeout_s:g} s",
                port=self._port,
                command=command,
            ) from None
        except (serial.SerialException, OSError) as error:
            raise self._disconnected(command, error) from None
        self.commands_sent += 1

    def _expect(self, command: str, expected: str) -> None:
        reply = self.send_command(command)
        if reply.strip() != expected.strip():
            raise FaceBoardReplyError(
                f"face board on {self._port} answered {command!r} with {reply!r}, expected {expected!r}",
                reply=reply,
                port=self._port,
                command=command,
            )

    def _require_connection(self, command: str) -> Any:
        if self._serial is None:
            raise FaceBoardError(
                f"face board {self._port or '(port not chosen yet)'} is not connected: call connect() first",
                port=self._port,
                command=command,
            )
        return self._serial

    def _read_line(self, command: str) -> str:
        """One reply line, bounded by the reply timeout on the clock and by a count of bounded serial reads."""
        connection = self._require_connection(command)
        deadline = self._clock() + self._reply_timeout_s
        reads_left = math.ceil(self._reply_timeout_s / READ_POLL_S) + 1  # still ends if the clock is frozen
        while b"\n" not in self._pending:
            if reads_left <= 0 or self._clock() >= deadline:
                if self._pending:
                    partial = bytes(self._pending)
                    self._pending.clear()
                    raise FaceBoardReplyError(
                        f"face board on {self._port} answered {command!r} with {partial!r} and no line end "
                        f"within {self._reply_timeout_s:g} s",
                        reply=partial,
                        port=self._port,
                        command=command,
                    )
                raise FaceBoardTimeoutError(
                    f"face board on {self._port} did not answer {command!r} within {self._reply_timeout_s:g} s",
                    port=self._port,
                    command=command,
                )
            reads_left -= 1
            try:
                chunk = connection.read(max(1, connection.in_waiting))
            except (serial.SerialException, OSError) as error:
                raise self._disconnected(command, error) from None
            self._pending.extend(chunk)
        return self._take_line(command)

    def _take_line(self, command: str) -> str:
        """The first complete line of what has arrived, without its CRLF."""
        end = self._pending.index(b"\n")
        raw_line = bytes(self._pending[:end]).rstrip(b"\r")
        del self._pending[: end + 1]
        try:
            return raw_line.decode("ascii")
        except UnicodeDecodeError:
            raise FaceBoardReplyError(
                f"face board on {self._port} answered {command!r} with garbage {raw_line!r}",
                reply=raw_line,
                port=self._port,
                command=command,
            ) from None

    def _drain(self, command: str | None) -> None:
        """Drop bytes nobody asked for (boot messages, the echo after `Unknown command`) without blocking."""
        connection = self._require_connection(command or "")
        self._pending.clear()
        try:
            for _ in range(_DRAIN_MAX_READS):
                waiting = connection.in_waiting
                if not waiting:
                    return
                connection.read(waiting)
        except (serial.SerialException, OSError) as error:
            raise self._disconnected(command, error) from None

    def _disconnected(self, command: str | None, error: BaseException) -> FaceBoardDisconnectedError:
        doing = f" while sending {command!r}" if command else ""
        return FaceBoardDisconnectedError(
            f"face board on {self._port} failed{doing}: {port_failure_reason(error)} (unplugged?)",
            port=self._port,
            command=command,
        )
