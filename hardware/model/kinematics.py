"""Kinematics on placo (pinocchio underneath): frame poses, Jacobians, joint limits and self-collision checks.

`Kinematics` holds one placo RobotWrapper over the generated URDF. Joint values go in by name, so callers never
depend on pinocchio's joint ordering. Self-collision pairs are chosen by rule (see `collision_pairs`), which also
covers the table: the plate is a link of the model, so an arm through the table is a self-collision.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import placo

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import ModelError
from nicol.hardware.model.geometry import link_shapes
from nicol.hardware.model.parts import FACE_DISPLAY_LINK, SIDES, arm_joint_names, hand_joint_names
from nicol.hardware.model.table import KinematicsTable, load_table
from nicol.hardware.model.urdf import cached_urdf_path
from nicol.hardware.native_output import quiet_native_output

# Pairs closer than this many joints apart in the tree are neighbours whose primitives overlap by construction.
NEIGHBOUR_JOINT_HOPS = 3


@dataclass(frozen=True)
class Collision:
    """Two links of the model that touch."""

    link_a: str
    link_b: str


def _moving_depth(table: KinematicsTable) -> dict[str, str | None]:
    """For each link, the last revolute joint above it (None for links fixed to the world)."""
    owner: dict[str, str | None] = {table.root_link: None}
    for joint in table.joints:
        owner[joint.child] = joint.name if joint.is_revolute else owner[joint.parent]
    owner[FACE_DISPLAY_LINK] = owner["face_link"]
    return owner


def _tree_hops(table: KinematicsTable, link_a: str, link_b: str) -> int:
    """Number of revolute joints on the tree path between two links."""

    def ancestors(link: str) -> list[str]:
        path = [link]
        while link in table.joint_by_child:
            link = table.joint_by_child[link].parent
            path.append(link)
        return path

    path_a, path_b = ancestors(link_a), ancestors(link_b)
    common = next(link for link in path_a if link in path_b)
    hops = 0
    for path in (path_a, path_b):
        for link in path[: path.index(common)]:
            hops += int(table.joint_by_child[link].is_revolute)
    return hops


def _arm_side(link: str) -> str | None:
    return link[:2] if link[:2] in ("r_", "l_") else None


@functools.cache
def collision_pairs() -> tuple[tuple[str, str], ...]:
    """Link pairs checked for self-collision.

    All pairs of links with collision geometry, except: pairs that never move relative to each other (the table,
    scaffold and torso); tree neighbours (their primitives overlap at the joint); the fingers and palm of one hand
    among themselves (they touch when the hand closes); and the arm's mounting links against the torso.
    """
    table = load_table()
    owner = _moving_depth(table)
    links = [name for name in table.links if any(shape.collides for shape in link_shapes(table, name))]
    pairs: list[tuple[str, str]] = []
    for index, link_a in enumerate(links):
        for link_b in links[index + 1 :]:
            if owner[link_a] == owner[link_b]:
                continue  # rigidly attached to each other
            if _tree_hops(table, link_a, link_b) < NEIGHBOUR_JOINT_HOPS:
                continue
            side_a, side_b = _arm_side(link_a), _arm_side(link_b)
            if side_a is not None and side_a == side_b:
                hand_words = ("palm", "proximal", "middle", "tip")
                if any(w in link_a for w in hand_words) and any(w in link_b for w in hand_words):
                    continue
            if {side_a, side_b} == {None} and "face" not in link_a + link_b:
                continue
            pairs.append((link_a, link_b))
    return tuple(pairs)


@functools.cache
def _model_folder() -> Path:
    """The URDF with its collisions.json beside it, as placo expects."""
    urdf = cached_urdf_path()
    pairs_file = urdf.with_name("collisions.json")
    if not pairs_file.exists():
        partial = pairs_file.with_suffix(".partial")
        partial.write_text(json.dumps([list(pair) for pair in collision_pairs()]), encoding="utf-8")
        partial.replace(pairs_file)
    return urdf


_GEOMETRY_SUFFIX = re.compile(r"_\d+$")


def _link_of_geometry(geometry_name: str) -> str:
    """pinocchio names collision geometries `<link>_<index>`."""
    return _GEOMETRY_SUFFIX.sub("", geometry_name)


class Kinematics:
    """NICOL's kinematic model with a current joint state; set joints, then ask for poses and Jacobians."""

    def __init__(self) -> None:
        self.table = load_table()
        with quiet_native_output((2,)):  # placo reports neutral-pose collisions there
            self.robot = placo.RobotWrapper(str(_model_folder()), 0)
        self.joint_names: list[str] = [name for name in self.robot.joint_names()]
        self._known_joints = set(self.joint_names)
        self._known_frames = set(self.robot.frame_names())
        self.robot.update_kinematics()

    def _check_joint(self, name: str) -> None:
        if name not in self._known_joints:
            raise ModelError(f"unknown joint {name!r}; NICOL's joints include {', '.join(arm_joint_names('right'))}")

    def _check_frame(self, name: str) -> None:
        if name not in self._known_frames:
            raise ModelError(f"unknown frame {name!r}")

    def set_joints(self, values: Mapping[str, float]) -> None:
        """Set joint values [rad] by name and update the frames; unnamed joints keep their value."""
        for name, value in values.items():
            self._check_joint(name)
            self.robot.set_joint(name, float(value))
        self.robot.update_kinematics()

    def set_arm(self, side: str, joints_rad: Sequence[float]) -> None:
        names = arm_joint_names("right" if side == "right" else "left")
        if len(joints_rad) != len(names):
            raise ModelError(f"an arm has {len(names)} joints, got {len(joints_rad)} values")
        self.set_joints(dict(zip(names, joints_rad, strict=True)))

    def joint(self, name: str) -> float:
        self._check_joint(name)
        return float(self.robot.get_joint(name))

    def frame_pose(self, frame: str) -> FloatArray:
        """4x4 world transform of a frame at the current joint values."""
        self._check_frame(frame)
        return np.array(self.robot.get_T_world_frame(frame), dtype=float)

    def relative_pose(self, frame_a: str, frame_b: str) -> FloatArray:
        """4x4 transform of `frame_b` expressed in `frame_a`."""
        self._check_frame(frame_a)
        self._check_frame(frame_b)
        return np.array(self.robot.get_T_a_b(frame_a, frame_b), dtype=float)

    def jacobian(self, frame: str, joints: Sequence[str], reference: str = "local_world_aligned") -> FloatArray:
        """6 x len(joints) Jacobian of `frame` (linear rows first) for the named joints.

        `reference` is pinocchio's: "world", "local" or "local_world_aligned" (velocity of the frame origin,
        expressed in world axes, the usual choice for IK).
        """
        self._check_frame(frame)
        full = np.array(self.robot.frame_jacobian(frame, reference), dtype=float)
        columns = []
        for name in joints:
            self._check_joint(name)
            columns.append(self.robot.get_joint_v_offset(name))
        return full[:, columns]

    def limits(self, joints: Sequence[str]) -> tuple[FloatArray, FloatArray]:
        """Lower and upper joint limits [rad] from the table."""
        return self.table.limits(list(joints))

    def self_collisions(self) -> list[Collision]:
        """Pairs of links in contact at the current joint values (table and scaffold included)."""
        found = []
        for hit in self.robot.self_collisions(False):
            found.append(Collision(_link_of_geometry(str(hit.bodyA)), _link_of_geometry(str(hit.bodyB))))
        return found

    def min_distance_m(self) -> float:
        """Smallest distance between any checked pair (negative when penetrating)."""
        distances = self.robot.distances()
        return float(min(d.min_distance for d in distances)) if distances else float("inf")


def all_movable_joint_names() -> dict[str, list[str]]:
    """Arm, hand and head joint names by part, for callers that build commands."""
    parts: dict[str, list[str]] = {}
    for side in SIDES:
        parts[f"{side}_arm"] = arm_joint_names(side)
        parts[f"{side}_hand"] = hand_joint_names(side)
    parts["head"] = ["joint_head_z", "joint_head_y"]
    return parts
