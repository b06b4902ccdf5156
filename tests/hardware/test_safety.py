"""Targets by name: a DoF left out stays where it is, an unknown name is refused naming the part."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.errors import CommandError
from nicol.hardware.model.parts import HAND_DOF_NAMES
from nicol.hardware.safety import close_targets, target_vector

CURRENT_RAD = np.array([-1.0, -2.0, -3.0, 0.5, 1.5])


def test_named_targets_change_only_the_named_dof() -> None:
    vector = target_vector("right hand", HAND_DOF_NAMES, {"index": 2.0, "thumb_abduction": 0.0}, CURRENT_RAD)
    np.testing.assert_array_equal(vector, [0.0, -2.0, 2.0, 0.5, 1.5])
    assert CURRENT_RAD[2] == -3.0  # the current values are not written through


def test_targets_by_order_pass_through() -> None:
    np.testing.assert_array_equal(
        target_vector("left hand", HAND_DOF_NAMES, [1, 2, 3, 4, 5], CURRENT_RAD), [1, 2, 3, 4, 5]
    )


def test_an_unknown_name_is_refused_with_the_known_ones() -> None:
    with pytest.raises(CommandError, match="left hand has no DoF pinky; it has thumb_abduction, thumb_flexion"):
        target_vector("left hand", HAND_DOF_NAMES, {"pinky": 0.0}, CURRENT_RAD)


def test_closing_moves_the_thumb_abduction_only_its_share() -> None:
    goal = close_targets("right hand", 0.5, 0.6, -np.pi, np.pi)
    np.testing.assert_allclose(goal, [-np.pi + 0.3 * 2 * np.pi, 0.0, 0.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(CommandError, match=r"right hand: close amount must be within 0\.\.1, got 1\.5"):
        close_targets("right hand", 1.5, 0.6, -np.pi, np.pi)
