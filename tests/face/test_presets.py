"""The seven expressions and `clear`, as NICO's face shows them."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.face import FaceError, FaceFrame
from nicol.face.ascii_art import frame_to_art
from nicol.face.presets import EXPRESSION_NAMES, PRESET_NAMES, PRESETS, preset

HAPPINESS_ART = """\
........  ........  ................
........  ........  ................
........  ........  ................
....####  ####....  ..#..........#..
####....  ....####  ...#........#...
........  ........  ....#......#....
........  ........  .....######.....
........  ........  ................
"""

ANGER_ART = """\
........  ........  ................
........  ........  ................
#.......  .......#  ...##########...
.##.....  .....##.  ..#..........#..
...#....  ....#...  ..#..........#..
....#...  ...#....  ..#..........#..
.....##.  .##.....  ..#..........#..
.......#  #.......  ...##########...
"""

# LEDs on per expression, counted on NICO's face: (left brow, right brow, mouth).
LIT_COUNTS = {
    "neutral": (8, 8, 12),
    "happiness": (8, 8, 12),
    "sadness": (8, 8, 12),
    "surprise": (8, 8, 24),
    "anger": (8, 8, 28),
    "fear": (8, 8, 36),
    "disgust": (4, 4, 22),
}


def test_names() -> None:
    assert EXPRESSION_NAMES == ("neutral", "happiness", "sadness", "surprise", "anger", "fear", "disgust")
    assert (*EXPRESSION_NAMES, "clear") == PRESET_NAMES
    assert tuple(PRESETS) == PRESET_NAMES


def test_happiness_and_anger_are_drawn_as_nico_shows_them() -> None:
    assert frame_to_art(preset("happiness"), header=False) == HAPPINESS_ART
    assert frame_to_art(preset("anger"), header=False) == ANGER_ART


@pytest.mark.parametrize("name", EXPRESSION_NAMES)
def test_lit_leds_per_matrix(name: str) -> None:
    frame = preset(name)
    counts = (int(frame.brow_left.sum()), int(frame.brow_right.sum()), int(frame.mouth.sum()))
    assert counts == LIT_COUNTS[name]


@pytest.mark.parametrize("name", EXPRESSION_NAMES)
def test_brows_mirror_each_other(name: str) -> None:
    frame = preset(name)
    assert np.array_equal(frame.brow_right, frame.brow_left[:, ::-1])


def test_expressions_are_all_different() -> None:
    assert len({preset(name) for name in PRESET_NAMES}) == len(PRESET_NAMES)


def test_clear_is_blank() -> None:
    assert preset("clear") == FaceFrame.blank()


def test_names_are_case_insensitive() -> None:
    assert preset(" Happiness ") == preset("happiness")


def test_unknown_name_lists_the_valid_ones() -> None:
    with pytest.raises(FaceError, match=r"unknown face preset 'joy'; valid names: neutral, happiness, .*clear"):
        preset("joy")


def test_preset_frames_cannot_be_changed() -> None:
    with pytest.raises(ValueError, match="read-only"):
        preset("neutral").mouth[0, 0] = True
