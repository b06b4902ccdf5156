"""The real face board driver against the byte-level emulator on a pty: happy path and every failure."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from nicol.config.errors import NicolError
from nicol.face import FaceError, FaceFrame
from nicol.face.codec import encode_frame
from nicol.face.presets import PRESET_NAMES, preset
from nicol.hardware.emulated.face_board import FaceBoardEmulator
from nicol.hardware.real.face_board import (
    DEFAULT_RESET_WAIT_S,
    FaceBoard,
    FaceBoardDisconnectedError,
    FaceBoardError,
    FaceBoardPortError,
    FaceBoardReplyError,
    FaceBoardTimeoutError,
    FaceBoardUnknownCommandError,
    find_face_board_port,
    raw_reply,
)

REPLY_TIMEOUT_S = 0.25


@dataclass(frozen=True)
class FakePort:
    device: str
    manufacturer: str | None


@pytest.fixture
def emulator() -> Iterator[FaceBoardEmulator]:
    with FaceBoardEmulator(touch_values=(512, 498, 530, 505)) as running:
        yield running


@pytest.fixture
def board(emulator: FaceBoardEmulator) -> Iterator[FaceBoard]:
    with FaceBoard(emulator.port, reset_wait_s=0.0, reply_timeout_s=REPLY_TIMEOUT_S) as connected:
        yield connected


def wink() -> FaceFrame:
    brow_left = np.zeros((8, 8), dtype=bool)
    brow_left[2, :] = True
    brow_right = np.eye(8, dtype=bool)
    mouth = np.zeros((8, 16), dtype=bool)
    mouth[5, 3:13] = True
    mouth[4, 2] = mouth[4, 13] = True
    return FaceFrame(brow_left, brow_right, mouth)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_show_preset_by_name(board: FaceBoard, emulator: FaceBoardEmulator, name: str) -> None:
    board.show_preset("happiness" if name == "clear" else "fear")  # start from something else
    board.show_preset(name)
    assert emulator.frame == preset(name)
    assert board.shown_frame == preset(name)
    assert emulator.commands[-1] == name


def test_show_custom_frame_sends_rawl_rawr_rawm(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    frame = wink()
    board.show(frame)
    assert emulator.frame == frame
    encoded = encode_frame(frame)
    assert emulator.commands == (encoded.brow_left, encoded.brow_right, encoded.mouth)


def test_every_preset_as_raw_bitmaps(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    for name in PRESET_NAMES:
        board.show(preset(name))
        assert emulator.frame == preset(name), name


def test_touch_and_calibration(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    assert board.read_touch() == (512, 498, 530, 505)
    emulator.touch_values = (1, 2, 3, 4)
    assert board.read_touch() == (1, 2, 3, 4)
    board.calibrate()
    assert emulator.calibrations == 1


def test_raw_reply_is_the_firmware_echo() -> None:
    assert raw_reply("brow_left", bytes([0x10, 0x08, 0xFC])) == "Displaying on eyebrow l 0 101 82 FC "
    assert raw_reply("mouth", bytes([0, 0x0A])) == "Displaying on mouth:0 01 A "


def test_unknown_command(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    with pytest.raises(FaceBoardUnknownCommandError, match=r"does not know the command 'smile'") as caught:
        board.send_command("smile")
    assert caught.value.command == "smile" and caught.value.port == emulator.port
    with pytest.raises(FaceBoardUnknownCommandError):
        board.send_command("rawl10101010080808")  # a brow needs 16 hex characters
    board.show_preset("neutral")  # the board is still usable afterwards
    assert emulator.frame == preset("neutral")


def test_unknown_preset_name_is_refused_before_sending(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    with pytest.raises(FaceError, match="valid names"):
        board.show_preset("joy")
    assert emulator.commands == ()


def test_unplugged_mid_run(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    board.show_preset("happiness")
    emulator.unplug()
    with pytest.raises(FaceBoardDisconnectedError, match=r"failed while sending 'sadness'") as caught:
        board.show_preset("sadness")
    assert emulator.port in str(caught.value)
    assert isinstance(caught.value, NicolError)
    board.disconnect()
    assert not os.path.exists(emulator.port), "an unplugged board's port vanishes"
    with pytest.raises(FaceBoardPortError, match=f"cannot open face board port {emulator.port}"):
        board.connect()


def test_silent_board_times_out_in_bounded_time(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.go_silent()
    started = time.monotonic()
    with pytest.raises(FaceBoardTimeoutError) as caught:
        board.show_preset("anger")
    elapsed_s = time.monotonic() - started
    assert REPLY_TIMEOUT_S * 0.9 <= elapsed_s < REPLY_TIMEOUT_S + 0.5
    message = str(caught.value)
    assert emulator.port in message and "'anger'" in message and "0.25 s" in message


def test_a_frozen_clock_cannot_make_the_driver_hang(emulator: FaceBoardEmulator) -> None:
    emulator.go_silent()
    with FaceBoard(emulator.port, reset_wait_s=0.0, reply_timeout_s=0.1, clock=lambda: 0.0) as frozen:
        started = time.monotonic()
        with pytest.raises(FaceBoardTimeoutError):
            frozen.clear()
    assert time.monotonic() - started < 1.0


def test_garbage_reply_is_quoted(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.reply_garbage()
    with pytest.raises(FaceBoardReplyError, match=r"answered 'happiness' with garbage b'\\x00\\xfe") as caught:
        board.show_preset("happiness")
    assert isinstance(caught.value.reply, bytes) and caught.value.reply.startswith(b"\x00\xfe")
    emulator.behave()
    board.show_preset("happiness")
    assert emulator.frame == preset("happiness")


def test_an_unexpected_reply_is_quoted(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.reply_garbage(b"Showing sadness\r\n")
    with pytest.raises(FaceBoardReplyError, match=r"with 'Showing sadness', expected 'Showing happiness'"):
        board.show_preset("happiness")
    with pytest.raises(FaceBoardReplyError, match=r"expected 'Displaying on eyebrow l 0 0"):
        board.show(FaceFrame.blank())


def test_a_reply_without_line_end_is_quoted(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.reply_garbage(b"Showi")
    with pytest.raises(FaceBoardReplyError, match=r"with b'Showi' and no line end within 0.25 s"):
        board.show_preset("fear")


def test_missing_port_is_named() -> None:
    with pytest.raises(FaceBoardPortError, match=r"cannot open face board port /dev/nicol-face-missing"):
        FaceBoard("/dev/nicol-face-missing", reset_wait_s=0.0).connect()


def test_port_found_by_manufacturer(emulator: FaceBoardEmulator) -> None:
    ports = [FakePort("/dev/ttyUSB0", "FTDI"), FakePort(emulator.port, "Teensyduino"), FakePort("/dev/ttyS0", None)]
    assert find_face_board_port(lambda: ports) == emulator.port
    with FaceBoard(reset_wait_s=0.0, reply_timeout_s=REPLY_TIMEOUT_S, list_ports=lambda: ports) as found:
        assert found.port == emulator.port
        found.show_preset("surprise")
    assert emulator.frame == preset("surprise")


def test_no_board_found_lists_the_ports_seen() -> None:
    ports = [FakePort("/dev/ttyUSB0", "FTDI"), FakePort("/dev/ttyS0", None)]
    with pytest.raises(FaceBoardPortError, match=r"no face board found.*/dev/ttyS0 \(no manufacturer\), /dev/ttyUSB0"):
        FaceBoard(reset_wait_s=0.0, list_ports=lambda: ports).connect()


def test_connect_waits_for_the_board_reset_on_the_injected_sleep(emulator: FaceBoardEmulator) -> None:
    waits: list[float] = []
    with FaceBoard(emulator.port, sleep=waits.append, reply_timeout_s=REPLY_TIMEOUT_S) as connected:
        connected.clear()
    assert waits == [DEFAULT_RESET_WAIT_S]


def test_commands_need_a_connection(emulator: FaceBoardEmulator) -> None:
    board = FaceBoard(emulator.port, reset_wait_s=0.0)
    with pytest.raises(FaceBoardError, match="not connected"):
        board.show_preset("neutral")
    board.connect()
    board.disconnect()
    board.disconnect()
    with pytest.raises(FaceBoardError, match="not connected"):
        board.read_touch()


def test_a_touch_reply_that_is_not_four_numbers(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.reply_garbage()
    with pytest.raises(FaceBoardReplyError):
        board.read_touch()


def test_unplugged_while_waiting_for_a_reply(board: FaceBoard, emulator: FaceBoardEmulator) -> None:
    emulator.go_silent()
    unplugger = threading.Timer(0.05, emulator.unplug)
    unplugger.start()
    try:
        with pytest.raises(FaceBoardDisconnectedError, match=r"failed while sending 'clear'"):
            board.clear()
    finally:
        unplugger.join()
