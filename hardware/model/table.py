"""NICOL's kinematics and inertial table (joints.csv, links.csv), loaded into typed records.

The table is the single source of the robot's geometry: the URDF, placo's model and the batched forward kinematics
are all derived from it, so they cannot drift apart.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from importlib import resources

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import ModelError


@dataclass(frozen=True)
class JointSpec:
    """One joint: where its child frame sits in its parent frame, and how it moves."""

    name: str
    kind: str  # "fixed" or "revolute"
    parent: str
    child: str
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]
    axis: tuple[float, float, float] | None
    lower_rad: float | None
    upper_rad: float | None
    effort_nm: float | None
    velocity_rad_s: float | None

    @property
    def is_revolute(self) -> bool:
        return self.kind == "revolute"


@dataclass(frozen=True)
class CollisionSpec:
    """A collision primitive the reference model gives for a link (box sizes or cylinder radius/length)."""

    shape: str  # "box" or "cylinder"
    size: tuple[float, ...]  # box: x, y, z; cylinder: radius, length
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]


@dataclass(frozen=True)
class LinkSpec:
    """One link: its inertia (when it has mass) and the collision primitive the table gives for it, if any."""

    name: str
    mass_kg: float | None
    com_m: tuple[float, float, float] | None
    inertia: tuple[float, float, float, float, float, float] | None  # ixx, ixy, ixz, iyy, iyz, izz [kg m^2]
    collision: CollisionSpec | None
    has_private_mesh: bool  # the reference uses a mesh that is not public: geometry must be sized from joints


@dataclass(frozen=True)
class KinematicsTable:
    """Joints in tree order (each parent appears before its children) and links by name."""

    joints: tuple[JointSpec, ...]
    links: dict[str, LinkSpec]

    @functools.cached_property
    def joint_by_name(self) -> dict[str, JointSpec]:
        return {joint.name: joint for joint in self.joints}

    @functools.cached_property
    def joint_by_child(self) -> dict[str, JointSpec]:
        return {joint.child: joint for joint in self.joints}

    @property
    def root_link(self) -> str:
        return self.joints[0].parent

    def revolute_joints(self) -> list[JointSpec]:
        return [joint for joint in self.joints if joint.is_revolute]

    def children_of(self, link: str) -> list[JointSpec]:
        return [joint for joint in self.joints if joint.parent == link]

    def chain(self, base_link: str, tip_link: str) -> list[JointSpec]:
        """The joints from `base_link` down to `tip_link`, in order; raises when tip is not below base."""
        joints: list[JointSpec] = []
        link = tip_link
        while link != base_link:
            joint = self.joint_by_child.get(link)
            if joint is None:
                raise ModelError(f"link {tip_link!r} is not below link {base_link!r} in the kinematic tree")
            joints.append(joint)
            link = joint.parent
        return joints[::-1]

    def limits(self, joint_names: list[str]) -> tuple[FloatArray, FloatArray]:
        """Lower and upper limits [rad] of the named revolute joints."""
        lower, upper = [], []
        for name in joint_names:
            joint = self.joint_by_name.get(name)
            if joint is None or not joint.is_revolute or joint.lower_rad is None or joint.upper_rad is None:
                raise ModelError(f"{name!r} is not a revolute joint of NICOL")
            lower.append(joint.lower_rad)
            upper.append(joint.upper_rad)
        return np.array(lower), np.array(upper)


def _floats(row: dict[str, str], keys: tuple[str, ...], where: str) -> tuple[float, ...] | None:
    values = [row[key].strip() for key in keys]
    if all(value == "" for value in values):
        return None
    try:
        return tuple(float(value) for value in values)
    except ValueError as error:
        raise ModelError(f"{where}: {keys} must be numbers ({error})") from error


def _triple(values: tuple[float, ...] | None) -> tuple[float, float, float]:
    assert values is not None and len(values) == 3
    return (values[0], values[1], values[2])


def _parse_joint(row: dict[str, str], line: int) -> JointSpec:
    where = f"joints.csv:{line}"
    xyz = _floats(row, ("x", "y", "z"), where)
    rpy = _floats(row, ("roll", "pitch", "yaw"), where)
    axis = _floats(row, ("axis_x", "axis_y", "axis_z"), where)
    limits = _floats(row, ("lower", "upper"), where)
    effort_velocity = _floats(row, ("effort", "velocity"), where)
    kind = row["type"].strip()
    if kind not in ("fixed", "revolute"):
        raise ModelError(f"{where}: type must be fixed or revolute, not {kind!r}")
    if kind == "revolute" and (axis is None or limits is None):
        raise ModelError(f"{where}: revolute joint {row['joint']!r} needs an axis and limits")
    return JointSpec(
        name=row["joint"].strip(),
        kind=kind,
        parent=row["parent"].strip(),
        child=row["child"].strip(),
        xyz_m=_triple(xyz),
        rpy_rad=_triple(rpy),
        axis=_triple(axis) if axis is not None else None,
        lower_rad=limits[0] if limits else None,
        upper_rad=limits[1] if limits else None,
        effort_nm=effort_velocity[0] if effort_velocity else None,
        velocity_rad_s=effort_velocity[1] if effort_velocity else None,
    )


def _parse_collision(row: dict[str, str], where: str) -> tuple[CollisionSpec | None, bool]:
    shape = row["collision_primitive"].strip()
    if shape == "":
        return None, False
    if shape.startswith("mesh"):
        return None, True
    size_text = row["collision_size"].strip()
    if shape == "box":
        size = tuple(float(value) for value in size_text.split())
        if len(size) != 3:
            raise ModelError(f"{where}: a box needs three sizes, got {size_text!r}")
        if not all(value > 0 for value in size):
            return None, False  # a zero-size placeholder: the reference has no collision body here
    elif shape == "cylinder":
        fields = dict(part.split("=") for part in size_text.split())
        size = (float(fields["r"]), float(fields["l"]))
    else:
        raise ModelError(f"{where}: unknown collision primitive {shape!r}")
    xyz = _floats(row, ("collision_x", "collision_y", "collision_z"), where)
    rpy = _floats(row, ("collision_roll", "collision_pitch", "collision_yaw"), where)
    return CollisionSpec(shape, size, _triple(xyz), _triple(rpy)), False


def _parse_link(row: dict[str, str], line: int) -> LinkSpec:
    where = f"links.csv:{line}"
    mass = _floats(row, ("mass",), where)
    com = _floats(row, ("com_x", "com_y", "com_z"), where)
    inertia = _floats(row, ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), where)
    collision, private_mesh = _parse_collision(row, where)
    return LinkSpec(
        name=row["link"].strip(),
        mass_kg=mass[0] if mass else None,
        com_m=_triple(com) if com else None,
        inertia=(inertia[0], inertia[1], inertia[2], inertia[3], inertia[4], inertia[5]) if inertia else None,
        collision=collision,
        has_private_mesh=private_mesh,
    )


def _rows(filename: str) -> list[tuple[int, dict[str, str]]]:
    text = resources.files("nicol.hardware.model").joinpath(filename).read_text(encoding="utf-8")
    reader = csv.DictReader(text.splitlines())
    return [(index + 2, row) for index, row in enumerate(reader)]


@functools.cache
def load_table() -> KinematicsTable:
    """The table shipped with the package (parsed once per process)."""
    joints = tuple(_parse_joint(row, line) for line, row in _rows("joints.csv"))
    links = {spec.name: spec for spec in (_parse_link(row, line) for line, row in _rows("links.csv"))}
    for joint in joints:
        for link in (joint.parent, joint.child):
            if link not in links:
                raise ModelError(f"joints.csv: joint {joint.name!r} names link {link!r}, which links.csv lacks")
    return KinematicsTable(joints=joints, links=links)
