"""Grasp frames turned about the vertical: which headings a cylinder and a box offer, and the frame each gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.interfaces import ObjectState
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import side_prefix
from nicol.hardware.world import ObjectConfig
from nicol.skills.grasp_poses import (
    MAX_ACROSS_M,
    SIDE_GRASP_MIN_HEIGHT_M,
    GraspObject,
    approach_headings,
    grasp_rotation,
    graspable_problem,
)
from nicol.skills.paths import HAND_CHECK_FRAMES, MotionConfig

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
    square = [value for value in headings if round((value - 20.0) % 90.0, 6) in (0.0, 90.0)]
    assert headings[: len(square)] == square and len(square) == 2  # the faces within 95 deg of it come first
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


def test_a_box_is_also_taken_across_an_edge_where_it_is_narrow_enough() -> None:
    """After the faces: 30 deg off each, nearest the natural approach first, none wider across than a grasp closes."""
    narrow = GraspObject("box", (0.5, -0.2, 0.8), 0.12, 0.025, "box", (0.05, 0.06), 0.0)
    headings = [round(math.degrees(heading), 6) for heading in approach_headings("right", narrow)]
    assert headings[:3] == [90.0, 0.0, -180.0]
    assert headings[3:] == [60.0, 120.0, 30.0, 150.0]  # turned 30 deg then 60 deg from the natural approach
    assert all(narrow.across_m(math.radians(value)) <= MAX_ACROSS_M for value in headings)
    assert narrow.across_m(math.radians(60.0)) == pytest.approx(0.05 * math.cos(math.radians(30)) + 0.03)
    wide = GraspObject("box", (0.5, -0.2, 0.8), 0.12, 0.04, "box", (0.08, 0.08), 0.0)
    assert len(approach_headings("right", wide)) == 3  # 109 mm across an edge: the faces only
    left = [round(math.degrees(heading), 6) for heading in approach_headings("left", narrow)]
    assert left == [-90.0, 0.0, -180.0, -60.0, -120.0, -30.0, -150.0]


def _cylinder(height_m: float, radius_m: float) -> ObjectConfig:
    return ObjectConfig(name="mug", shape="cylinder", position_xy_m=(0.5, -0.3), radius_m=radius_m, height_m=height_m)


def _box(size_m: tuple[float, float, float]) -> ObjectConfig:
    return ObjectConfig(name="tray", shape="box", position_xy_m=(0.5, -0.3), size_m=size_m)


def test_a_low_object_is_grasped_from_above_with_the_palm_face_down_and_the_fingers_on_the_same_line() -> None:
    mug = GraspObject.declared(_cylinder(0.07, 0.035))
    assert mug.from_above and not CUP.from_above
    for side in ("right", "left"):
        for heading in approach_headings(side, mug):
            side_frame, top_frame = grasp_rotation(side, heading), grasp_rotation(side, heading, from_above=True)
            np.testing.assert_allclose(top_frame.T @ top_frame, np.eye(3), atol=1e-12)
            assert np.linalg.det(top_frame) == pytest.approx(1.0)
            np.testing.assert_allclose(top_frame[:, 0], [0.0, 0.0, -1.0], atol=1e-12)  # the palm faces down
            np.testing.assert_allclose(np.abs(top_frame[:, 1]), np.abs(side_frame[:, 1]), atol=1e-12)  # fingers' line
            assert abs(top_frame[2, 2]) < 1e-12  # the thumb lies level, across the top


def test_the_side_grasp_s_lowest_fingertip_is_what_makes_an_object_low() -> None:
    """`SIDE_GRASP_MIN_HEIGHT_M`: at mid-height, the thumb up, the lowest hand frame just keeps the table clearance."""
    kinematics = Kinematics()
    clearance_m = MotionConfig().table_clearance_m
    for side in ("right", "left"):
        prefix = side_prefix(side)
        tool = kinematics.frame_pose(f"{prefix}tool0")
        lowest_m = min(
            float((GRASP_ROTATION[side] @ (np.linalg.inv(tool) @ kinematics.frame_pose(prefix + frame))[:3, 3])[2])
            for frame in HAND_CHECK_FRAMES
        )
        assert SIDE_GRASP_MIN_HEIGHT_M / 2.0 + lowest_m == pytest.approx(clearance_m, abs=0.002)


def test_what_no_grasp_holds_is_said_by_its_size() -> None:
    assert graspable_problem(_cylinder(0.14, 0.03)) is None
    assert graspable_problem(_cylinder(0.07, 0.035)) is None  # a mug: from above
    assert graspable_problem(_box((0.07, 0.06, 0.06))) is None
    assert graspable_problem(_box((0.05, 0.06, 0.12))) is None
    pen = graspable_problem(_cylinder(0.14, 0.006))
    assert pen == (
        "mug (from the side, 140 mm tall): 12 mm across is narrower than the hand closes on (30 mm); no grasp holds it"
    )
    low_and_thin = graspable_problem(_cylinder(0.07, 0.02))
    assert low_and_thin is not None and "from above" in low_and_thin and "narrower" in low_and_thin
    assert "wider than the hand closes across (90 mm)" in (graspable_problem(_cylinder(0.14, 0.06)) or "")
    assert "too low to grasp" in (graspable_problem(_cylinder(0.02, 0.035)) or "")
    tray = graspable_problem(_box((0.3, 0.2, 0.03)))
    assert tray is not None and "no face of it is 60..90 mm across the fingers" in tray
