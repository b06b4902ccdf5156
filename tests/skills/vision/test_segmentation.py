"""Colour segmentation: a grey colour refused, and the cut of a window's arrays."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.skills.vision.detector import VisionError
from nicol.skills.vision.segmentation import Placed, colour_mask


def test_a_windows_cut_is_zero_where_it_leaves_the_array() -> None:
    placed = Placed(np.arange(1, 13, dtype=np.int32).reshape(3, 4), left=10, top=20)
    inside = placed.cut((11, 21, 13, 23))
    assert inside.tolist() == [[6, 7], [10, 11]]
    across = placed.cut((8, 19, 12, 22))
    assert across.tolist() == [[0, 0, 0, 0], [0, 0, 1, 2], [0, 0, 5, 6]]
    assert placed.cut((0, 0, 5, 5)).tolist() == [[0] * 5] * 5


def test_a_grey_colour_is_refused_every_time_it_is_asked_for() -> None:
    hsv = np.zeros((4, 4, 3), dtype=np.uint8)
    for _ in range(2):
        with pytest.raises(VisionError, match="too grey"):
            colour_mask(hsv, (0.5, 0.5, 0.52))
