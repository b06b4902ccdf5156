"""The simulator's configuration: physics, the cameras, the grasp rule and the speaker, around the declared world.

Typed models checked on load (positions on the table, positive sizes and speeds); YAML files are read through
`nicol.config.loader`, which turns a failed check into `file:line:col: field: message`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from nicol.hardware.model.camera import (
    EYE_HORIZONTAL_FOV_RAD,
    EYE_SENSOR_RESOLUTION_PX,
    SIM_PRINCIPAL_OFFSET_PX,
    CameraModel,
    EyeModel,
    FisheyeLens,
    PinholeIntrinsics,
)
from nicol.hardware.model.parts import LOOK_AT_TABLE_HEAD_RAD
from nicol.hardware.safety import SpeedCaps
from nicol.hardware.speech import VoiceConfig
from nicol.hardware.world import ObjectConfig, PersonConfig, StrictModel, default_objects, unique_object_names

# The world a scenario declares (objects, the person) lives in `nicol.hardware.world` and the table's extent in
# `nicol.hardware.model.table_plate`; import them from there.


class CameraConfig(StrictModel):
    """A rendered camera: resolution and horizontal field of view."""

    width_px: int = Field(gt=0, le=4096)
    height_px: int = Field(gt=0, le=4096)
    horizontal_fov_rad: float = Field(gt=0, lt=3.1)
    near_m: float = Field(0.05, gt=0)
    far_m: float = Field(6.0, gt=0)


def _eye() -> CameraConfig:
    return CameraConfig(width_px=640, height_px=480, horizontal_fov_rad=EYE_HORIZONTAL_FOV_RAD, near_m=0.03)


class CamerasConfig(StrictModel):
    """The rendered cameras. The eyes' `CameraConfig` is the pinhole view their frames are given in; with
    `eyes: fisheye` that view is rectified from a fisheye frame rendered through the eyes' ideal lens at
    `fisheye_resolution_px` (the lens scaled from the See3CAM's 4096 x 2160), as the real eyes' driver does."""

    eyes: Literal["pinhole", "fisheye"] = Field("pinhole", description="render the eyes as a pinhole or a fisheye")
    fisheye_resolution_px: tuple[int, int] = Field(
        (1024, 540), description="the fisheye frame's size [px] (4096 x 2160 is the real sensor's: slow to render)"
    )
    left_eye: CameraConfig = Field(default_factory=_eye)
    right_eye: CameraConfig = Field(default_factory=_eye)
    table: CameraConfig = Field(
        default_factory=lambda: CameraConfig(width_px=640, height_px=480, horizontal_fov_rad=1.2)
    )
    overview: CameraConfig = Field(
        default_factory=lambda: CameraConfig(width_px=960, height_px=720, horizontal_fov_rad=0.9, near_m=0.1)
    )
    face: CameraConfig = Field(
        default_factory=lambda: CameraConfig(width_px=480, height_px=360, horizontal_fov_rad=0.8, near_m=0.05),
        description="a portrait of the head, from in front of the face (follows the head)",
    )

    @field_validator("fisheye_resolution_px")
    @classmethod
    def _fisheye_size(cls, resolution_px: tuple[int, int]) -> tuple[int, int]:
        width, height = resolution_px
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ValueError("the fisheye frame's width and height must lie within 16..4096 px")
        return resolution_px

    def eye_model(self, eye: str, eyes: EyeModel) -> CameraModel:
        """The simulator's eye as data: exactly where the robot model puts it, through the ideal lens of its mode
        (`eyes`), its frames given in the pinhole view of its `CameraConfig`."""
        config: CameraConfig = getattr(self, eye)
        on_head = eyes.model_pose_on_head(eye)
        size = (config.width_px, config.height_px)
        if self.eyes == "pinhole":
            view = PinholeIntrinsics.from_fov(*size, config.horizontal_fov_rad, SIM_PRINCIPAL_OFFSET_PX)
            return CameraModel(None, size, on_head, view)
        width, height = self.fisheye_resolution_px
        full_width, full_height = EYE_SENSOR_RESOLUTION_PX
        lens = FisheyeLens.ideal(full_width, full_height).scaled(width / full_width, height / full_height)
        return CameraModel.fisheye(lens, (width, height), on_head, size, config.horizontal_fov_rad)


class GraspConfig(StrictModel):
    """The attach rule (see `nicol.hardware.sim.hand`): when the hand holds an object, and how hard before it slips."""

    min_touching_fingers: int = Field(
        2, ge=1, le=4, description="fingers besides the thumb (which must touch too) touching the object to hold it"
    )
    hold_force_n: float = Field(40.0, gt=0, description="largest force the grip resists before the object slips")
    pull_detect_force_n: float = Field(6.0, gt=0, description="force on the held object that counts as a pull")


class SpeakerConfig(StrictModel):
    """The sim speaker: the voice it synthesises with, and where each utterance's WAV file goes."""

    voice: VoiceConfig = Field(default_factory=VoiceConfig)
    wav_dir: Path | None = Field(None, description="folder for one WAV per utterance (say_001.wav, ...); None: none")


class SimConfig(StrictModel):
    """Everything the simulator needs; the defaults give NICOL at its table with the grasp object."""

    timestep_s: float = Field(1.0 / 120.0, gt=0, le=0.02, description="physics and control step [s]")
    solver_iterations: int = Field(20, ge=1, le=200, description="constraint solver sweeps per step (contacts)")
    joint_iterations: int = Field(
        3, ge=1, le=20, description="inner sweeps per solver sweep for motors and grips (non-contact constraints)"
    )
    seed: int = 0
    objects: list[ObjectConfig] = Field(default_factory=default_objects)
    person: PersonConfig = Field(default_factory=PersonConfig)
    cameras: CamerasConfig = Field(default_factory=CamerasConfig)
    speed_caps: SpeedCaps = Field(default_factory=SpeedCaps)
    grasp: GraspConfig = Field(default_factory=GraspConfig)
    speaker: SpeakerConfig = Field(default_factory=SpeakerConfig)
    look_at_table_head_rad: tuple[float, float] = Field(
        LOOK_AT_TABLE_HEAD_RAD, description="head yaw and pitch at start: looking down at the table [rad]"
    )

    @field_validator("objects")
    @classmethod
    def _unique_names(cls, objects: list[ObjectConfig]) -> list[ObjectConfig]:
        return unique_object_names(objects)
