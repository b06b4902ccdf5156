"""Batched forward kinematics of one arm chain in numpy: thousands of joint vectors at once.

Genetic IK evaluates whole populations per generation; a call per individual into pinocchio would dominate its
time. The chain's fixed transforms are composed once from the table, so a batch costs a handful of numpy
products per joint. Tested equal to placo's frame poses.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import ModelError
from nicol.hardware.model.table import KinematicsTable, load_table


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """URDF convention: R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def origin_transform(xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> FloatArray:
    transform = np.eye(4)
    transform[:3, :3] = rpy_to_matrix(*rpy)
    transform[:3, 3] = xyz
    return transform


class ChainFK:
    """Forward kinematics from the world to `tip_link` through the revolute joints on the way.

    Fixed joints between two revolute joints are folded into one constant transform, so evaluating a batch costs
    one rotation and one 4x4 product per revolute joint.
    """

    def __init__(self, tip_link: str, table: KinematicsTable | None = None) -> None:
        table = table or load_table()
        chain = table.chain(table.root_link, tip_link)
        self.tip_link = tip_link
        self.joint_names: list[str] = []
        self.axes: list[FloatArray] = []
        self._fixed_before: list[FloatArray] = []  # constant transform preceding each revolute joint
        pending = np.eye(4)
        for joint in chain:
            pending = pending @ origin_transform(joint.xyz_m, joint.rpy_rad)
            if joint.is_revolute:
                assert joint.axis is not None
                self.joint_names.append(joint.name)
                self.axes.append(np.asarray(joint.axis, dtype=float) / np.linalg.norm(joint.axis))
                self._fixed_before.append(pending)
                pending = np.eye(4)
        self._fixed_after = pending
        if not self.joint_names:
            raise ModelError(f"no revolute joint between the world and {tip_link!r}")
        self.lower, self.upper = table.limits(self.joint_names)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def forward(self, joints_rad: npt.ArrayLike) -> FloatArray:
        """World poses of the tip, shape (N, 4, 4), for joint values of shape (N, dof) or (dof,) -> (4, 4)."""
        q = np.asarray(joints_rad, dtype=float)
        single = q.ndim == 1
        q = np.atleast_2d(q)
        if q.shape[1] != self.dof:
            raise ModelError(f"{self.tip_link} chain has {self.dof} joints, got {q.shape[1]} values per row")
        count = q.shape[0]
        pose = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
        for index, axis in enumerate(self.axes):
            pose = pose @ self._fixed_before[index]
            pose[:, :3, :3] = pose[:, :3, :3] @ _axis_rotations(axis, q[:, index])
        pose = pose @ self._fixed_after
        return pose[0] if single else pose

    def positions(self, joints_rad: npt.ArrayLike) -> FloatArray:
        """Tip positions only, (N, 3)."""
        return self.forward(np.atleast_2d(np.asarray(joints_rad, dtype=float)))[:, :3, 3]


def _axis_rotations(axis: FloatArray, angles: FloatArray) -> FloatArray:
    """Rotation matrices about a unit axis for each angle (Rodrigues), shape (N, 3, 3)."""
    x, y, z = axis
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    outer = np.outer(axis, axis)
    cos = np.cos(angles)[:, None, None]
    sin = np.sin(angles)[:, None, None]
    rotations: FloatArray = cos * np.eye(3) + sin * cross + (1.0 - cos) * outer
    return rotations
