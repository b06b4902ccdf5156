"""Morph one face into another the way NICO does: the curves bend, they do not blink.

Each matrix is read as a set of curves y(x): every column holds the rows of its lit LEDs. Between two frames the
lit rows of each column slide from their start rows to their end rows (rows paired in order, so a line that splits
or merges spreads or gathers smoothly), and a smile's curve therefore bends a little more at every step. A column
that only one frame lights grows out of (or shrinks into) its nearest lit neighbour, the outermost columns last to
appear and first to go, so a mouth widens or narrows from its ends. A matrix that is blank at one end is drawn from
its centre outwards. No randomness: the same frames and step count give the same morph.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from nicol.face.frame import BoolArray, FaceError, FaceFrame

IntArray = npt.NDArray[np.int64]


def morph(start: FaceFrame, end: FaceFrame, steps: int) -> list[FaceFrame]:
    """`steps` frames (both ends included, at least 2) that go from `start` to `end` in even steps."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
        raise FaceError(f"a morph needs at least 2 steps (the start and end frames), got {steps!r}")
    frames = [start]
    for index in range(1, steps - 1):
        progress = index / (steps - 1)
        frames.append(
            FaceFrame(
                morph_bitmap(start.brow_left, end.brow_left, progress),
                morph_bitmap(start.brow_right, end.brow_right, progress),
                morph_bitmap(start.mouth, end.mouth, progress),
            )
        )
    frames.append(end)
    return frames


def morph_bitmap(start: npt.ArrayLike, end: npt.ArrayLike, progress: float) -> BoolArray:
    """One matrix part of the way (`progress` 0 = start, 1 = end) from `start` to `end`."""
    start_bits = np.asarray(start, dtype=bool)
    end_bits = np.asarray(end, dtype=bool)
    if start_bits.shape != end_bits.shape or start_bits.ndim != 2:
        raise FaceError(f"cannot morph a {start_bits.shape} bitmap into a {end_bits.shape} one")
    if not 0.0 <= progress <= 1.0:
        raise FaceError(f"morph progress must be within 0..1, got {progress}")
    if progress == 0.0:
        return start_bits.copy()
    if progress == 1.0:
        return end_bits.copy()
    row_count, column_count = start_bits.shape
    start_rows = [np.flatnonzero(start_bits[:, column]) for column in range(column_count)]
    end_rows = [np.flatnonzero(end_bits[:, column]) for column in range(column_count)]
    start_lit = [column for column in range(column_count) if start_rows[column].size]
    end_lit = [column for column in range(column_count) if end_rows[column].size]
    growing = _reveal_order([c for c in end_lit if not start_rows[c].size], start_lit, end_lit)
    shrinking = _reveal_order([c for c in start_lit if not end_rows[c].size], end_lit, start_lit)
    result = np.zeros_like(start_bits)
    for column in range(column_count):
        source, target = start_rows[column], end_rows[column]
        if not source.size and not target.size:
            continue
        if not source.size:
            if progress < growing[column]:
                continue
            source = start_rows[_nearest(column, start_lit)] if start_lit else target
        elif not target.size:
            if progress >= 1.0 - shrinking[column]:
                continue
            target = end_rows[_nearest(column, end_lit)] if end_lit else source
        rows = _slide(source, target, progress)
        result[np.clip(rows, 0, row_count - 1), column] = True
    return result


def _slide(source: IntArray, target: IntArray, progress: float) -> IntArray:
    """Rows part of the way from `source` to `target`, paired in order.

    A row exactly between two LEDs rounds towards the nearer end of the morph (the target in its second half), so
    the first step already moves and the last step still has something to do.
    """
    count = max(source.size, target.size)
    source_paired = source[np.rint(np.linspace(0, source.size - 1, count)).astype(np.int64)]
    target_paired = target[np.rint(np.linspace(0, target.size - 1, count)).astype(np.int64)]
    distance = (target_paired - source_paired).astype(float)
    exact = np.abs(distance) * progress
    steps = np.floor(exact + 0.5) if progress <= 0.5 else np.ceil(exact - 0.5)
    travelled = np.sign(distance) * steps
    return np.unique(source_paired + travelled.astype(np.int64))


def _reveal_order(columns: list[int], anchors: list[int], shape_columns: list[int]) -> dict[int, float]:
    """When each column lit at one end only appears (growing) or how early it goes (shrinking), as progress 0..1.

    Columns are timed by their distance from the nearest column lit at both ends (`anchors`); with no anchor at
    all (a blank matrix), by their distance from the centre of the shape, so it is drawn from the middle out.
    """
    if not columns:
        return {}
    if anchors:
        distances = {column: float(abs(column - _nearest(column, anchors))) for column in columns}
    else:
        centre = (min(shape_columns) + max(shape_columns)) / 2.0
        distances = {column: abs(column - centre) for column in columns}
    farthest = max(distances.values())
    return {column: distance / (farthest + 1.0) for column, distance in distances.items()}


def _nearest(column: int, candidates: list[int]) -> int:
    """The candidate column closest to `column`; on a tie the one nearer the matrix's left edge (deterministic)."""
    return min(candidates, key=lambda candidate: (abs(candidate - column), candidate))
