"""One face frame: what the three LED matrices show at one instant."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

BROW_SHAPE = (8, 8)
MOUTH_SHAPE = (8, 16)

BoolArray = npt.NDArray[np.bool_]


class FaceError(ValueError):
    """A face frame, preset or encoded string that cannot be used; the message says which part is wrong."""


def _as_bitmap(name: str, bits: npt.ArrayLike, shape: tuple[int, int]) -> BoolArray:
    array = np.asarray(bits)
    if array.shape != shape:
        raise FaceError(f"{name} must be {shape[0]} rows x {shape[1]} columns, got shape {array.shape}")
    bitmap = array.astype(bool)
    bitmap.setflags(write=False)
    return bitmap


@dataclass(frozen=True, eq=False)
class FaceFrame:
    """Left brow 8x8, right brow 8x8 and mouth 8 rows x 16 columns, True = LED on; immutable so it can be shared."""

    brow_left: BoolArray
    brow_right: BoolArray
    mouth: BoolArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "brow_left", _as_bitmap("brow_left", self.brow_left, BROW_SHAPE))
        object.__setattr__(self, "brow_right", _as_bitmap("brow_right", self.brow_right, BROW_SHAPE))
        object.__setattr__(self, "mouth", _as_bitmap("mouth", self.mouth, MOUTH_SHAPE))

    @classmethod
    def blank(cls) -> FaceFrame:
        """All LEDs off (the board's `clear`)."""
        return cls(np.zeros(BROW_SHAPE, bool), np.zeros(BROW_SHAPE, bool), np.zeros(MOUTH_SHAPE, bool))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FaceFrame):
            return NotImplemented
        return bool(
            np.array_equal(self.brow_left, other.brow_left)
            and np.array_equal(self.brow_right, other.brow_right)
            and np.array_equal(self.mouth, other.mouth)
        )

    def __hash__(self) -> int:
        return hash((self.brow_left.tobytes(), self.brow_right.tobytes(), self.mouth.tobytes()))

    @property
    def lit_count(self) -> int:
        """How many LEDs are on, across all three matrices."""
        return int(self.brow_left.sum() + self.brow_right.sum() + self.mouth.sum())
