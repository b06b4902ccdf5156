"""Three forward kinematics, one table: pybullet (the simulator), placo (IK, collisions) and ChainFK (batched IK).

If any of them read the URDF or the table differently (an rpy order, an axis sign, a skipped fixed joint), the
poses of some link disagree for random joint values.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import arm_joint_names, mirrored_arm_rad
from nicol.hardware.model.table import load_table
from nicol.hardware.model.urdf import write_urdf

SAMPLE_COUNT = 200
SEED = 20240611
# pybullet's wheels compute in single precision: 0.8 m comes back as 0.800000012, so 1e-6 is its honest tolerance.
PYBULLET_TOLERANCE_M = 1e-6
PYBULLET_TOLERANCE_RAD = 1e-6
CHAIN_TOLERANCE = 1e-9  # both are double precision over the same numbers
CHAIN_TIPS = ("r_tool0", "l_tool0", "head_tool1_link", "left_eye_cam")
WORLD_LINK_FRAME_POSITION, WORLD_LINK_FRAME_ORIENTATION = 4, 5  # getLinkState: the URDF link frame, not the inertial


def _random_joints(seed: int) -> list[dict[str, float]]:
    """SAMPLE_COUNT joint vectors, uniform within the table's limits, for every revolute joint."""
    revolute = load_table().revolute_joints()
    names = [joint.name for joint in revolute]
    lower, upper = load_table().limits(names)
    values = np.random.default_rng(seed).uniform(lower, upper, size=(SAMPLE_COUNT, len(names)))
    return [dict(zip(names, row.tolist(), strict=True)) for row in values]


def _quaternion_matrices(quaternions_xyzw: FloatArray) -> FloatArray:
    x, y, z, w = (quaternions_xyzw / np.linalg.norm(quaternions_xyzw, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def rotation_angles_rad(rotations_a: FloatArray, rotations_b: FloatArray) -> FloatArray:
    """Angle of the rotation taking each `a` to its `b` (accurate near zero, unlike arccos of the trace)."""
    relative = np.swapaxes(rotations_a, -1, -2) @ rotations_b
    skew = relative - np.swapaxes(relative, -1, -2)
    sin = 0.5 * np.linalg.norm(np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1), axis=-1)
    cos = 0.5 * (np.trace(relative, axis1=-2, axis2=-1) - 1.0)
    return np.asarray(np.arctan2(sin, cos), dtype=np.float64)


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def bullet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[BulletClient, int]]:
    urdf = write_urdf(tmp_path_factory.mktemp("fk") / "nicol.urdf")
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        yield client, client.loadURDF(str(urdf), useFixedBase=True)
    finally:
        client.disconnect()


def test_rotation_angle_helper() -> None:
    about_z = np.array([[np.cos(0.3), -np.sin(0.3), 0.0], [np.sin(0.3), np.cos(0.3), 0.0], [0.0, 0.0, 1.0]])
    assert rotation_angles_rad(np.eye(3), about_z) == pytest.approx(0.3, abs=1e-15)
    assert rotation_angles_rad(about_z, about_z) == pytest.approx(0.0, abs=1e-15)
    quarter_turn_xyzw = np.array([[0.0, 0.0, np.sin(0.15), np.cos(0.15)]])
    np.testing.assert_allclose(_quaternion_matrices(quarter_turn_xyzw)[0], about_z, atol=1e-15)


def test_pybullet_link_poses_equal_placo_for_random_joint_values(
    kinematics: Kinematics, bullet: tuple[BulletClient, int]
) -> None:
    client, body = bullet
    infos = [client.getJointInfo(body, index) for index in range(client.getNumJoints(body))]
    index_of_joint = {info[1].decode(): index for index, info in enumerate(infos)}
    links = [info[12].decode() for info in infos]
    all_links = list(range(len(infos)))
    worst_m, worst_rad = 0.0, 0.0
    for joints in _random_joints(SEED):
        for name, value in joints.items():
            client.resetJointState(body, index_of_joint[name], value)
        kinematics.set_joints(joints)
        states = client.getLinkStates(body, all_links, computeForwardKinematics=True)
        bullet_xyz = np.array([state[WORLD_LINK_FRAME_POSITION] for state in states])
        bullet_rotation = _quaternion_matrices(np.array([state[WORLD_LINK_FRAME_ORIENTATION] for state in states]))
        placo = np.array([kinematics.frame_pose(link) for link in links])
        worst_m = max(worst_m, float(np.abs(bullet_xyz - placo[:, :3, 3]).max()))
        worst_rad = max(worst_rad, float(rotation_angles_rad(bullet_rotation, placo[:, :3, :3]).max()))
    assert worst_m < PYBULLET_TOLERANCE_M
    assert worst_rad < PYBULLET_TOLERANCE_RAD
    assert len(links) == len(load_table().joints) + 1


@pytest.mark.parametrize("tip", CHAIN_TIPS)
def test_chain_fk_equals_placo(kinematics: Kinematics, tip: str) -> None:
    chain = ChainFK(tip)
    samples = _random_joints(SEED + 1)
    batch = chain.forward(np.array([[joints[name] for name in chain.joint_names] for joints in samples]))
    worst = 0.0
    for joints, pose in zip(samples, batch, strict=True):
        kinematics.set_joints(joints)
        worst = max(worst, float(np.abs(pose - kinematics.frame_pose(tip)).max()))
    assert worst < CHAIN_TOLERANCE


def test_chain_fk_of_an_arm_runs_through_its_eight_joints() -> None:
    assert ChainFK("r_tool0").joint_names == arm_joint_names("right")
    assert ChainFK("l_tool0").joint_names == arm_joint_names("left")
    assert ChainFK("left_eye_cam").joint_names == ["joint_head_z", "joint_head_y"]


@pytest.mark.parametrize("link", ["link2", "link5", "forearm", "palm", "tool0"])
def test_the_mirrored_joints_mirror_the_other_arms_joints_and_hand(link: str) -> None:
    """Both ways, for random joints within the limits. (The two arms are the same arm mounted turned: the links'
    own frames between the joints, link3, link4 and link6, sit on the other side and do not mirror.)"""
    right, left = ChainFK(f"r_{link}"), ChainFK(f"l_{link}")
    lower, upper = load_table().limits(arm_joint_names("right"))
    left_lower, left_upper = load_table().limits(arm_joint_names("left"))
    for joints in np.random.default_rng(SEED).uniform(lower, upper, size=(50, len(lower))):
        mirrored = np.array(mirrored_arm_rad(joints.tolist()))
        assert np.all(mirrored >= left_lower) and np.all(mirrored <= left_upper)
        seen_left = left.positions(mirrored[None, : left.dof])[0]
        np.testing.assert_allclose(seen_left, right.positions(joints[None, : right.dof])[0] * [1, -1, 1], atol=1e-12)
        np.testing.assert_allclose(mirrored_arm_rad(mirrored.tolist()), joints)


def test_the_agreement_check_can_fail(kinematics: Kinematics) -> None:
    """A pose off by one joint's rounding must show: the tolerance is far below what a wrong model gives."""
    chain = ChainFK("r_tool0")
    joints = _random_joints(SEED)[0]
    q = np.array([joints[name] for name in chain.joint_names])
    kinematics.set_joints(joints)
    nudged = q.copy()
    nudged[7] += 1e-6
    assert np.abs(chain.forward(nudged) - kinematics.frame_pose("r_tool0")).max() > CHAIN_TOLERANCE


def test_urdf_file_is_written_fresh(tmp_path: Path) -> None:
    assert write_urdf(tmp_path / "deeper" / "nicol.urdf").stat().st_size > 10_000
