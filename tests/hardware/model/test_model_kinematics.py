"""placo's model against NICOL's reference model, its Jacobian against finite differences, its self-collisions."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.errors import ModelError
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.kinematics import Kinematics, all_movable_joint_names, collision_pairs
from nicol.hardware.model.parts import arm_joint_names

RIGHT_HOME_RAD = [1.57, 0, 0, 0, 0, 0, 0, 0]
LEFT_HOME_RAD = [-1.57, 0, 0, 0, 0, 0, 0, 0]
SEED = 7
FINITE_DIFFERENCE_STEP_RAD = 1e-6
JACOBIAN_TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    return Kinematics()


def _pose(kinematics: Kinematics, right: list[float], left: list[float]) -> None:
    kinematics.set_arm("right", right)
    kinematics.set_arm("left", left)


def _pairs(kinematics: Kinematics) -> set[tuple[str, str]]:
    return {(min(hit.link_a, hit.link_b), max(hit.link_a, hit.link_b)) for hit in kinematics.self_collisions()}


# --- the reference model -------------------------------------------------------------------------------------------


def test_home_pose_puts_the_right_tool_where_the_reference_model_says(kinematics: Kinematics) -> None:
    _pose(kinematics, RIGHT_HOME_RAD, LEFT_HOME_RAD)
    np.testing.assert_allclose(kinematics.frame_pose("r_tool0")[:3, 3], [0.650, -0.512, 1.159], atol=1e-3)


def test_the_left_home_pose_mirrors_the_right(kinematics: Kinematics) -> None:
    _pose(kinematics, RIGHT_HOME_RAD, LEFT_HOME_RAD)
    np.testing.assert_allclose(kinematics.frame_pose("l_tool0")[:3, 3], [0.650, 0.512, 1.159], atol=1e-3)
    right = kinematics.frame_pose("r_tool0")[:3, 3]
    left = kinematics.frame_pose("l_tool0")[:3, 3]
    np.testing.assert_allclose(left, right * [1, -1, 1], atol=1e-9)


def test_fixed_frames_in_the_world(kinematics: Kinematics) -> None:
    _pose(kinematics, RIGHT_HOME_RAD, LEFT_HOME_RAD)
    np.testing.assert_allclose(kinematics.frame_pose("base_link")[:3, 3], [0, 0, 0.80], atol=1e-12)
    np.testing.assert_allclose(kinematics.frame_pose("camera_holder_link")[:3, 3], [0.9, 0, 1.97], atol=1e-12)
    np.testing.assert_allclose(kinematics.frame_pose("plate_link")[:3, 3], [0, 0, 0.80], atol=1e-12)


def test_eyes_and_gaze_frames_on_the_face(kinematics: Kinematics) -> None:
    kinematics.set_joints({"joint_head_z": 0.4, "joint_head_y": -0.3})
    for frame, xyz in (
        ("left_eye_link", [0.111, 0.0465, 0.0985]),
        ("right_eye_link", [0.111, -0.0465, 0.0985]),
        ("head_tool0_link", [0.0, 0.0, 0.10]),
        ("head_tool1_link", [0.22, 0.0, 0.10]),
    ):
        np.testing.assert_allclose(kinematics.relative_pose("face_link", frame)[:3, 3], xyz, atol=1e-12)
    kinematics.set_joints({"joint_head_z": 0.0, "joint_head_y": 0.0})


def test_positive_head_pitch_looks_down(kinematics: Kinematics) -> None:
    kinematics.set_joints({"joint_head_z": 0.0, "joint_head_y": 0.5})
    start = kinematics.frame_pose("head_tool0_link")[:3, 3]
    end = kinematics.frame_pose("head_tool1_link")[:3, 3]
    kinematics.set_joints({"joint_head_y": 0.0})
    assert end[2] < start[2]
    assert end[0] > start[0]


def test_placo_knows_every_movable_joint(kinematics: Kinematics) -> None:
    movable = [name for names in all_movable_joint_names().values() for name in names]
    assert sorted(movable) == sorted(kinematics.joint_names)
    lower, upper = kinematics.limits(arm_joint_names("right"))
    assert (lower[0], upper[0], lower[1], upper[1]) == (0.0, 2.5, -1.5, 1.8)


def test_unknown_names_are_model_errors(kinematics: Kinematics) -> None:
    with pytest.raises(ModelError, match="r_joint9"):
        kinematics.set_joints({"r_joint9": 0.0})
    with pytest.raises(ModelError, match="r_tool9"):
        kinematics.frame_pose("r_tool9")
    with pytest.raises(ModelError, match="8 joints, got 3"):
        kinematics.set_arm("right", [0.0, 0.0, 0.0])


# --- Jacobian -------------------------------------------------------------------------------------------------------


def test_the_jacobian_of_the_right_tool_matches_finite_differences(kinematics: Kinematics) -> None:
    chain = ChainFK("r_tool0")
    names = arm_joint_names("right")
    assert chain.joint_names == names
    rng = np.random.default_rng(SEED)
    for q in rng.uniform(chain.lower, chain.upper, size=(5, chain.dof)):
        kinematics.set_joints(dict(zip(names, q.tolist(), strict=True)))
        jacobian = kinematics.jacobian("r_tool0", names)
        assert jacobian.shape == (6, 8)
        steps = np.eye(chain.dof) * FINITE_DIFFERENCE_STEP_RAD
        plus, minus = chain.forward(q + steps), chain.forward(q - steps)
        linear = (plus[:, :3, 3] - minus[:, :3, 3]).T / (2 * FINITE_DIFFERENCE_STEP_RAD)
        np.testing.assert_allclose(jacobian[:3], linear, atol=JACOBIAN_TOLERANCE)
        # angular rows: dR/dq_i R^T is the skew matrix of column i's angular velocity
        rotation = chain.forward(q)[:3, :3]
        spin = (plus[:, :3, :3] - minus[:, :3, :3]) / (2 * FINITE_DIFFERENCE_STEP_RAD) @ rotation.T
        angular = np.stack([spin[:, 2, 1], spin[:, 0, 2], spin[:, 1, 0]])
        np.testing.assert_allclose(jacobian[3:], angular, atol=JACOBIAN_TOLERANCE)


# --- self-collisions ----------------------------------------------------------------------------------------------


def test_the_home_pose_is_free_of_self_collision(kinematics: Kinematics) -> None:
    _pose(kinematics, RIGHT_HOME_RAD, LEFT_HOME_RAD)
    assert kinematics.self_collisions() == []
    assert kinematics.min_distance_m() > 0.005


def test_all_zeros_puts_the_forearms_into_the_table(kinematics: Kinematics) -> None:
    _pose(kinematics, [0.0] * 8, [0.0] * 8)
    pairs = _pairs(kinematics)
    assert ("plate_link", "r_link6") in pairs
    assert ("l_link6", "plate_link") in pairs
    assert kinematics.min_distance_m() < 0.0


def test_the_right_arm_swung_across_hits_the_left_arm(kinematics: Kinematics) -> None:
    _pose(kinematics, [1.57, 1.5, 0, 0, 0, 0, 0, 0], LEFT_HOME_RAD)
    pairs = _pairs(kinematics)
    assert any({a[:2], b[:2]} == {"r_", "l_"} for a, b in pairs)
    assert ("l_link6", "r_Rtip") in pairs


def test_an_arm_lowered_through_the_table_is_reported(kinematics: Kinematics) -> None:
    _pose(kinematics, [0.77, 0, 0, 0, 0, 0, 0, 0], LEFT_HOME_RAD)
    assert ("plate_link", "r_forearm") in _pairs(kinematics)
    _pose(kinematics, RIGHT_HOME_RAD, [-0.77, 0, 0, 0, 0, 0, 0, 0])
    assert ("l_forearm", "plate_link") in _pairs(kinematics)


def test_collision_pairs_cover_arm_against_arm_and_arm_against_table() -> None:
    pairs = {tuple(sorted(pair)) for pair in collision_pairs()}
    assert ("plate_link", "r_forearm") in pairs
    assert ("l_link6", "r_link6") in pairs
    assert ("r_link2", "r_link3") not in pairs  # neighbours overlap at their joint by construction
    assert ("base_link", "plate_link") not in pairs  # never move relative to each other
