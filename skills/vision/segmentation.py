"""Colour segmentation: which pixels show a declared colour, and the blobs they make.

A declared colour is matched by hue (a tolerance around the declared hue, saturation and brightness floors that the
renderer's shading keeps above), so lighting changes brightness without changing which pixels match. A colour
greyer than `MIN_DECLARED_SATURATION` cannot be told from the table by its hue and is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.skills.vision.detector import VisionError

HUE_TOLERANCE_DEG = 14.0  # a seen hue within this of the declared one matches (shading keeps hue)
MIN_SATURATION_SHARE = 0.55  # a seen saturation at least this share of the declared one matches
MIN_VALUE = 0.12  # darker pixels (shadow) match nothing
MIN_DECLARED_SATURATION = 0.35  # a declared colour greyer than this cannot be told from the table by hue


def rgb_tuple(colour: Sequence[float]) -> tuple[float, float, float]:
    """A colour as a tuple of floats (a key the masks' bounds are kept under)."""
    r, g, b = (float(c) for c in colour)
    return r, g, b


def same_colour(a: Sequence[float], b: Sequence[float]) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) < 1e-6


def colour_mask(hsv_full: UInt8Array, colour_rgb: Sequence[float]) -> UInt8Array:
    """Pixels (0 / 255) whose hue is within the tolerance of the declared colour's and that are saturated enough."""
    mask: UInt8Array | None = None
    for low, high in _hsv_bounds(rgb_tuple(colour_rgb)):
        part = np.asarray(cv2.inRange(hsv_full, low, high), dtype=np.uint8)
        mask = part if mask is None else np.asarray(cv2.bitwise_or(mask, part), dtype=np.uint8)
    assert mask is not None  # one range at least
    return mask


@lru_cache(maxsize=256)
def _hsv_bounds(colour_rgb: tuple[float, float, float]) -> tuple[tuple[UInt8Array, UInt8Array], ...]:
    """The (low, high) HSV bounds of the pixels that match a declared colour: two where its hue range wraps (red).
    Kept per colour, as every frame of every look asks again."""
    declared = cv2.cvtColor(np.array([[colour_rgb]], dtype=np.float32), cv2.COLOR_RGB2HSV)[0, 0]
    hue_deg, saturation = float(declared[0]), float(declared[1])
    if saturation < MIN_DECLARED_SATURATION:
        raise VisionError(
            f"colour {list(colour_rgb)} is too grey (saturation {saturation:.2f}, at least "
            f"{MIN_DECLARED_SATURATION} needed) to be told from the table by its hue"
        )
    centre = round(hue_deg * 256.0 / 360.0) % 256
    tolerance = round(HUE_TOLERANCE_DEG * 256.0 / 360.0)
    low_s, low_v = int(255 * MIN_SATURATION_SHARE * saturation), int(255 * MIN_VALUE)
    low, high = centre - tolerance, centre + tolerance
    ranges = [(max(0, low), min(255, high))]
    if low < 0:
        ranges.append((256 + low, 255))  # the hue circle wraps (red)
    if high > 255:
        ranges.append((0, high - 256))
    return tuple(
        (np.array([h_low, low_s, low_v], np.uint8), np.array([h_high, 255, 255], np.uint8)) for h_low, h_high in ranges
    )


@lru_cache(maxsize=256)
def segmentable(colour_rgb: tuple[float, float, float]) -> bool:
    """Whether a declared colour is saturated enough to be masked (a grey one cannot be told from the table)."""
    saturation = float(cv2.cvtColor(np.array([[colour_rgb]], dtype=np.float32), cv2.COLOR_RGB2HSV)[0, 0, 1])
    return saturation >= MIN_DECLARED_SATURATION


@dataclass(frozen=True)
class Placed:
    """A per-pixel array of a part of the frame, with where its corner lies in the frame [px]."""

    array: npt.NDArray[Any]
    left: int
    top: int

    def cut(self, box: tuple[int, int, int, int]) -> npt.NDArray[Any]:
        """The box (left, top, right, bottom; frame pixels), zero where it leaves the array (nothing seen there)."""
        left, top, right, bottom = box
        height, width = self.array.shape[:2]
        inside_left, inside_top = max(left, self.left), max(top, self.top)
        inside_right, inside_bottom = min(right, self.left + width), min(bottom, self.top + height)
        if (inside_left, inside_top, inside_right, inside_bottom) == box:
            return self.array[top - self.top : bottom - self.top, left - self.left : right - self.left]
        out = np.zeros((bottom - top, right - left, *self.array.shape[2:]), dtype=self.array.dtype)
        if inside_right > inside_left and inside_bottom > inside_top:
            out[inside_top - top : inside_bottom - top, inside_left - left : inside_right - left] = self.array[
                inside_top - self.top : inside_bottom - self.top, inside_left - self.left : inside_right - self.left
            ]
        return out


def blobs(mask: Placed) -> tuple[int, Placed, npt.NDArray[np.int32]]:
    """Connected blobs (8-connected) of a mask: their count (the background counted), labels and stats (frame
    pixels). Labelled only inside the bounding box of the set pixels, as OpenCV's statistics take time in proportion
    to the image, and the colours of one object are a small part of a frame."""
    left, top, box_width, box_height = cv2.boundingRect(mask.array)
    if box_width == 0 or box_height == 0:
        return 1, Placed(np.zeros((0, 0), dtype=np.int32), mask.left, mask.top), np.zeros((1, 5), dtype=np.int32)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask.array[top : top + box_height, left : left + box_width]), connectivity=8
    )
    stats = np.asarray(stats, dtype=np.int32).copy()
    stats[:, 0] += mask.left + left
    stats[:, 1] += mask.top + top
    return int(count), Placed(np.asarray(labels, dtype=np.int32), mask.left + left, mask.top + top), stats


class WindowColours:
    """The masks (flattened) of declared colours over a blob's window, each made once: the ring, the occluders and
    every rival ask for them. Other colours are masked only around a blob: most frames need none."""

    def __init__(self, hsv: UInt8Array) -> None:
        self._hsv = hsv
        self._masks: dict[tuple[float, float, float], npt.NDArray[np.bool_]] = {}

    def mask(self, colour: tuple[float, float, float]) -> npt.NDArray[np.bool_]:
        if colour not in self._masks:
            self._masks[colour] = colour_mask(self._hsv, colour).reshape(-1) > 0
        return self._masks[colour]

    def visible(self, hiding: Sequence[tuple[float, float, float]]) -> FloatArray | None:
        """Per pixel 0 where one of the `hiding` colours shows (an object in front), else 1; None where none does."""
        hidden = np.zeros(self._hsv.shape[0] * self._hsv.shape[1], dtype=bool)
        for colour in hiding:
            hidden |= self.mask(colour)
        return (~hidden).astype(np.float64) if hidden.any() else None
