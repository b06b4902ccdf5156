"""The benches' one palette: every colour can be located by description, and no colour's pixels match another's."""

from __future__ import annotations

import colorsys
import itertools

import cv2
import numpy as np

from nicol.lab.palette import PALETTE_RGB
from nicol.skills.vision.segmentation import colour_mask, segmentable


def test_every_colour_is_saturated_and_its_hue_far_from_the_others() -> None:
    assert all(segmentable(rgb) for rgb in PALETTE_RGB.values())
    hues_deg = {name: 360.0 * colorsys.rgb_to_hsv(*rgb)[0] for name, rgb in PALETTE_RGB.items()}
    for (a, hue_a), (b, hue_b) in itertools.combinations(hues_deg.items(), 2):
        gap_deg = abs(hue_a - hue_b) % 360.0
        assert min(gap_deg, 360.0 - gap_deg) >= 25.0, (a, b)


def test_a_colours_pixels_lit_or_shaded_match_its_mask_only() -> None:
    names = list(PALETTE_RGB)
    for brightness in (1.0, 0.6, 0.35):
        row = np.array([[np.array(PALETTE_RGB[name]) * brightness * 255 for name in names]], dtype=np.uint8)
        hsv = cv2.cvtColor(row, cv2.COLOR_RGB2HSV_FULL)
        for index, name in enumerate(names):
            matched = colour_mask(hsv, PALETTE_RGB[name])[0] > 0
            assert matched.tolist() == [other == index for other in range(len(names))], (name, brightness)
