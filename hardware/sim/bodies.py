"""NICOL in pybullet as five bodies: the frame (torso, table, head), two arms and two hands.

One multibody for the whole robot costs pybullet O(links x constraints) per step (over 1 ms with 99 links);
split at the arm mounts and the palms, each body is small and the physics runs far faster than real time. Parts
keep the table's link and joint names, so any frame is found by name. Hands are kinematic: their base follows the
arm's palm each step and their finger joints are set, so fingers cost no constraint solving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pybullet
from pybullet_utils.bullet_client import BulletClient

from nicol.hardware.errors import SimulationError
from nicol.hardware.model.parts import SIDES, Side, side_prefix
from nicol.hardware.model.table import load_table
from nicol.hardware.model.urdf import build_part_urdf, cached_text_file
from nicol.hardware.native_output import quiet_native_output

FloatArray = npt.NDArray[np.float64]

# Robot parts collide with objects only: self-collision is the kinematics' job (checked before moving), and
# overlapping primitives at the arm mounts would otherwise fight the motors.
OBJECT_GROUP = 1
ROBOT_GROUP = 2

_FINGER_ROOTS = ("thumb_base", "Iproximal", "Mproximal", "Rproximal", "Lproximal")


@dataclass(frozen=True)
class LinkRef:
    """A link of NICOL in pybullet: its body and link index (-1 = the body's base)."""

    body: int
    index: int


@dataclass(frozen=True)
class Pose:
    position_m: FloatArray
    rotation: FloatArray  # 3x3

    def matrix(self) -> FloatArray:
        transform = np.eye(4)
        transform[:3, :3] = self.rotation
        transform[:3, 3] = self.position_m
        return transform


class RobotBodies:
    """Loads the five parts and answers where each named link and joint lives."""

    def __init__(self, client: BulletClient, arm_mount_poses: dict[Side, FloatArray]) -> None:
        self.client = client
        self.links: dict[str, LinkRef] = {}
        self.joints: dict[str, LinkRef] = {}
        table = load_table()
        finger_roots = frozenset(f"{side_prefix(s)}{root}" for s in SIDES for root in _FINGER_ROOTS)
        arm_roots = frozenset(f"{side_prefix(s)}link1" for s in SIDES)
        self.frame = self._load(build_part_urdf(table.root_link, arm_roots), "frame.urdf", np.eye(4))
        self.arms: dict[Side, int] = {}
        self.hands: dict[Side, int] = {}
        for side in SIDES:
            prefix = side_prefix(side)
            self.arms[side] = self._load(
                build_part_urdf(f"{prefix}link1", finger_roots), f"{side}_arm.urdf", arm_mount_poses[side]
            )
            palm = self.links[f"{prefix}palm"]
            palm_pose = self.link_pose(palm)
            hand_urdf = build_part_urdf(f"{prefix}palm", drawn_root=False, limited=False)
            self.hands[side] = self._load(hand_urdf, f"{side}_hand.urdf", palm_pose.matrix(), register_root=False)
        for body in self.bodies:
            for link in range(-1, client.getNumJoints(body)):
                client.setCollisionFilterGroupMask(body, link, ROBOT_GROUP, OBJECT_GROUP)

    @property
    def bodies(self) -> list[int]:
        return [self.frame, *self.arms.values(), *self.hands.values()]

    def _load(self, urdf_text: str, filename: str, base_pose: FloatArray, register_root: bool = True) -> int:
        path = cached_text_file(urdf_text, filename)
        position = base_pose[:3, 3]
        quaternion = _matrix_to_quaternion(base_pose[:3, :3])
        with quiet_native_output():
            body = self.client.loadURDF(
                str(path),
                basePosition=position.tolist(),
                baseOrientation=quaternion,
                useFixedBase=True,
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            )
        if body < 0:
            raise SimulationError(f"pybullet could not load {filename}")
        body = int(body)
        root_name = self.client.getBodyInfo(body)[0].decode()
        if register_root:
            self.links.setdefault(root_name, LinkRef(body, -1))
        for index in range(self.client.getNumJoints(body)):
            info = self.client.getJointInfo(body, index)
            joint_name, link_name = info[1].decode(), info[12].decode()
            self.joints[joint_name] = LinkRef(body, index)
            self.links.setdefault(link_name, LinkRef(body, index))
            # Our own controllers drive every joint; pybullet's default velocity motors would fight them.
            self.client.setJointMotorControl2(body, index, pybullet.VELOCITY_CONTROL, force=0.0)
        return body

    def link(self, name: str) -> LinkRef:
        ref = self.links.get(name)
        if ref is None:
            raise SimulationError(f"no link named {name!r} in the simulated robot")
        return ref

    def joint(self, name: str) -> LinkRef:
        ref = self.joints.get(name)
        if ref is None:
            raise SimulationError(f"no joint named {name!r} in the simulated robot")
        return ref

    def link_pose(self, ref: LinkRef) -> Pose:
        """World pose of a link's URDF frame (not its centre of mass)."""
        if ref.index < 0:
            position, orientation = self.client.getBasePositionAndOrientation(ref.body)
        else:
            state = self.client.getLinkState(ref.body, ref.index, computeForwardKinematics=True)
            position, orientation = state[4], state[5]
        rotation = np.array(self.client.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return Pose(np.array(position), rotation)

    def frame_pose(self, name: str) -> Pose:
        return self.link_pose(self.link(name))


def _matrix_to_quaternion(rotation: FloatArray) -> list[float]:
    """(x, y, z, w) of a rotation matrix, as pybullet takes it."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [float(x), float(y), float(z), float(w)]


matrix_to_quaternion = _matrix_to_quaternion
