"""Grasp frames turned about the vertical: which headings a cylinder and a box offer, and the frame each gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.interfaces import ObjectState
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.skills.grasp_poses import GraspObject, approach_headings, grasp_rotation

CUP = GraspObject("cup", (0.5, -0.2, 0.8), 0.14, 0.03)


def test_a_cylinder_is_tried_along_y_first_then_turned_toward_the_front() -> None:
    right = [math.degrees(heading) for heading in approach_headings("right", CUP)]
    left = [math.degrees(heading) for heading in approach_headings("left", CUP)]
    assert right[0] == pytest.approx(90.0) and left[0] == pytest.approx(-90.0)
    assert right[1] == pytest.approx(60.0) and left[1] == pytest.approx(-60.0)  # toward +x: from the body's side
    assert 0.0 in [round(value, 6) for value in right] and 0.0 in [round(value, 6) for value in left]
    assert len(set(np.round(right, 6))) == len(right)


def test_the_grasp_frame_turns_about_the_vertical_keeping_the_fingers_across_and_the_thumb_up() -> None:
    for side in ("right", "left"):
        for heading in approach_headings(side, CUP):
            rotation = grasp_rotation(side, heading)
            np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
            np.testing.assert_allclose(rotation[:, 0], [math.cos(heading), math.sin(heading), 0.0], atol=1e-12)
            np.testing.assert_allclose(rotation[:, 2], GRASP_ROTATION[side][:, 2], atol=1e-12)  # thumb side kept
            assert abs(rotation[2, 1]) < 1e-12  # the fingers stay level
    np.testing.assert_allclose(grasp_rotation("right", math.pi / 2), GRASP_ROTATION["right"], atol=1e-12)


def test_a_box_is_approached_square_to_its_faces_following_its_yaw() -> None:
    box = GraspObject("box", (0.5, -0.2, 0.8), 0.12, 0.025, "box", (0.05, 0.06), math.radians(20.0))
    headings = [math.degrees(heading) for heading in approach_headings("right", box)]
    assert headings[0] == pytest.approx(110.0)  # the face nearest the natural +y approach
    assert all(round((value - 20.0) % 90.0, 6) in (0.0, 90.0) for value in headings)
    assert 20.0 in [round(value, 6) for value in headings]  # from the front, square to the x face
    assert box.depth_m(math.radians(110.0)) == pytest.approx(0.03)  # across the y edges
    assert box.depth_m(math.radians(20.0)) == pytest.approx(0.025)


def test_an_object_state_gives_the_grasp_object() -> None:
    state = ObjectState("box", (0.5, 0.1, 0.86), True, True, shape="box", size_m=(0.05, 0.07, 0.12), yaw_rad=0.3)
    item = GraspObject.from_state(state)
    assert item.shape == "box" and item.footprint_m == (0.05, 0.07) and item.yaw_rad == 0.3
    assert item.base_m == pytest.approx((0.5, 0.1, 0.80)) and item.height_m == 0.12
    seen = ObjectState("cup", (0.5, 0.1, 0.87), True, True, shape="cylinder", size_m=(0.06, 0.06, 0.14))
    cylinder = GraspObject.from_state(seen)
    assert cylinder.shape == "cylinder" and cylinder.half_width_m == pytest.approx(0.03)
