"""Hand-drawn faces: ASCII art and 0/1 grids in, ASCII art out, with errors that point at the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nicol.face import FaceError, FaceFrame, ascii_art
from nicol.face.presets import PRESET_NAMES, preset

WINK = """\
; a custom face: left brow raised, right brow flat, a small smile
brow_l    brow_r    mouth

##......  ........  ................
..##....  ........  ................
....##..  ........  ................
......##  ########  ................
........  ........  ....#......#....
........  ........  .....######.....
........  ........  ................
........  ........  ................
"""


def test_custom_art_parses_to_the_drawn_leds() -> None:
    frame = ascii_art.frame_from_art(WINK)
    assert frame.brow_left[0, 0] and frame.brow_left[0, 1] and frame.brow_left[3, 7]
    assert frame.brow_right[3].all() and frame.brow_right.sum() == 8
    assert frame.mouth[4, 4] and frame.mouth[5, 5:11].all() and frame.mouth.sum() == 8


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_art_round_trip(name: str) -> None:
    frame = preset(name)
    assert ascii_art.frame_from_art(ascii_art.frame_to_art(frame)) == frame
    assert ascii_art.frame_from_art(ascii_art.frame_to_art(frame, header=False)) == frame


def test_art_output_has_a_header_and_eight_rows() -> None:
    lines = ascii_art.frame_to_art(preset("neutral")).splitlines()
    assert lines[0].split() == ["brow_l", "brow_r", "mouth"]
    assert len(lines) == 9
    assert lines[5] == "########  ########  ................"


def test_bit_grid_round_trip_and_format() -> None:
    frame = preset("surprise")
    grid = ascii_art.frame_to_bit_grid(frame)
    assert set(grid.replace("\n", "").replace(" ", "").replace("brow_lbrow_rmouth", "")) == {"0", "1"}
    assert ascii_art.frame_from_bit_grid(grid) == frame
    assert ascii_art.frame_from_text(grid) == frame
    assert ascii_art.frame_from_text(ascii_art.frame_to_art(frame)) == frame


def test_frame_from_bitmaps_takes_arrays_of_zeros_and_ones() -> None:
    happy = preset("happiness")
    frame = ascii_art.frame_from_bitmaps(
        happy.brow_left.astype(int), happy.brow_right.astype(np.uint8), happy.mouth.tolist()
    )
    assert frame == happy


def test_frame_from_bitmaps_refuses_other_values_and_shapes() -> None:
    mouth = np.zeros((8, 16), dtype=int)
    mouth[2, 3] = 2
    with pytest.raises(FaceError, match=r"mouth must hold only 0 and 1, got 2 at index \(2, 3\)"):
        ascii_art.frame_from_bitmaps(np.zeros((8, 8)), np.zeros((8, 8)), mouth)
    with pytest.raises(FaceError, match="brow_right must be 8 rows x 8 columns"):
        ascii_art.frame_from_bitmaps(np.zeros((8, 8)), np.zeros((7, 8)), np.zeros((8, 16)))


def broken(line_number: int, replacement: str) -> str:
    lines = ascii_art.frame_to_art(FaceFrame.blank(), header=False).splitlines()
    lines[line_number - 1] = replacement
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (broken(3, "........  .......  ................"), "art.txt:3: right brow has 7 columns, expected 8"),
        (broken(5, "........  ........  ...............x."), "art.txt:5: mouth has 17 columns, expected 16"),
        (broken(2, "........  ........  ....o..........."), "art.txt:2: mouth column 5 is 'o'; use '#' for on"),
        (
            broken(7, "................  ................"),
            "art.txt:7: expected 3 groups (left brow, right brow, mouth)",
        ),
        (broken(8, "x.......  ........  ................"), "art.txt:8: left brow column 1 is 'x'"),
        ("........  ........  ................\n" * 7, "art.txt:7: face ends after 7 rows (lines 1-7), expected 8"),
        ("........  ........  ................\n" * 9, "art.txt:9: row 9 of a face that has only 8 rows"),
        ("; only a comment\n\n", "art.txt: no face rows found"),
    ],
)
def test_errors_name_the_source_line_and_problem(text: str, message: str) -> None:
    with pytest.raises(FaceError) as caught:
        ascii_art.frame_from_art(text, source="art.txt")
    assert str(caught.value).startswith(message)


def test_line_numbers_count_comments_and_blank_lines() -> None:
    text = WINK.replace("......##  ########", "......##  #######.#")
    with pytest.raises(FaceError, match=r"^<string>:7: right brow has 9 columns"):
        ascii_art.frame_from_art(text)


def test_bit_grid_refuses_art_characters() -> None:
    grid = ascii_art.frame_to_bit_grid(FaceFrame.blank(), header=False).replace("0", "#", 1)
    with pytest.raises(FaceError, match=r"<string>:1: left brow column 1 is '#'; use '1' for on and '0' for off"):
        ascii_art.frame_from_bit_grid(grid)


def test_read_frame_file(tmp_path: Path) -> None:
    path = tmp_path / "wink.txt"
    path.write_text(WINK, encoding="utf-8")
    assert ascii_art.read_frame_file(path) == ascii_art.frame_from_art(WINK)


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "missing.txt"
    with pytest.raises(FaceError, match=r"missing\.txt: no such face file"):
        ascii_art.read_frame_file(missing)
    bad = tmp_path / "bad.txt"
    bad.write_text(broken(4, "........  ........  ..."), encoding="utf-8")
    with pytest.raises(FaceError, match=r"bad\.txt:4: mouth has 3 columns, expected 16"):
        ascii_art.read_frame_file(bad)
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(FaceError, match=r"binary\.txt: not a UTF-8 text file"):
        ascii_art.read_frame_file(binary)
