"""The kinematics table carries NICOL's reference model's numbers (limits, mounting points, table plate) unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.errors import ModelError
from nicol.hardware.model.parts import (
    EYE_CAMERA_FRAMES,
    GAZE_FRAMES,
    HEAD_JOINTS,
    SIDES,
    TABLE_CAMERA_FRAME,
    arm_joint_names,
    arm_tool_frame,
    hand_joint_names,
)
from nicol.hardware.model.table import load_table

PI = math.pi


def test_each_joint_parent_appears_before_the_joint_and_every_link_has_one_parent() -> None:
    table = load_table()
    seen = {table.root_link}
    for joint in table.joints:
        assert joint.parent in seen, joint.name
        assert joint.child not in seen, joint.name
        seen.add(joint.child)
    assert seen == set(table.links)
    assert table.root_link == "world"


def test_right_arm_limits_match_the_reference_model() -> None:
    lower, upper = load_table().limits(arm_joint_names("right"))
    np.testing.assert_allclose(lower, [0, -1.5, -2.25, -2.9, -PI / 2, -PI, -PI / 4, -PI / 4], atol=1e-12)
    np.testing.assert_allclose(upper, [2.5, 1.8, 1.5, 2.9, PI / 2, PI, PI / 4, PI / 4], atol=1e-12)


def test_left_arm_limits_are_the_right_ones_except_joint1() -> None:
    lower, upper = load_table().limits(arm_joint_names("left"))
    np.testing.assert_allclose(lower, [-2.5, -1.5, -2.25, -2.9, -PI / 2, -PI, -PI / 4, -PI / 4], atol=1e-12)
    np.testing.assert_allclose(upper, [0, 1.8, 1.5, 2.9, PI / 2, PI, PI / 4, PI / 4], atol=1e-12)


def test_head_and_finger_limits() -> None:
    table = load_table()
    lower, upper = table.limits(list(HEAD_JOINTS))
    np.testing.assert_allclose(lower, [-PI / 2, -0.583], atol=1e-12)
    np.testing.assert_allclose(upper, [PI / 2, 1.282], atol=1e-12)
    for side in SIDES:
        fingers = hand_joint_names(side)
        assert len(fingers) == 16
        lower, upper = table.limits(fingers)
        np.testing.assert_allclose(lower, 0.0, atol=1e-12)
        np.testing.assert_allclose(upper, PI / 2, atol=1e-8)


def test_every_arm_has_eight_revolute_joints_and_a_tool_frame() -> None:
    table = load_table()
    revolute = {joint.name for joint in table.revolute_joints()}
    for side in SIDES:
        assert set(arm_joint_names(side)) <= revolute
        assert arm_tool_frame(side) in table.links
    assert len(revolute) == 2 * 8 + 2 * 16 + 2


def test_mounting_points_from_the_reference_model() -> None:
    joints = load_table().joint_by_name
    assert joints["joint_base"].parent == "world"
    assert joints["joint_base"].xyz_m == (0.0, 0.0, 0.8)
    holder = joints["joint_camera_holder"]
    assert (holder.parent, holder.xyz_m) == ("base_link", (0.9, 0.0, 1.17))
    assert holder.rpy_rad == pytest.approx((0.0, -2.8903, 0.0), abs=1e-4)
    assert joints["joint_left_eye"].xyz_m == (0.111, 0.0465, 0.0985)
    assert joints["joint_right_eye"].xyz_m == (0.111, -0.0465, 0.0985)
    assert joints["joint_head_tool0"].xyz_m == (0.0, 0.0, 0.1)
    assert joints["joint_head_tool1"].xyz_m == (0.22, 0.0, 0.1)


def test_the_plate_is_one_by_two_metres_with_its_top_flush_with_base_link() -> None:
    table = load_table()
    plate = table.links["plate_link"].collision
    assert plate is not None and plate.shape == "box"
    assert plate.size == (1.0, 2.0, 0.02)
    x_m, y_m, z_m = plate.xyz_m
    assert (x_m - 0.5, x_m + 0.5) == (0.0, 1.0)
    assert (y_m - 1.0, y_m + 1.0) == (-1.0, 1.0)
    assert z_m + 0.01 == pytest.approx(0.0, abs=1e-12)  # plate_link sits at base_link's origin


def test_frames_named_in_parts_exist() -> None:
    links = load_table().links
    for frame in (*GAZE_FRAMES, *EYE_CAMERA_FRAMES.values(), TABLE_CAMERA_FRAME):
        assert frame in links


def test_links_with_mass_have_positive_mass_and_inertia_diagonal() -> None:
    for link in load_table().links.values():
        if link.mass_kg is None:
            continue
        assert link.mass_kg > 0, link.name
        assert link.inertia is not None and link.com_m is not None, link.name
        ixx, _, _, iyy, _, izz = link.inertia
        assert min(ixx, iyy, izz) > 0, link.name


def test_limits_of_an_unknown_or_fixed_joint_is_a_model_error() -> None:
    with pytest.raises(ModelError, match="r_joint9"):
        load_table().limits(["r_joint9"])
    with pytest.raises(ModelError, match="joint_base"):
        load_table().limits(["joint_base"])


def test_chain_from_world_to_the_right_tool_passes_the_eight_arm_joints() -> None:
    chain = load_table().chain("world", "r_tool0")
    assert [joint.name for joint in chain if joint.is_revolute] == arm_joint_names("right")
    with pytest.raises(ModelError):
        load_table().chain("r_link1", "l_tool0")
