"""NICOL in pybullet as five bodies: the frame (torso, table, head), two arms and two hands.

One multibody for the whole robot costs pybullet O(links x constraints) per step (over 1 ms with 99 links);
split at the arm mounts and the palms, each body is small. Each part is loaded with its fixed joints merged
(`URDF_MERGE_FIXED_LINKS`), so pybullet integrates only the links that move: the frame keeps just the head's two
links, an arm its eight. The frames merged away (tool0, the eye cameras, the gaze frames, the face panel, the table
camera) stay available by name: each is its surviving ancestor's pose times the fixed transform the kinematics
table gives, so every frame equals the model's.

Hands are kinematic: massless, asleep (pybullet skips their dynamics), their base put on the arm's palm and their
finger joints set by the hand controller; they still collide, so fingers touch and push objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import SimulationError
from nicol.hardware.model.batch_fk import origin_transform
from nicol.hardware.model.geometry import FACE_DISPLAY_XYZ_M
from nicol.hardware.model.parts import FACE_DISPLAY_LINK, SIDES, Side, side_prefix
from nicol.hardware.model.table import load_table
from nicol.hardware.model.urdf import build_part_urdf, cached_text_file, subtree_links
from nicol.hardware.native_output import quiet_native_output

# Robot parts collide with objects only: self-collision is the kinematics' job (checked before moving), and
# overlapping primitives at the arm mounts would otherwise fight the motors.
OBJECT_GROUP = 1
ROBOT_GROUP = 2

_FINGER_ROOTS = ("thumb_base", "Iproximal", "Mproximal", "Rproximal", "Lproximal")
_LOAD_FLAGS = pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_MERGE_FIXED_LINKS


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


@dataclass(frozen=True)
class MergedFrame:
    """A frame pybullet merged into a moving link: its pose is `anchor`'s link frame times `offset`."""

    anchor: LinkRef
    offset: FloatArray  # 4x4, the frame in the anchor's link frame


Transform = tuple[tuple[float, float, float], tuple[float, float, float, float]]  # pybullet (position, xyzw)


class RobotBodies:
    """Loads the five parts and answers where each named link, frame and joint lives."""

    def __init__(self, client: BulletClient, arm_mount_poses: dict[Side, FloatArray]) -> None:
        self.client = client
        self.links: dict[str, LinkRef] = {}
        self.merged: dict[str, MergedFrame] = {}
        self.joints: dict[str, LinkRef] = {}
        self._base_inertial: dict[int, Transform] = {}  # body -> its base's centre-of-mass frame in its link frame
        self.table = load_table()
        table = self.table
        finger_roots = frozenset(f"{side_prefix(s)}{root}" for s in SIDES for root in _FINGER_ROOTS)
        arm_roots = frozenset(f"{side_prefix(s)}link1" for s in SIDES)
        self.frame = self._load(table.root_link, arm_roots, "frame.urdf", np.eye(4))
        self.arms: dict[Side, int] = {}
        self.hands: dict[Side, int] = {}
        for side in SIDES:
            prefix = side_prefix(side)
            self.arms[side] = self._load(f"{prefix}link1", finger_roots, f"{side}_arm.urdf", arm_mount_poses[side])
            palm_pose = self.frame_pose(f"{prefix}palm")
            self.hands[side] = self._load(
                f"{prefix}palm", frozenset(), f"{side}_hand.urdf", palm_pose.matrix(), hand=True
            )
        for body in self.bodies:
            for link in range(-1, client.getNumJoints(body)):
                client.setCollisionFilterGroupMask(body, link, ROBOT_GROUP, OBJECT_GROUP)
        for hand in self.hands.values():
            self._make_kinematic(hand)

    @property
    def bodies(self) -> list[int]:
        return [self.frame, *self.arms.values(), *self.hands.values()]

    def _load(
        self, root: str, stop_links: frozenset[str], filename: str, base_pose: FloatArray, hand: bool = False
    ) -> int:
        """Load one part; a hand's palm is the arm's, so the hand registers only its fingers."""
        urdf_text = build_part_urdf(root, stop_links, drawn_root=not hand, limited=not hand)
        path = cached_text_file(urdf_text, filename)
        position = base_pose[:3, 3]
        quaternion = matrix_to_quaternion(base_pose[:3, :3])
        with quiet_native_output():  # merging prints every merged link
            body = self.client.loadURDF(
                str(path),
                basePosition=position.tolist(),
                baseOrientation=quaternion,
                useFixedBase=True,
                flags=_LOAD_FLAGS,
            )
        if body < 0:
            raise SimulationError(f"pybullet could not load {filename}")
        body = int(body)
        info = self.client.getDynamicsInfo(body, -1)
        self._base_inertial[body] = (tuple(info[3]), tuple(info[4]))
        surviving = {self.client.getBodyInfo(body)[0].decode(): LinkRef(body, -1)}
        for index in range(self.client.getNumJoints(body)):
            joint = self.client.getJointInfo(body, index)
            joint_name, link_name = joint[1].decode(), joint[12].decode()
            self.joints[joint_name] = LinkRef(body, index)
            surviving[link_name] = LinkRef(body, index)
            # Our own controllers drive every joint; pybullet's default velocity motors would fight them.
            self.client.setJointMotorControl2(body, index, pybullet.VELOCITY_CONTROL, force=0.0)
        for name, ref in surviving.items():
            if not (hand and name == root):
                self.links.setdefault(name, ref)
        part_links = subtree_links(self.table, root, stop_links)
        if "face_link" in part_links:
            part_links.append(FACE_DISPLAY_LINK)
        for name in part_links:
            if name not in surviving and name not in self.merged:
                self.merged[name] = self._merged_frame(name, surviving)
        return body

    def _merged_frame(self, name: str, surviving: dict[str, LinkRef]) -> MergedFrame:
        """Walk up the fixed joints from `name` to the first link pybullet kept, composing their origins."""
        offset = np.eye(4)
        link = name
        while link not in surviving:
            if link == FACE_DISPLAY_LINK:
                parent, origin = "face_link", origin_transform(FACE_DISPLAY_XYZ_M, (0.0, 0.0, 0.0))
            else:
                joint = self.table.joint_by_child[link]
                if joint.is_revolute:
                    raise SimulationError(f"pybullet merged {link!r}, which hangs on the moving joint {joint.name!r}")
                parent, origin = joint.parent, origin_transform(joint.xyz_m, joint.rpy_rad)
            offset = origin @ offset
            link = parent
        return MergedFrame(surviving[link], offset)

    def _make_kinematic(self, body: int) -> None:
        """Massless and asleep: pybullet skips the body's dynamics; it moves only when it is put somewhere."""
        for link in range(-1, self.client.getNumJoints(body)):
            self.client.changeDynamics(body, link, mass=0.0)
        self.client.changeDynamics(body, -1, activationState=pybullet.ACTIVATION_STATE_ENABLE_SLEEPING)
        self.client.changeDynamics(body, -1, activationState=pybullet.ACTIVATION_STATE_SLEEP)

    # --- look-ups ------------------------------------------------------------------------------------------------
    def link(self, name: str) -> LinkRef:
        """A link pybullet simulates (not a merged frame: use `frame_pose` for any frame)."""
        ref = self.links.get(name)
        if ref is None:
            where = " (merged into a moving link: ask frame_pose)" if name in self.merged else ""
            raise SimulationError(f"no simulated link named {name!r}{where}")
        return ref

    def joint(self, name: str) -> LinkRef:
        ref = self.joints.get(name)
        if ref is None:
            raise SimulationError(f"no joint named {name!r} in the simulated robot")
        return ref

    def link_transform(self, ref: LinkRef) -> Transform:
        """World pose of a link's URDF frame (not its centre of mass), as pybullet's (position, quaternion)."""
        if ref.index >= 0:
            state = pybullet.getLinkState(
                ref.body, ref.index, computeForwardKinematics=True, physicsClientId=self.client._client
            )
            return state[4], state[5]
        com_position, com_orientation = pybullet.getBasePositionAndOrientation(
            ref.body, physicsClientId=self.client._client
        )
        inertial_position, inertial_orientation = self._base_inertial[ref.body]
        inverse = pybullet.invertTransform(inertial_position, inertial_orientation)
        position, orientation = pybullet.multiplyTransforms(com_position, com_orientation, inverse[0], inverse[1])
        return position, orientation

    def link_pose(self, ref: LinkRef) -> Pose:
        position, orientation = self.link_transform(ref)
        rotation = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return Pose(np.array(position), rotation)

    def frame_pose(self, name: str) -> Pose:
        """World pose of any frame of the model, simulated link or merged frame."""
        ref = self.links.get(name)
        if ref is not None:
            return self.link_pose(ref)
        merged = self.merged.get(name)
        if merged is None:
            raise SimulationError(f"no frame named {name!r} in the simulated robot")
        transform = self.link_pose(merged.anchor).matrix() @ merged.offset
        return Pose(transform[:3, 3].copy(), transform[:3, :3].copy())

    def place_base(self, body: int, link_transform: Transform) -> None:
        """Put a body's base link frame at a world pose (pybullet places bases by their centre of mass)."""
        inertial_position, inertial_orientation = self._base_inertial[body]
        position, orientation = pybullet.multiplyTransforms(
            link_transform[0], link_transform[1], inertial_position, inertial_orientation
        )
        pybullet.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=self.client._client)


def matrix_to_quaternion(rotation: FloatArray) -> list[float]:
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
