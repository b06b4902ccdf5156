"""Simple collision and visual geometry for every link, sized from the kinematics table.

The reference model's arm and hand meshes are not public, so each such link becomes a cylinder from its origin to
its child joint (the bone between two joints), and the palm a box spanning the finger roots. Links the table gives
a primitive for keep it. Colours follow the real robot: dark-grey arms, black RH8D hands, a pale head shell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nicol.hardware.model.parts import FACE_DISPLAY_LINK
from nicol.hardware.model.table import JointSpec, KinematicsTable, LinkSpec

Rgba = tuple[float, float, float, float]

COLOURS: dict[str, Rgba] = {
    "frame": (0.72, 0.74, 0.78, 1.0),  # aluminium profiles
    "plate": (0.93, 0.91, 0.86, 1.0),  # the pale table top
    "arm_dark": (0.22, 0.23, 0.25, 1.0),
    "arm_light": (0.55, 0.57, 0.60, 1.0),
    "hand": (0.08, 0.08, 0.09, 1.0),
    "shell": (0.96, 0.95, 0.92, 1.0),  # NICO's white head shell
    "neck": (0.30, 0.30, 0.32, 1.0),
    "eye": (0.02, 0.02, 0.03, 1.0),
    "camera": (0.15, 0.15, 0.17, 1.0),
    "display": (0.93, 0.90, 0.84, 1.0),
}


@dataclass(frozen=True)
class Shape:
    """One primitive in a link frame; `collides` false means it is drawn only."""

    kind: str  # "box", "cylinder" or "sphere"
    size: tuple[float, ...]  # box: x y z; cylinder: radius length; sphere: radius
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]
    colour: str
    collides: bool = True
    drawn: bool = True


ARM_BONE_RADIUS_M = {"link3": 0.042, "link4": 0.038, "link6": 0.032, "forearm": 0.034}
FINGER_RADIUS_M = 0.0085
FACE_DISPLAY_SIZE_M = (0.002, 0.13, 0.14)  # the LED panel: thin, as wide as the face, brows to chin
FACE_DISPLAY_XYZ_M = (0.108, 0.0, 0.1)  # on face_link, just in front of the shell, centred on the eyes
PALM_SIZE_M = (0.030, 0.088, 0.086)  # thickness, length toward the fingers, width across the four fingers


def _rpy_aligning_z_to(direction: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw of a frame whose z axis points along `direction` (URDF cylinders lie along z)."""
    x, y, z = direction / np.linalg.norm(direction)
    pitch = math.atan2(math.hypot(x, y), z)
    yaw = math.atan2(y, x)
    return (0.0, pitch, yaw)


def _bone(child_joint: JointSpec, radius_m: float, colour: str) -> Shape:
    """A cylinder from the link origin to the child joint's origin."""
    end = np.array(child_joint.xyz_m)
    length = float(np.linalg.norm(end))
    centre = end / 2.0
    return Shape(
        "cylinder",
        (radius_m, length),
        (float(centre[0]), float(centre[1]), float(centre[2])),
        _rpy_aligning_z_to(end),
        colour,
    )


def _moving_child(table: KinematicsTable, link: str) -> JointSpec | None:
    for joint in table.children_of(link):
        if joint.is_revolute:
            return joint
    return None


def _from_table(spec: LinkSpec, colour: str, collides: bool = True) -> list[Shape]:
    collision = spec.collision
    if collision is None:
        return []
    return [Shape(collision.shape, collision.size, collision.xyz_m, collision.rpy_rad, colour, collides)]


def _arm_link_shapes(table: KinematicsTable, spec: LinkSpec, suffix: str) -> list[Shape]:
    if suffix in ("link1", "link2", "link5"):
        return _from_table(spec, "arm_light" if suffix != "link2" else "arm_dark")
    child = _moving_child(table, spec.name)
    if suffix in ARM_BONE_RADIUS_M and child is not None:
        colour = "arm_dark" if suffix in ("link3", "link6") else "arm_light"
        shapes = [_bone(child, ARM_BONE_RADIUS_M[suffix], colour)]
        if suffix == "forearm":  # the RH8D's wrist housing at the end of the forearm
            shapes.append(Shape("cylinder", (0.036, 0.05), (0.0, 0.0, 0.16), (0.0, 0.0, 0.0), "hand"))
        return shapes
    if suffix == "palm_axis":
        return [Shape("sphere", (0.022,), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "hand", collides=False)]
    if suffix == "palm":
        thickness, length, width = PALM_SIZE_M
        return [Shape("box", (thickness, length, width), (-0.004, length / 2.0, 0.0), (0.0, 0.0, 0.0), "hand")]
    return []


def _finger_shapes(table: KinematicsTable, spec: LinkSpec) -> list[Shape]:
    """Phalanges run along the link's -y axis to the next joint (or to the bumper for the tip)."""
    children = table.children_of(spec.name)
    if not children:
        return []
    end = np.array(children[0].xyz_m)
    if float(np.linalg.norm(end)) < 1e-6:
        return []
    return [_bone(children[0], FINGER_RADIUS_M if "tip" not in spec.name else FINGER_RADIUS_M * 0.9, "hand")]


_FINGER_LINK_WORDS = ("proximal", "middle", "tip")


def link_shapes(table: KinematicsTable, link: str) -> list[Shape]:
    """Every primitive drawn for `link`, with whether it takes part in collisions."""
    if link == FACE_DISPLAY_LINK:
        return [Shape("box", FACE_DISPLAY_SIZE_M, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "display", collides=False)]
    spec = table.links[link]
    name = spec.name
    if name in ("r_thumb_base", "l_thumb_base"):
        return [Shape("sphere", (0.012,), (0.0, 0.0, 0.02), (0.0, 0.0, 0.0), "hand", collides=False)]
    if name[:2] in ("r_", "l_") and any(word in name for word in _FINGER_LINK_WORDS):
        return _finger_shapes(table, spec)
    if name[:2] in ("r_", "l_") and "bumper" not in name:
        return _arm_link_shapes(table, spec, name[2:])
    if name.endswith("_collision_link") and name not in ("chest_collision_link",):
        return _from_table(spec, "frame")
    if name == "plate_link":
        return _from_table(spec, "plate")
    if name == "base_link":
        post = _from_table(spec, "frame")
        torso = Shape("box", (0.11, 0.17, 0.2), (-0.035, 0.0, 0.32), (0.0, 0.0, 0.0), "arm_dark", collides=False)
        return [*post, torso]
    if name == "chest_collision_link":
        return _from_table(spec, "arm_dark")
    if name == "neck_link":
        return _from_table(spec, "neck")
    if name == "tilt_link":
        return _from_table(spec, "neck")
    if name == "face_link":
        # The shell is drawn a little smaller than its collision cylinder so the eye cameras look out of it.
        shell = Shape("cylinder", (0.105, 0.2), (0.0, 0.0, 0.1), (0.0, 0.0, 0.0), "shell", collides=False)
        collision = [
            Shape(s.kind, s.size, s.xyz_m, s.rpy_rad, s.colour, collides=True, drawn=False)
            for s in _from_table(spec, "shell")
        ]
        return [shell, *collision]
    if name in ("left_eye_link", "right_eye_link"):
        return [Shape("sphere", (0.011,), (-0.004, 0.0, 0.0), (0.0, 0.0, 0.0), "eye", collides=False)]
    if name == "realsense_link":
        return _from_table(spec, "camera", collides=False)
    if name == "camera_holder_link":
        return [Shape("box", (0.03, 0.05, 0.05), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "frame", collides=False)]
    return []
