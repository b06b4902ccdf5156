"""Face frames written by hand: ASCII art (`#` on, `.` off) or a 0/1 grid, and bitmaps given as arrays.

Text format (the layout `nicol.face.presets` draws them in), one frame = 8 rows, each row one line with three groups
separated by spaces: the left brow (8 characters), the right brow (8) and the mouth (16):

    brow_l    brow_r    mouth
    ........  ........  ................
    ....####  ####....  ..#..........#..
    ...                                    (8 rows in all)

The `brow_l brow_r mouth` header line is optional; blank lines and lines starting with `;` (comments) are skipped.
A 0/1 grid is the same layout with `1` for on and `0` for off. Errors name the source, the line and what is wrong,
so a hand-drawn face can be fixed without counting dots.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from nicol.face.frame import BROW_SHAPE, MOUTH_SHAPE, FaceError, FaceFrame

ART_ON = "#"
ART_OFF = "."
BIT_ON = "1"
BIT_OFF = "0"
COMMENT_PREFIX = ";"
HEADER_WORDS = ("brow_l", "brow_r", "mouth")

_ROWS = MOUTH_SHAPE[0]
_GROUPS = (("left brow", BROW_SHAPE[1]), ("right brow", BROW_SHAPE[1]), ("mouth", MOUTH_SHAPE[1]))
_GROUP_GAP = "  "


@dataclass(frozen=True)
class _Alphabet:
    on: str
    off: str


ART = _Alphabet(ART_ON, ART_OFF)
BITS = _Alphabet(BIT_ON, BIT_OFF)


def frame_from_art(text: str, *, source: str = "<string>") -> FaceFrame:
    """Parse one frame drawn with `#` (on) and `.` (off); `source` names the text in error messages."""
    return _parse(text, source, ART)


def frame_from_bit_grid(text: str, *, source: str = "<string>") -> FaceFrame:
    """Parse one frame written as a 0/1 grid in the same three-group layout as the ASCII art."""
    return _parse(text, source, BITS)


def frame_from_text(text: str, *, source: str = "<string>") -> FaceFrame:
    """Parse ASCII art or a 0/1 grid, whichever the first face row is written in."""
    for _, line in _data_lines(text):
        alphabet = BITS if set(line.replace(" ", "").replace("\t", "")) <= {BIT_ON, BIT_OFF} else ART
        return _parse(text, source, alphabet)
    raise FaceError(f"{source}: no face rows found (expected {_ROWS} lines of left brow, right brow and mouth)")


def read_frame_file(path: str | os.PathLike[str]) -> FaceFrame:
    """Read a frame from a text file of ASCII art or a 0/1 grid; errors name the file and line."""
    file_path = Path(path)
    try:
        text = file_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FaceError(f"{file_path}: no such face file") from None
    except UnicodeDecodeError as error:
        raise FaceError(f"{file_path}: not a UTF-8 text file ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise FaceError(f"{file_path}: cannot read face file: {error.strerror or error}") from None
    return frame_from_text(text, source=str(file_path))


def frame_to_art(frame: FaceFrame, *, header: bool = True) -> str:
    """Draw a frame as ASCII art that `frame_from_art` reads back; the header line names the three groups."""
    return _format(frame, ART, header)


def frame_to_bit_grid(frame: FaceFrame, *, header: bool = True) -> str:
    """Write a frame as a 0/1 grid that `frame_from_bit_grid` reads back."""
    return _format(frame, BITS, header)


def frame_from_bitmaps(brow_left: npt.ArrayLike, brow_right: npt.ArrayLike, mouth: npt.ArrayLike) -> FaceFrame:
    """Build a frame from three arrays of 0/1 or booleans; values other than 0 and 1 are a mistake, not "on"."""
    return FaceFrame(
        _checked_bitmap("brow_left", brow_left),
        _checked_bitmap("brow_right", brow_right),
        _checked_bitmap("mouth", mouth),
    )


def _checked_bitmap(name: str, bits: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    array = np.asarray(bits)
    if array.dtype == np.bool_:
        return array
    if not np.issubdtype(array.dtype, np.number):
        raise FaceError(f"{name} must hold 0/1 or booleans, got dtype {array.dtype}")
    bad = np.argwhere((array != 0) & (array != 1))
    if bad.size:
        first = tuple(int(i) for i in bad[0])
        raise FaceError(f"{name} must hold only 0 and 1, got {array[first].item()!r} at index {first}")
    return array.astype(bool)


def _data_lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, line) of the face rows: blank lines, comments and the header left out."""
    rows: list[tuple[int, str]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(COMMENT_PREFIX):
            continue
        if tuple(word.lower() for word in line.split()) == HEADER_WORDS:
            continue
        rows.append((number, line))
    return rows


def _parse(text: str, source: str, alphabet: _Alphabet) -> FaceFrame:
    rows = _data_lines(text)
    if not rows:
        raise FaceError(f"{source}: no face rows found (expected {_ROWS} lines of left brow, right brow and mouth)")
    if len(rows) > _ROWS:
        number = rows[_ROWS][0]
        raise FaceError(f"{source}:{number}: row {_ROWS + 1} of a face that has only {_ROWS} rows")
    bitmaps = [np.zeros((_ROWS, width), dtype=bool) for _, width in _GROUPS]
    for row_index, (number, line) in enumerate(rows):
        groups = line.split()
        if len(groups) != len(_GROUPS):
            raise FaceError(
                f"{source}:{number}: expected 3 groups (left brow, right brow, mouth) separated by spaces, "
                f"found {len(groups)}: {line!r}"
            )
        for bitmap, group, (name, width) in zip(bitmaps, groups, _GROUPS, strict=True):
            if len(group) != width:
                raise FaceError(f"{source}:{number}: {name} has {len(group)} columns, expected {width}: {group!r}")
            for column, char in enumerate(group):
                if char == alphabet.on:
                    bitmap[row_index, column] = True
                elif char != alphabet.off:
                    raise FaceError(
                        f"{source}:{number}: {name} column {column + 1} is {char!r}; "
                        f"use {alphabet.on!r} for on and {alphabet.off!r} for off"
                    )
    if len(rows) < _ROWS:
        first, last = rows[0][0], rows[-1][0]
        raise FaceError(f"{source}:{last}: face ends after {len(rows)} rows (lines {first}-{last}), expected {_ROWS}")
    return FaceFrame(bitmaps[0], bitmaps[1], bitmaps[2])


def _format(frame: FaceFrame, alphabet: _Alphabet, header: bool) -> str:
    def group(bits: npt.NDArray[np.bool_]) -> str:
        return "".join(alphabet.on if bit else alphabet.off for bit in bits)

    lines: list[str] = []
    if header:
        lines.append(
            _GROUP_GAP.join(word.ljust(width) for word, (_, width) in zip(HEADER_WORDS, _GROUPS, strict=True)).rstrip()
        )
    for row in range(_ROWS):
        lines.append(
            _GROUP_GAP.join((group(frame.brow_left[row]), group(frame.brow_right[row]), group(frame.mouth[row])))
        )
    return "\n".join(lines) + "\n"
