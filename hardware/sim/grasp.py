"""Where a hand goes to grasp an upright object, and the arm joints that put it there.

The grasp: palm sideways against the object at the middle of its height, the hand turned by `GRASP_ROTATION`
(`nicol.hardware.model.grasp_rotations`, where the paper's palm-up rotation is told apart from it).

`solve_arm` is a small damped least-squares IK on the placo Jacobian: enough for set-ups and tests; the project's
IK solvers live in `nicol.skills.ik`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import SimulationError
from nicol.hardware.model.geometry import link_shapes
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import Side, arm_joint_names, arm_tool_frame, side_prefix
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.world import ObjectConfig

GRASP_CLEARANCE_M = 0.002  # between the palm's face and the object when the hand arrives
POSITION_TOLERANCE_M = 5e-4  # far inside what a grasp needs (the paper counts 10 mm and 20 deg as a success)
ROTATION_TOLERANCE_RAD = 3e-3


def palm_face_offset_m(kinematics: Kinematics, side: Side) -> float:
    """How far in front of the tool frame (along its x axis, toward the curling fingers) the palm's face is."""
    prefix = side_prefix(side)
    (palm,) = [shape for shape in link_shapes(kinematics.table, f"{prefix}palm") if shape.kind == "box"]
    face_in_palm = np.array([palm.xyz_m[0] - palm.size[0] / 2.0, palm.xyz_m[1], palm.xyz_m[2], 1.0])
    face_in_tool = kinematics.relative_pose(arm_tool_frame(side), f"{prefix}palm") @ face_in_palm
    return float(face_in_tool[0])


def grasp_pose(
    kinematics: Kinematics,
    side: Side,
    item: ObjectConfig,
    centre_m: npt.ArrayLike | None = None,
    back_off_m: float = 0.0,
) -> FloatArray:
    """The 4x4 world pose of the tool frame that puts the palm against the upright `item` at mid-height.

    `centre_m` is the object's centre (default: where its configuration stands it); `back_off_m` draws the hand
    back along the palm's normal, for the approach.
    """
    if centre_m is None:
        x, y = item.position_xy_m
        centre = np.array([x, y, TABLE_TOP_Z_M + item.object_height_m / 2.0])
    else:
        centre = np.asarray(centre_m, dtype=float)
    rotation = GRASP_ROTATION[side]
    depth_m = palm_face_offset_m(kinematics, side) + _half_width_m(item) + GRASP_CLEARANCE_M + back_off_m
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = centre - rotation[:, 0] * depth_m  # the tool's x axis points from the palm into the object
    return pose


def _half_width_m(item: ObjectConfig) -> float:
    if item.shape == "cylinder":
        assert item.radius_m is not None
        return item.radius_m
    assert item.size_m is not None
    return item.size_m[1] / 2.0  # a box is gripped across its y edges


def solve_arm(
    kinematics: Kinematics,
    side: Side,
    target: FloatArray,
    seed_rad: npt.ArrayLike,
    *,
    max_iterations: int = 300,
    damping: float = 0.05,
    position_tolerance_m: float = POSITION_TOLERANCE_M,
    rotation_tolerance_rad: float = ROTATION_TOLERANCE_RAD,
) -> FloatArray:
    """Arm joints [rad] that put the tool frame at `target` (4x4), by damped least squares from `seed_rad`.

    Within the joint limits; raises `SimulationError` naming the residual when it does not converge.
    """
    names = arm_joint_names(side)
    tool = arm_tool_frame(side)
    lower, upper = kinematics.limits(names)
    joints = np.clip(np.asarray(seed_rad, dtype=float), lower, upper)
    position_error = rotation_error = np.inf
    for _ in range(max_iterations):
        kinematics.set_arm(side, joints.tolist())
        pose = kinematics.frame_pose(tool)
        position_error_m = target[:3, 3] - pose[:3, 3]
        rotation_error_rad = Rotation.from_matrix(target[:3, :3] @ pose[:3, :3].T).as_rotvec()
        position_error = float(np.linalg.norm(position_error_m))
        rotation_error = float(np.linalg.norm(rotation_error_rad))
        if position_error < position_tolerance_m and rotation_error < rotation_tolerance_rad:
            return joints
        jacobian = kinematics.jacobian(tool, names)
        error = np.concatenate([position_error_m, rotation_error_rad])
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping**2 * np.eye(6), error)
        joints = np.clip(joints + step, lower, upper)
    raise SimulationError(
        f"{side} arm: no joints reach the pose (left {position_error * 1000:.1f} mm, "
        f"{np.degrees(rotation_error):.1f} deg after {max_iterations} iterations)"
    )
