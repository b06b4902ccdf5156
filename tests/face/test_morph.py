"""Morphing: the face's curves bend step by step from one expression to the next."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from nicol.face import FaceError, FaceFrame
from nicol.face.morph import morph, morph_bitmap
from nicol.face.presets import PRESET_NAMES, preset


def changed_leds(a: FaceFrame, b: FaceFrame) -> int:
    return int((a.brow_left != b.brow_left).sum() + (a.brow_right != b.brow_right).sum() + (a.mouth != b.mouth).sum())


def lit_rows(bitmap: np.ndarray, column: int) -> list[int]:
    return [int(row) for row in np.flatnonzero(bitmap[:, column])]


@pytest.mark.parametrize("steps", [2, 3, 5, 9])
def test_starts_and_ends_on_the_two_faces(steps: int) -> None:
    frames = morph(preset("neutral"), preset("happiness"), steps)
    assert len(frames) == steps
    assert frames[0] == preset("neutral")
    assert frames[-1] == preset("happiness")


@pytest.mark.parametrize("steps", [0, 1, -3])
def test_too_few_steps_is_an_error(steps: int) -> None:
    with pytest.raises(FaceError, match="at least 2 steps"):
        morph(preset("neutral"), preset("happiness"), steps)


def test_no_hard_cut_every_step_changes_less_than_the_whole_jump() -> None:
    start, end = preset("neutral"), preset("happiness")
    frames = morph(start, end, 5)
    whole_jump = changed_leds(start, end)
    assert frames[1] != start
    assert frames[-2] != end
    for before, after in itertools.pairwise(frames):
        assert changed_leds(before, after) < whole_jump


def test_the_smile_bends_gradually() -> None:
    frames = morph(preset("neutral"), preset("happiness"), 5)
    # The mouth's left corner (column 2) rises from row 5 to row 3, its middle (column 7) sinks from row 5 to 6.
    corner = [lit_rows(frame.mouth, 2) for frame in frames]
    middle = [lit_rows(frame.mouth, 7) for frame in frames]
    assert all(len(rows) == 1 for rows in corner + middle), "a curve stays one LED thick"
    corner_rows = [rows[0] for rows in corner]
    middle_rows = [rows[0] for rows in middle]
    assert corner_rows[0] == 5 and corner_rows[-1] == 3
    assert corner_rows == sorted(corner_rows, reverse=True)
    assert 4 in corner_rows, "the corner passes through the row between"
    assert middle_rows == sorted(middle_rows)


def test_morph_is_deterministic() -> None:
    first = morph(preset("anger"), preset("fear"), 7)
    second = morph(preset("anger"), preset("fear"), 7)
    assert first == second


def test_a_blank_face_is_drawn_from_the_centre_out() -> None:
    frames = morph(FaceFrame.blank(), preset("neutral"), 6)
    mouth_widths = [int(frame.mouth.any(axis=0).sum()) for frame in frames]
    assert mouth_widths == sorted(mouth_widths)
    assert 0 < mouth_widths[1] < mouth_widths[-1]
    middle_lit = np.asarray(frames[1].mouth.any(axis=0))
    assert middle_lit[7] and middle_lit[8] and not middle_lit[2]


def test_a_face_fades_out_from_its_ends() -> None:
    frames = morph(preset("neutral"), FaceFrame.blank(), 6)
    mouth_widths = [int(frame.mouth.any(axis=0).sum()) for frame in frames]
    assert mouth_widths == sorted(mouth_widths, reverse=True)
    assert 0 < mouth_widths[-2] < mouth_widths[0]


def test_new_columns_grow_out_of_their_neighbours() -> None:
    # fear's mouth is wider than sadness's: columns 1 and 14 appear part-way, not at the first step.
    frames = morph(preset("sadness"), preset("fear"), 5)
    appeared_at = [index for index, frame in enumerate(frames) if frame.mouth[:, 1].any()]
    assert appeared_at[0] > 1
    assert appeared_at == list(range(appeared_at[0], len(frames)))


@pytest.mark.parametrize("start", PRESET_NAMES)
@pytest.mark.parametrize("end", PRESET_NAMES)
def test_every_preset_pair_morphs(start: str, end: str) -> None:
    frames = morph(preset(start), preset(end), 4)
    assert frames[0] == preset(start) and frames[-1] == preset(end)


def test_progress_outside_0_1_is_refused() -> None:
    with pytest.raises(FaceError, match=r"within 0\.\.1"):
        morph_bitmap(np.zeros((8, 8)), np.zeros((8, 8)), 1.5)


bitmaps = arrays(np.bool_, (8, 16))


@settings(max_examples=120, deadline=None)
@given(bitmaps, bitmaps, st.floats(min_value=0.0, max_value=1.0))
def test_leds_move_only_between_their_start_and_end_rows(start: np.ndarray, end: np.ndarray, progress: float) -> None:
    middle = morph_bitmap(start, end, progress)
    for column in range(start.shape[1]):
        if not (start[:, column].any() and end[:, column].any()):
            continue
        rows = np.flatnonzero(start[:, column] | end[:, column])
        lit = np.flatnonzero(middle[:, column])
        assert lit.size > 0
        assert rows.min() <= lit.min() and lit.max() <= rows.max()
        assert lit.size <= max(start[:, column].sum(), end[:, column].sum())
