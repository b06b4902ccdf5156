"""The face board's serial strings: the presets must encode byte for byte as the board takes them."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from nicol.face import FaceError, FaceFrame
from nicol.face.codec import (
    EncodedFrame,
    bitmap_from_bytes,
    decode_command,
    decode_frame,
    decode_part,
    encode_frame,
    encode_part,
    part_bytes,
)
from nicol.face.presets import PRESET_NAMES, preset

# The presets' serial strings as the face board takes them: (mouth, left brow, right brow).
EXPECTED_SERIAL = {
    "happiness": ("rawm00000810204040404040402010080000", "rawl1010101008080808", "rawr0808080810101010"),
    "sadness": ("rawm00008040202020202020202040800000", "rawl2020101010080804", "rawr0408081010102020"),
    "anger": ("rawm00007884848484848484848484780000", "rawl0102020408101020", "rawr2010100804020201"),
    "disgust": ("rawm00000000F8888888888888F800000000", "rawl0101010100000000", "rawr0000000001010101"),
    "surprise": ("rawm00000078848484848484848478000000", "rawl0810101010100804", "rawr0408101010101008"),
    "fear": ("rawm00FC848484848484848484848484FC00", "rawl4040402020202010", "rawr1020202020404040"),
    "neutral": ("rawm00002020202020202020202020200000", "rawl0808080808080808", "rawr0808080808080808"),
    "clear": ("rawm00000000000000000000000000000000", "rawl0000000000000000", "rawr0000000000000000"),
}


def test_every_preset_has_its_expected_strings() -> None:
    assert set(EXPECTED_SERIAL) == set(PRESET_NAMES)


@pytest.mark.parametrize("name", sorted(EXPECTED_SERIAL))
def test_preset_encodes_byte_for_byte(name: str) -> None:
    assert encode_frame(preset(name)) == EncodedFrame(*EXPECTED_SERIAL[name])


@pytest.mark.parametrize("name", sorted(EXPECTED_SERIAL))
def test_preset_strings_decode_to_the_preset(name: str) -> None:
    assert decode_frame(*EXPECTED_SERIAL[name]) == preset(name)


def test_mouth_is_rotated_270_degrees_and_packed_msb_first() -> None:
    mouth = np.zeros((8, 16), dtype=bool)
    mouth[0, 0] = True  # top-left LED: after a 270 degree rotation it is row 0, last column -> 0x01
    mouth[7, 15] = True  # bottom-right: last row, first column -> 0x80
    data = part_bytes("mouth", mouth)
    assert data == bytes([0x01] + [0] * 14 + [0x80])
    assert encode_part("mouth", mouth) == "rawm01" + "00" * 14 + "80"


def test_brow_is_rotated_90_degrees_counter_clockwise() -> None:
    brow = np.zeros((8, 8), dtype=bool)
    brow[0, 7] = True  # top-right LED: after a CCW rotation it is the top-left bit -> first byte 0x80
    assert part_bytes("brow_left", brow) == bytes([0x80] + [0] * 7)
    assert encode_part("brow_right", brow) == "rawr80" + "00" * 7


frames = st.builds(
    FaceFrame,
    arrays(np.bool_, (8, 8)),
    arrays(np.bool_, (8, 8)),
    arrays(np.bool_, (8, 16)),
)


@settings(max_examples=150, deadline=None)
@given(frames)
def test_encode_then_decode_is_the_identity(frame: FaceFrame) -> None:
    encoded = encode_frame(frame)
    assert decode_frame(*encoded) == frame
    assert all(command[4:] == command[4:].upper() for command in encoded)
    assert [len(command) for command in encoded] == [4 + 32, 4 + 16, 4 + 16]


@settings(max_examples=80, deadline=None)
@given(st.binary(min_size=16, max_size=16))
def test_bytes_to_bitmap_and_back(data: bytes) -> None:
    assert part_bytes("mouth", bitmap_from_bytes("mouth", data)) == data


def test_decode_part_says_which_matrix() -> None:
    part, bitmap = decode_part("rawl1010101008080808")
    assert part == "brow_left"
    assert np.array_equal(bitmap, preset("happiness").brow_left)


@pytest.mark.parametrize(
    ("command", "problem"),
    [
        ("rawx1010101008080808", "bad prefix 'rawx'"),
        ("happiness", "bad prefix 'happ'"),
        ("rawl10101010080808", "needs 16 hex characters (8 bytes), got 14"),
        ("rawm" + "00" * 17, "needs 32 hex characters (16 bytes), got 34"),
        ("rawl10101010080808G8", "non-hex character 'G' at position 18"),
        ("rawl1010101008080a08", "non-hex character 'a' at position 17"),
    ],
)
def test_malformed_commands_name_the_problem(command: str, problem: str) -> None:
    with pytest.raises(FaceError, match=re.escape(problem)):
        decode_command(command)


def test_decode_frame_rejects_a_command_for_the_wrong_matrix() -> None:
    mouth, left, right = EXPECTED_SERIAL["anger"]
    with pytest.raises(FaceError, match="expected a rawl command for the brow_left"):
        decode_frame(mouth, right, left)


def test_wrong_bitmap_shape_is_refused() -> None:
    with pytest.raises(FaceError, match=r"mouth must be 8x16"):
        part_bytes("mouth", np.zeros((8, 8), dtype=bool))
    with pytest.raises(FaceError, match="needs 8 bytes"):
        bitmap_from_bytes("brow_left", b"\x00" * 7)
