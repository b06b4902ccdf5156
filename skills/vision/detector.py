"""The paper's colour detector: the grasp object's red top and blue bottom as x, y and radius each (6 numbers).

OpenCV thresholds the frame in HSV and labels its connected blobs. The top is the largest saturated red blob; the
bottom is the largest saturated blue blob next to it (the person's shirt across the table is blue too, so a blue
blob far from the top is not the object's). Centres are the blobs' pixel means and radii come from their areas,
both sub-pixel, so the MLP behind the detector can place the object more finely than one pixel of the full frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from nicol.config.errors import NicolError
from nicol.hardware.arrays import FloatArray, UInt8Array

FEATURE_NAMES = ("top_x", "top_y", "top_radius", "bottom_x", "bottom_y", "bottom_radius")


class VisionError(NicolError):
    """A picture or model that cannot be used (wrong shape, missing weights, an unreadable file)."""


@dataclass(frozen=True)
class ColourThresholds:
    """HSV bounds in OpenCV's scale (hue 0..180, saturation and value 0..255)."""

    red_hue_low: int = 10  # red wraps around hue 0: hue <= this or >= red_hue_high
    red_hue_high: int = 165
    blue_hue_range: tuple[int, int] = (100, 130)
    min_saturation: int = 150
    min_value: int = 40
    min_area_px: float = 3.0  # a blob smaller than this (in the full frame) is noise, not the object
    max_pair_distance_radii: float = 4.0  # the bottom must lie within this many top radii (+ 4 px) of the top
    max_radius_ratio: float = 3.0  # and be at most this many times the top's radius (+ 2 px): not the shirt


@dataclass(frozen=True)
class Detection:
    """The object's top and bottom in full-frame pixels, plus the frame size the numbers refer to."""

    top_xy_px: tuple[float, float]
    top_radius_px: float
    bottom_xy_px: tuple[float, float]
    bottom_radius_px: float
    frame_size_px: tuple[int, int]  # width, height

    def features(self) -> FloatArray:
        """The 6 numbers, in pixels, in `FEATURE_NAMES` order."""
        return np.array(
            [*self.top_xy_px, self.top_radius_px, *self.bottom_xy_px, self.bottom_radius_px], dtype=np.float64
        )

    def normalised_features(self) -> FloatArray:
        """The 6 numbers divided by the frame width / height, so a model does not depend on the resolution."""
        return normalise_features(self.features(), self.frame_size_px)


def normalise_features(features_px: npt.ArrayLike, frame_size_px: tuple[int, int]) -> FloatArray:
    """x and radii by the width, y by the height; works on one row of 6 or an (N, 6) array."""
    width, height = frame_size_px
    scale = np.array([width, height, width, width, height, width], dtype=np.float64)
    return np.asarray(features_px, dtype=np.float64) / scale


def _blobs(mask: UInt8Array, min_area_px: float) -> list[tuple[float, float, float, float]]:
    """(area, cx, cy, radius) of each connected blob of at least `min_area_px`, largest first.

    The centres are the blobs' pixel means (their first image moments), so they are sub-pixel.
    """
    count, _labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    found = []
    for label in range(1, count):
        area = float(stats[label, cv2.CC_STAT_AREA])
        if area >= min_area_px:
            cx, cy = centroids[label]
            found.append((area, float(cx), float(cy), float(np.sqrt(area / np.pi))))
    found.sort(key=lambda blob: -blob[0])
    return found


class ColourDetector:
    """Finds the two-coloured grasp object in an RGB frame; `detect` answers None when it is not there."""

    def __init__(self, thresholds: ColourThresholds | None = None) -> None:
        self.thresholds = thresholds or ColourThresholds()

    def masks(self, frame_rgb: UInt8Array) -> tuple[UInt8Array, UInt8Array]:
        """The red and blue masks (0 / 255) the detector looks for blobs in."""
        check_frame(frame_rgb)
        t = self.thresholds
        hsv = cv2.cvtColor(frame_rgb, cv2.COLOR_RGB2HSV)
        low_sv = (t.min_saturation, t.min_value)
        red_low = cv2.inRange(hsv, np.array([0, *low_sv]), np.array([t.red_hue_low, 255, 255]))
        red_high = cv2.inRange(hsv, np.array([t.red_hue_high, *low_sv]), np.array([180, 255, 255]))
        blue = cv2.inRange(hsv, np.array([t.blue_hue_range[0], *low_sv]), np.array([t.blue_hue_range[1], 255, 255]))
        red = np.asarray(cv2.bitwise_or(red_low, red_high), dtype=np.uint8)
        return red, np.asarray(blue, dtype=np.uint8)

    def detect(self, frame_rgb: UInt8Array) -> Detection | None:
        """The object with the largest red top, or None."""
        found = self.detect_all(frame_rgb)
        return found[0] if found else None

    def detect_all(self, frame_rgb: UInt8Array) -> list[Detection]:
        """Every red top with a blue bottom below it, largest top first; each blue blob is one object's bottom.

        More than one means more than one object looks like the grasp object: the caller must not pick one.
        """
        t = self.thresholds
        red, blue = self.masks(frame_rgb)
        bottoms = _blobs(blue, t.min_area_px)
        height, width = frame_rgb.shape[:2]
        found: list[Detection] = []
        for _, top_x, top_y, top_r in _blobs(red, t.min_area_px):
            reach_px = t.max_pair_distance_radii * top_r + 4.0
            for index, (_, bottom_x, bottom_y, bottom_r) in enumerate(bottoms):
                near = np.hypot(bottom_x - top_x, bottom_y - top_y) <= reach_px
                if near and bottom_r <= t.max_radius_ratio * top_r + 2.0:
                    found.append(
                        Detection((top_x, top_y), top_r, (bottom_x, bottom_y), bottom_r, (int(width), int(height)))
                    )
                    del bottoms[index]
                    break
        return found


def downsample(frame_rgb: UInt8Array, size_px: tuple[int, int] = (96, 64)) -> UInt8Array:
    """A full frame to the CNN's 96 x 64 (area averaging keeps sub-pixel detail a nearest pick would lose)."""
    small = cv2.resize(frame_rgb, size_px, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(small, dtype=np.uint8)


def check_frame(frame_rgb: npt.NDArray[np.generic]) -> None:
    """An RGB frame is (height, width, 3) uint8; anything else is a clear error, not a wrong answer."""
    if frame_rgb.ndim != 3 or frame_rgb.shape[2] != 3 or frame_rgb.dtype != np.uint8:
        raise VisionError(
            f"expected an RGB uint8 frame of shape (height, width, 3), got {frame_rgb.dtype} {frame_rgb.shape}"
        )
