"""A face frame as the face board's serial commands (`rawm`, `rawl`, `rawr` + hex), and back.

The board draws each matrix from bytes in its own orientation: the 8x16 mouth bitmap is rotated by 270 degrees
(to 16 rows x 8 columns) and each 8x8 brow by 90 degrees counter-clockwise, then every row is packed most significant
bit first and written as two upper-case hex digits. Upper case only, because the firmware's hex parser reads 0-9 and
A-F and silently stops at anything else.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from nicol.face.frame import BROW_SHAPE, MOUTH_SHAPE, BoolArray, FaceError, FaceFrame

FacePart = Literal["mouth", "brow_left", "brow_right"]

MOUTH_PREFIX = "rawm"
BROW_LEFT_PREFIX = "rawl"
BROW_RIGHT_PREFIX = "rawr"
PART_PREFIXES: dict[FacePart, str] = {
    "mouth": MOUTH_PREFIX,
    "brow_left": BROW_LEFT_PREFIX,
    "brow_right": BROW_RIGHT_PREFIX,
}
PART_SHAPES: dict[FacePart, tuple[int, int]] = {"mouth": MOUTH_SHAPE, "brow_left": BROW_SHAPE, "brow_right": BROW_SHAPE}
MOUTH_BYTES = MOUTH_SHAPE[1]
BROW_BYTES = BROW_SHAPE[1]
_PART_BY_PREFIX: dict[str, FacePart] = {prefix: part for part, prefix in PART_PREFIXES.items()}
_HEX_DIGITS = frozenset("0123456789ABCDEF")
_ROTATIONS_CCW: dict[FacePart, int] = {"mouth": 3, "brow_left": 1, "brow_right": 1}


class EncodedFrame(NamedTuple):
    """The three serial commands that show one frame, in the board's order (mouth, left brow, right brow)."""

    mouth: str
    brow_left: str
    brow_right: str


def part_bytes(part: FacePart, bitmap: npt.ArrayLike) -> bytes:
    """The bytes the board expects for one matrix: rotated into the board's orientation, packed MSB first."""
    bits = np.asarray(bitmap, dtype=bool)
    if bits.shape != PART_SHAPES[part]:
        raise FaceError(f"{part} must be {PART_SHAPES[part][0]}x{PART_SHAPES[part][1]}, got shape {bits.shape}")
    rotated = np.rot90(bits, _ROTATIONS_CCW[part])
    return np.packbits(rotated, axis=1, bitorder="big").reshape(-1).tobytes()


def bitmap_from_bytes(part: FacePart, data: bytes) -> BoolArray:
    """The logical bitmap (rows x columns, True = on) that `part_bytes` packed into `data`."""
    rows, columns = PART_SHAPES[part]
    expected = MOUTH_BYTES if part == "mouth" else BROW_BYTES
    if len(data) != expected:
        raise FaceError(f"{part} needs {expected} bytes, got {len(data)}")
    packed = np.frombuffer(data, dtype=np.uint8).reshape(-1, 1)
    rotated = np.unpackbits(packed, axis=1, bitorder="big").astype(bool)
    bitmap = np.rot90(rotated, -_ROTATIONS_CCW[part])
    if bitmap.shape != (rows, columns):  # pragma: no cover - guards the rotation table above
        raise FaceError(f"{part} decoded to shape {bitmap.shape}, expected {(rows, columns)}")
    return np.ascontiguousarray(bitmap)


def encode_part(part: FacePart, bitmap: npt.ArrayLike) -> str:
    """One serial command, e.g. `rawl1010101008080808` for the left brow of `happiness`."""
    return PART_PREFIXES[part] + "".join(f"{byte:02X}" for byte in part_bytes(part, bitmap))


def encode_frame(frame: FaceFrame) -> EncodedFrame:
    """The three commands that make the board show `frame`."""
    return EncodedFrame(
        mouth=encode_part("mouth", frame.mouth),
        brow_left=encode_part("brow_left", frame.brow_left),
        brow_right=encode_part("brow_right", frame.brow_right),
    )


def decode_command(command: str) -> tuple[FacePart, bytes]:
    """Which matrix a raw command addresses and its payload bytes; FaceError says what is malformed."""
    prefix = command[:4]
    part = _PART_BY_PREFIX.get(prefix)
    if part is None:
        raise FaceError(f"bad prefix {prefix!r} in {_clip(command)!r}: expected one of {', '.join(_PART_BY_PREFIX)}")
    payload = command[4:]
    byte_count = MOUTH_BYTES if part == "mouth" else BROW_BYTES
    if len(payload) != 2 * byte_count:
        raise FaceError(
            f"{prefix} needs {2 * byte_count} hex characters ({byte_count} bytes), got {len(payload)} "
            f"in {_clip(command)!r}"
        )
    for position, char in enumerate(payload):
        if char not in _HEX_DIGITS:
            raise FaceError(
                f"non-hex character {char!r} at position {position + len(prefix)} of {_clip(command)!r} "
                "(the board reads 0-9 and A-F only)"
            )
    return part, bytes.fromhex(payload)


def decode_part(command: str) -> tuple[FacePart, BoolArray]:
    """Which matrix a raw command addresses and the bitmap it shows there."""
    part, data = decode_command(command)
    return part, bitmap_from_bytes(part, data)


def decode_frame(mouth: str, brow_left: str, brow_right: str) -> FaceFrame:
    """The frame three commands show; each must address the matrix its argument names."""
    bitmaps: dict[FacePart, BoolArray] = {}
    expected: tuple[tuple[FacePart, str], ...] = (
        ("mouth", mouth),
        ("brow_left", brow_left),
        ("brow_right", brow_right),
    )
    for expected_part, command in expected:
        part, bitmap = decode_part(command)
        if part != expected_part:
            raise FaceError(
                f"expected a {PART_PREFIXES[expected_part]} command for the {expected_part}, got {_clip(command)!r}"
            )
        bitmaps[part] = bitmap
    return FaceFrame(bitmaps["brow_left"], bitmaps["brow_right"], bitmaps["mouth"])


def _clip(text: str, limit: int = 48) -> str:
    return text if len(text) <= limit else text[:limit] + "..."
