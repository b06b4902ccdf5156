"""The two grasp rotations are rotations, both point the fingers forward, and differ in where the palm faces."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.model.grasp_rotations import GRASP_ROTATION, PAPER_GRASP_ROTATION_RIGHT

FINGERS_IN_TOOL = np.array([0.0, -1.0, 0.0])
PALM_NORMAL_IN_TOOL = np.array([1.0, 0.0, 0.0])


@pytest.mark.parametrize("rotation", [GRASP_ROTATION["right"], GRASP_ROTATION["left"], PAPER_GRASP_ROTATION_RIGHT])
def test_each_is_a_proper_rotation_with_the_fingers_forward(rotation: np.ndarray) -> None:
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation @ FINGERS_IN_TOOL, [1.0, 0.0, 0.0], atol=1e-12)


def test_the_grasp_turns_the_palm_sideways_and_the_papers_turns_it_up() -> None:
    np.testing.assert_allclose(GRASP_ROTATION["right"] @ PALM_NORMAL_IN_TOOL, [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(GRASP_ROTATION["left"] @ PALM_NORMAL_IN_TOOL, [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(PAPER_GRASP_ROTATION_RIGHT @ PALM_NORMAL_IN_TOOL, [0.0, 0.0, 1.0], atol=1e-12)
