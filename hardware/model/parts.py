"""Names of NICOL's parts in the model: which joints and frames make an arm, a hand and the head."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

Side = Literal["right", "left"]
SIDES: tuple[Side, Side] = ("right", "left")
ARM_JOINT_COUNT = 8


def side_prefix(side: Side) -> str:
    return "r_" if side == "right" else "l_"


def arm_joint_names(side: Side) -> list[str]:
    """joint1..joint8 of one arm; 7 and 8 are the RH8D wrist."""
    return [f"{side_prefix(side)}joint{index}" for index in range(1, ARM_JOINT_COUNT + 1)]


# The two arms are one design mounted turned against each other: the left arm takes the mirror image of the right
# arm's hand in the robot's x-z plane (y -> -y: the wrist, palm and tool frame) when joints 1, 4, 6 and 7
# turn the other way (home: joint1 at +1.57 and -1.57).
LEFT_MIRROR_JOINT_SIGNS: tuple[float, ...] = (-1.0, 1.0, 1.0, -1.0, 1.0, -1.0, -1.0, 1.0)


def mirrored_arm_rad(joints_rad: Sequence[float]) -> tuple[float, ...]:
    """The other arm's joint values that put its hand at the mirror image of this one's (the same either way)."""
    return tuple(sign * value for sign, value in zip(LEFT_MIRROR_JOINT_SIGNS, joints_rad, strict=True))


def arm_tool_frame(side: Side) -> str:
    """The end-effector frame at the base of the ring finger, the one IK targets."""
    return f"{side_prefix(side)}tool0"


def arm_base_frame(side: Side) -> str:
    """The arm's mounting frame on the torso (the OpenManipulator-P base)."""
    return f"{side_prefix(side)}link1"


# The RH8D's five actuated degrees of freedom and the model joints each one bends (tendon coupled).
HAND_DOF_NAMES: tuple[str, ...] = ("thumb_abduction", "thumb_flexion", "index", "middle", "ring_little")
_HAND_DOF_JOINT_SUFFIXES: dict[str, tuple[str, ...]] = {
    "thumb_abduction": ("T0",),
    "thumb_flexion": ("T1", "T2", "T3"),
    "index": ("I1", "I2", "I3"),
    "middle": ("M1", "M2", "M3"),
    "ring_little": ("R1", "R2", "R3", "L1", "L2", "L3"),
}


# The RH8D's DoF values, as the NICOL API takes them: -pi open, +pi closed, on every backend.
HAND_OPEN_RAD = -math.pi
HAND_CLOSED_RAD = math.pi
# How far of its range the thumb's abduction swings across the palm when the hand closes fully (0.6 of 0..pi/2 of
# joint T0): the share the contact grasp was built on (thumb and two fingers on the paper's cylinder); every backend
# closes the same way.
THUMB_ABDUCTION_CLOSE_SHARE = 0.6


def hand_dof_joints(side: Side) -> dict[str, tuple[str, ...]]:
    """For each actuated DoF, the model joints it drives."""
    prefix = side_prefix(side)
    return {
        dof: tuple(f"{prefix}joint{suffix}" for suffix in suffixes)
        for dof, suffixes in _HAND_DOF_JOINT_SUFFIXES.items()
    }


def hand_joint_names(side: Side) -> list[str]:
    return [joint for joints in hand_dof_joints(side).values() for joint in joints]


HEAD_JOINTS: tuple[str, str] = ("joint_head_z", "joint_head_y")  # yaw, pitch (positive pitch looks down)
# Where NICOL starts on every backend: arms at home (hands open), the head looking down at the table [rad].
HOME_ARM_RAD: dict[Side, tuple[float, ...]] = {
    "right": (1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "left": (-1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
}
LOOK_AT_TABLE_HEAD_RAD: tuple[float, float] = (0.0, 0.9)  # yaw, pitch
GAZE_FRAMES: tuple[str, str] = ("head_tool0_link", "head_tool1_link")  # the gaze ray runs from the first to the second
EYE_CAMERA_FRAMES: dict[str, str] = {"left_eye": "left_eye_cam", "right_eye": "right_eye_cam"}
TABLE_CAMERA_FRAME = "realsense_color_optical_frame"
FACE_DISPLAY_LINK = "face_display_link"  # an addition to the reference model: the LED panel behind the head shell
