"""One DYNAMIXEL Protocol 2.0 bus (a serial port) over `dynamixel-sdk`: ping, read, write, sync read, sync write.

The SDK reports failures as result codes and error bytes; here they become exceptions that say where: the port,
the servo ID and the joint it drives. Communication failures (no reply, a corrupt reply, the port gone) raise
`BusCommunicationError` after a bounded number of retries; a servo that answers but flags a problem (the status
packet's error byte, the alert bit with its Hardware Error Status: overload, overheating, voltage) raises
`DeviceError`, never retried. Every wait is bounded by `reply_timeout_s` on the monotonic clock.

A transfer never leaves the port unusable: the SDK's `is_using` flag is cleared after every SDK call, however it
ended (an error, a KeyboardInterrupt or a signal's exception landing inside it), and bytes left on the line by an
interrupted transfer or a reply that came after its timeout are dropped before the next request (`late_bytes`
counts them), so a late reply is never read as the answer to a later request. A reply that is still on its way
holds the line, so the next request's first servo seems silent too: until a Sync Read gets every reply, its
failures name the servo whose reply went missing first.
"""

from __future__ import annotations

import functools
import logging
import select
import termios
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, NoReturn, TypeVar

import serial
from dynamixel_sdk import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from nicol.config.errors import NicolError
from nicol.hardware.errors import require_non_negative, require_positive
from nicol.hardware.real.control_tables import (
    STATUS_ALERT_BIT,
    STATUS_ERRORS,
    ControlTable,
    Register,
    describe_hardware_error,
    model_by_number,
)
from nicol.hardware.real.port_errors import port_failure_reason

log = logging.getLogger("nicol.dynamixel")
_T = TypeVar("_T")
SdkCall = Callable[["_BoundedPortHandler"], tuple[Any, int, int]]  # (value, COMM_* result, status error byte)

DEFAULT_BAUD_RATE = 1_000_000
DEFAULT_REPLY_TIMEOUT_S = 0.034  # the SDK's own: twice a USB adapter's 16 ms latency timer, plus 2 ms
DEFAULT_RETRIES = 2
MAX_SERVO_ID = 252
_POLL_WAIT_MS = 2.0  # longest single wait for reply bytes; the reply timeout bounds the total
# Firmware Version address for models the scan does not know: the X / P series layout.
_FALLBACK_FIRMWARE_REGISTER = Register(6, 1)

_COMM_WORDS = {
    COMM_RX_TIMEOUT: "no status packet (timeout)",
    COMM_RX_CORRUPT: "corrupt status packet (CRC or framing)",
    COMM_RX_FAIL: "no status packet",
    COMM_TX_FAIL: "the instruction packet could not be sent",
    COMM_TX_ERROR: "the instruction packet is malformed",
    COMM_PORT_BUSY: "the port is busy",
    COMM_NOT_AVAILABLE: "not available on this protocol",
}


class BusError(NicolError):
    """A DYNAMIXEL bus failure; `port`, `dxl_id` and `joint` say where (None where not one servo's)."""

    def __init__(self, message: str, *, port: str, dxl_id: int | None = None, joint: str | None = None) -> None:
        super().__init__(message)
        self.port = port
        self.dxl_id = dxl_id
        self.joint = joint


class BusCommunicationError(BusError):
    """No usable reply: a timeout, a corrupt packet (CRC), a failed transmit; `result` is the SDK's COMM_* code."""

    def __init__(
        self, message: str, *, port: str, dxl_id: int | None = None, joint: str | None = None, result: int = 0
    ) -> None:
        super().__init__(message, port=port, dxl_id=dxl_id, joint=joint)
        self.result = result


class BusPortError(BusCommunicationError):
    """The serial port could not be opened, or vanished while in use (unplugged)."""


class DeviceError(BusError):
    """The servo answered with an error: `error_byte` from its status packet, `hardware_error` from its table."""

    def __init__(
        self,
        message: str,
        *,
        port: str,
        dxl_id: int,
        joint: str | None = None,
        error_byte: int = 0,
        hardware_error: int | None = None,
    ) -> None:
        super().__init__(message, port=port, dxl_id=dxl_id, joint=joint)
        self.error_byte = error_byte
        self.hardware_error = hardware_error


@dataclass(frozen=True)
class ServoLabel:
    """What the bus knows of one servo: the joint it drives and its model's table."""

    joint: str
    table: ControlTable


@dataclass(frozen=True)
class ScanResult:
    dxl_id: int
    model_number: int
    model: str | None  # None: a model number no table here knows
    firmware_version: int | None


class _BoundedPortHandler(PortHandler):  # type: ignore[misc]  # the SDK ships no type hints
    """The SDK's port with a configurable reply timeout, the monotonic clock, and byte counters."""

    def __init__(self, port_name: str, reply_timeout_s: float) -> None:
        super().__init__(port_name)
        self.reply_timeout_ms = reply_timeout_s * 1000.0
        self.bytes_written = 0
        self.bytes_read = 0

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - the SDK's name
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + self.reply_timeout_ms

    def getCurrentTime(self) -> float:  # noqa: N802 - the SDK's name
        return time.monotonic() * 1000.0

    def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802 - the SDK's name
        written = int(self.ser.write(bytes(packet)))
        self.bytes_written += written
        return written

    def readPort(self, length: int) -> bytes:  # noqa: N802 - the SDK's name
        data: bytes = self.ser.read(length)
        if not data:
            # The SDK polls in a busy loop; wait on the port instead (bounded by the packet's time left), so the
            # CPU, and the interpreter lock an in-process emulator needs, are free while the reply travels.
            left_ms = self.packet_timeout - (self.getCurrentTime() - self.packet_start_time)
            if left_ms > 0:
                select.select([self.ser.fileno()], [], [], min(left_ms, _POLL_WAIT_MS) / 1000.0)
                data = self.ser.read(length)
        self.bytes_read += len(data)
        return data


def _result_words(result: int) -> str:
    """The SDK's COMM_* result in words."""
    return _COMM_WORDS.get(result, f"result {result}")


class DynamixelBus:
    """One serial port with DYNAMIXEL Protocol 2.0 servos on it."""

    def __init__(
        self,
        port: str,
        baud_rate: int = DEFAULT_BAUD_RATE,
        *,
        reply_timeout_s: float = DEFAULT_REPLY_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        servos: Mapping[int, ServoLabel] | None = None,
    ) -> None:
        require_positive("reply_timeout_s", reply_timeout_s)
        require_non_negative("retries", retries)
        self.port = port
        self.baud_rate = baud_rate
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.servos: dict[int, ServoLabel] = dict(servos or {})
        self._port_handler: _BoundedPortHandler | None = None
        self._packet_handler: Any = PacketHandler(2.0)
        self.retries_used = 0  # how many attempts had to be repeated since opening (a health figure)
        self.late_bytes = 0  # bytes found waiting before a request: replies that came after their timeout
        self.reply_waits_s: dict[int, float] = {}  # the last sync read: how long each servo's reply took [s]
        self._missing_since: int | None = None  # the servo whose missing reply began this run of failed sync reads

    # --- lifecycle -----------------------------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self._port_handler is not None

    def open(self) -> None:
        """Open the port at the baud rate; BusPortError names the port when it cannot."""
        if self._port_handler is not None:
            return
        handler = _BoundedPortHandler(self.port, self.reply_timeout_s)
        handler.baudrate = self.baud_rate
        if handler.getCFlagBaud(self.baud_rate) <= 0:
            raise BusPortError(f"bus {self.port}: baud rate {self.baud_rate} is not supported", port=self.port)
        try:
            handler.openPort()
        except (serial.SerialException, OSError, ValueError) as error:
            raise BusPortError(
                f"cannot open DYNAMIXEL bus {self.port}: {port_failure_reason(error)}", port=self.port
            ) from None
        self._port_handler = handler

    def close(self) -> None:
        """Close the port; safe to call twice or after the port vanished."""
        handler, self._port_handler = self._port_handler, None
        if handler is not None and handler.ser is not None:
            try:
                handler.closePort()
            except (serial.SerialException, OSError, termios.error) as error:
                log.debug("closing %s: %s", self.port, error)

    def __enter__(self) -> DynamixelBus:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()

    @property
    def bytes_written(self) -> int:
        return self._port_handler.bytes_written if self._port_handler is not None else 0

    @property
    def bytes_read(self) -> int:
        return self._port_handler.bytes_read if self._port_handler is not None else 0

    # --- single-servo instructions -------------------------------------------------------------------------------
    def ping(self, dxl_id: int, *, retries: int | None = None, check_alert: bool = True) -> int:
        """The servo's model number (`check_alert` False: answer even when the servo is in a hardware error)."""
        model_number: int = self._attempt(
            dxl_id, "ping", lambda handler: self._packet_handler.ping(handler, dxl_id), retries, check_alert=check_alert
        )
        return model_number

    def read(self, dxl_id: int, register: Register, *, retries: int | None = None, check_alert: bool = True) -> int:
        """One register's raw value."""
        data: list[int] = self._attempt(
            dxl_id,
            f"read {register.size} B at {register.address}",
            lambda handler: self._packet_handler.readTxRx(handler, dxl_id, register.address, register.size),
            retries,
            check_alert=check_alert,
        )
        if len(data) < register.size:
            raise self._communication_error(dxl_id, f"short reply to a read at {register.address}", COMM_RX_CORRUPT)
        return register.decode(bytes(data))

    def write(self, dxl_id: int, register: Register, value: int) -> None:
        """Write one register and wait for the servo's acknowledgement."""
        payload = list(register.encode(value))

        def call(handler: _BoundedPortHandler) -> tuple[None, int, int]:
            result, error = self._packet_handler.writeTxRx(handler, dxl_id, register.address, register.size, payload)
            return None, result, error

        self._attempt(dxl_id, f"write {value} at {register.address}", call, None)

    def reboot(self, dxl_id: int) -> None:
        """Reboot one servo: the way to clear a hardware error (overload) once its cause is gone."""

        def call(handler: _BoundedPortHandler) -> tuple[None, int, int]:
            result, error = self._packet_handler.reboot(handler, dxl_id)
            return None, result, error

        self._attempt(dxl_id, "reboot", call, None, check_alert=False)

    # --- group instructions --------------------------------------------------------------------------------------
    def sync_write(self, register: Register, values: Mapping[int, int]) -> None:
        """One Sync Write of `register` to many servos (no reply comes back, so only a failed transmit retries)."""
        if not values:
            return
        group = GroupSyncWrite(self._handler(), self._packet_handler, register.address, register.size)
        for dxl_id, value in values.items():
            group.addParam(dxl_id, list(register.encode(value)))
        for attempt in range(self.retries + 1):
            self._drop_stale_input(self._handler())
            result = self._guarded(None, "sync write", group.txPacket)
            if result == COMM_SUCCESS:
                return
            if attempt < self.retries:
                self.retries_used += 1
        raise self._communication_error(
            None, f"sync write at {register.address} failed: {_result_words(result)}", result
        )

    def sync_read(
        self, start_address: int, length: int, ids: Sequence[int], *, retries: int | None = None
    ) -> dict[int, bytes]:
        """One Sync Read of `length` bytes from `start_address` on each servo: id -> bytes.

        The SDK's GroupSyncRead sends the instruction; each status packet is then taken with the packet handler's
        `readRx` so its error byte is checked too (GroupSyncRead itself drops it). `reply_waits_s` records how long
        each reply took to arrive. A failure names the servo whose reply went missing first since the last Sync
        Read that got every reply (a late reply holds the line: the next request's servos seem silent too).
        """
        if not ids:
            return {}
        handler = self._handler()
        tries = (self.retries if retries is None else retries) + 1
        group = GroupSyncRead(handler, self._packet_handler, start_address, length)
        for dxl_id in ids:
            group.addParam(dxl_id)
        first_failure: BusCommunicationError | None = None  # the first attempt's names the servo that began it
        self.reply_waits_s = {}
        for attempt in range(tries):
            if attempt:
                self.retries_used += 1
            self._drop_stale_input(handler)
            result = self._guarded(None, "sync read", group.txPacket)
            if result != COMM_SUCCESS:
                first_failure = first_failure or self._communication_error(
                    None, f"sync read could not be sent: {_result_words(result)}", result
                )
                continue
            replies: dict[int, bytes] = {}
            for dxl_id in ids:
                read_reply = functools.partial(self._packet_handler.readRx, handler, dxl_id, length)
                waited_from_s = time.monotonic()
                data, result, error = self._guarded(dxl_id, "sync read", read_reply)
                self.reply_waits_s[dxl_id] = time.monotonic() - waited_from_s
                if result != COMM_SUCCESS or len(data) < length:
                    if self._missing_since is None:
                        self._missing_since = dxl_id
                    first_failure = first_failure or self._failed(self._missing_since, "sync read", result, tries)
                    break
                if error:
                    self._raise_device_error(dxl_id, "sync read", error)
                replies[dxl_id] = bytes(data)
            else:
                self._missing_since = None
                return replies
        assert first_failure is not None
        raise first_failure

    def scan(self, ids: Iterable[int], *, retries: int = 0) -> list[ScanResult]:
        """Ping each ID once (no retries by default: a missing servo costs one timeout) and read its firmware."""
        found: list[ScanResult] = []
        for dxl_id in ids:
            if not 0 <= dxl_id <= MAX_SERVO_ID:
                raise BusError(f"bus {self.port}: servo IDs are 0..{MAX_SERVO_ID}, got {dxl_id}", port=self.port)
            try:
                model_number = self.ping(dxl_id, retries=retries, check_alert=False)
            except BusPortError:
                raise
            except BusCommunicationError:
                continue
            table = model_by_number(model_number)
            register = table.register("firmware_version") if table is not None else _FALLBACK_FIRMWARE_REGISTER
            try:
                firmware: int | None = self.read(dxl_id, register, retries=retries, check_alert=False)
            except BusPortError:
                raise
            except (BusCommunicationError, DeviceError):
                firmware = None
            found.append(ScanResult(dxl_id, model_number, table.model if table else None, firmware))
        return found

    # --- plumbing ------------------------------------------------------------------------------------------------
    def _handler(self) -> _BoundedPortHandler:
        if self._port_handler is None:
            raise BusPortError(f"bus {self.port} is not open: call open() first", port=self.port)
        return self._port_handler

    def _joint(self, dxl_id: int | None) -> str | None:
        label = self.servos.get(dxl_id) if dxl_id is not None else None
        return label.joint if label is not None else None

    def _where(self, dxl_id: int | None) -> str:
        if dxl_id is None:
            return f"bus {self.port}"
        joint = self._joint(dxl_id)
        return f"{joint} (ID {dxl_id} on {self.port})" if joint else f"ID {dxl_id} on {self.port}"

    def _drop_stale_input(self, handler: _BoundedPortHandler) -> None:
        """Drop bytes nobody waits for (a reply after its timeout, the rest of an interrupted transfer)."""
        try:
            waiting = int(handler.ser.in_waiting)
            if waiting:
                handler.ser.reset_input_buffer()
                self.late_bytes += waiting
                log.debug("%s: dropped %d stale bytes", self.port, waiting)
        except (serial.SerialException, OSError, termios.error):
            pass  # the port failed: the request that follows says so

    def _guarded(self, dxl_id: int | None, doing: str, call: Callable[[], _T]) -> _T:
        """Run one SDK call; a serial failure (the port vanished) becomes BusPortError. However the call ends (an
        error, KeyboardInterrupt, a signal handler's exception inside the SDK), the port is left free for the next."""
        handler = self._handler()
        try:
            return call()
        except (serial.SerialException, OSError, termios.error) as error:
            raise BusPortError(
                f"{self._where(dxl_id)}: the port failed during {doing}: {port_failure_reason(error)} (unplugged?)",
                port=self.port,
                dxl_id=dxl_id,
                joint=self._joint(dxl_id),
            ) from None
        finally:
            handler.is_using = False

    def _attempt(self, dxl_id: int, doing: str, call: SdkCall, retries: int | None, *, check_alert: bool = True) -> Any:
        """A request with a reply, repeated on communication failures up to the retry count."""
        handler = self._handler()
        tries = (self.retries if retries is None else retries) + 1
        result = COMM_TX_FAIL
        for attempt in range(tries):
            if attempt:
                self.retries_used += 1
            self._drop_stale_input(handler)
            value, result, error = self._guarded(dxl_id, doing, lambda: call(handler))
            if result == COMM_SUCCESS:
                if error and (check_alert or error & ~STATUS_ALERT_BIT):
                    self._raise_device_error(dxl_id, doing, error)
                return value
        raise self._failed(dxl_id, doing, result, tries)

    def _failed(self, dxl_id: int, doing: str, result: int, tries: int = 0) -> BusCommunicationError:
        tried = f" after {tries} tries" if tries > 1 else ""
        return self._communication_error(dxl_id, f"{doing} failed{tried}: {_result_words(result)}", result)

    def _communication_error(self, dxl_id: int | None, what: str, result: int) -> BusCommunicationError:
        """The one way this bus words an exchange that got no usable reply: where (the bus or the servo), what."""
        return BusCommunicationError(
            f"{self._where(dxl_id)}: {what}", port=self.port, dxl_id=dxl_id, joint=self._joint(dxl_id), result=result
        )

    def _raise_device_error(self, dxl_id: int, doing: str, error: int) -> NoReturn:
        words = []
        number = error & ~STATUS_ALERT_BIT
        if number:
            words.append(STATUS_ERRORS.get(number, f"error {number}"))
        hardware: int | None = None
        if error & STATUS_ALERT_BIT:
            label = self.servos.get(dxl_id)
            if label is not None and label.table.has("hardware_error_status"):
                try:
                    status = label.table.register("hardware_error_status")
                    hardware = self.read(dxl_id, status, retries=0, check_alert=False)
                except (BusCommunicationError, DeviceError):
                    hardware = None
            words.append(describe_hardware_error(hardware) if hardware is not None else "hardware error (alert)")
        raise DeviceError(
            f"{self._where(dxl_id)} reports {', '.join(words)} (during {doing})",
            port=self.port,
            dxl_id=dxl_id,
            joint=self._joint(dxl_id),
            error_byte=error,
            hardware_error=hardware,
        )
