"""Rendering a randomised eye-camera picture of the grasp object on the simulated table.

One `VisionScene` owns a simulated robot (the sim's public API only: `SimRobot`, `SimWorld.move_object`,
`reset_joints`, `frame_pose` and its pybullet client) and renders the left eye the way `SimCamera` does, with what a
real deployment varies drawn from a seeded generator: the lighting, the head pose around the look-at-table pose,
a small camera pose error, and shades of the object's two colours.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.model.camera import PinholeIntrinsics
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HEAD_JOINTS
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import grasp_object
from nicol.skills.vision.detector import downsample

__all__ = ["SMALL_IMAGE_SIZE_PX", "Randomisation", "SceneDraw", "VisionScene", "downsample", "draw_scene"]


EYE_CAMERA = "left_eye"
OBJECT_NAME = "grasp_object"
SMALL_IMAGE_SIZE_PX = (96, 64)  # width, height: the paper's CNN input
# The paper's workspace: the right half of the table, 100 x 100 cm (x 0..1 m, y -1..0 m), kept one object radius
# clear of the table's edges so the object stands on the table.
AREA_X_M = (0.03, 0.97)
AREA_Y_M = (-0.97, 0.0)
OBJECT_MID_HEIGHT_Z_M = TABLE_TOP_Z_M + 0.07


@dataclass(frozen=True)
class Randomisation:
    """How much each sample varies; `none()` keeps the look-at-table pose, default light strengths and colours.

    The head and camera noise stand for servo repeatability (an MX-64 step is 0.0015 rad) and a small calibration
    error, not for a different viewpoint: the image -> table mapping assumes the look-at-table pose.
    """

    head_noise_rad: float = 0.002  # uniform +- on yaw and pitch
    camera_position_noise_m: float = 0.001  # uniform +- per axis
    camera_rotation_noise_rad: float = 0.001  # normal std per axis
    ambient: tuple[float, float] = (0.45, 0.75)
    diffuse: tuple[float, float] = (0.2, 0.5)
    specular: tuple[float, float] = (0.0, 0.1)
    light_colour_spread: float = 0.1  # each channel in 1 - spread .. 1
    colour_shade: float = 0.08  # each object colour channel +- this

    @classmethod
    def none(cls) -> Randomisation:
        return cls(0.0, 0.0, 0.0, (0.6, 0.6), (0.35, 0.35), (0.05, 0.05), 0.0, 0.0)

    @classmethod
    def fixed_camera(cls) -> Randomisation:
        """The paper's condition: light and colours vary, the camera always sits exactly in the look-at-table pose."""
        return cls(head_noise_rad=0.0, camera_position_noise_m=0.0, camera_rotation_noise_rad=0.0)

    @classmethod
    def preset(cls, name: str) -> Randomisation:
        presets: dict[str, Callable[[], Randomisation]] = {"deployment": cls, "fixed-camera": cls.fixed_camera}
        if name not in presets:
            raise ValueError(f"unknown randomisation {name!r}; choose {' or '.join(presets)}")
        return presets[name]()


@dataclass(frozen=True)
class SceneDraw:
    """Everything one picture was made from (stored with each sample, so a sample can be rendered again)."""

    table_xy_m: tuple[float, float]
    head_rad: tuple[float, float]
    camera_offset_m: tuple[float, float, float]
    camera_rotation_rad: tuple[float, float, float]
    light_direction: tuple[float, float, float]
    light_colour: tuple[float, float, float]
    light_coefficients: tuple[float, float, float]  # ambient, diffuse, specular
    top_colour_rgb: tuple[float, float, float]
    bottom_colour_rgb: tuple[float, float, float]

    def as_row(self) -> FloatArray:
        return np.array(
            [
                *self.table_xy_m,
                *self.head_rad,
                *self.camera_offset_m,
                *self.camera_rotation_rad,
                *self.light_direction,
                *self.light_colour,
                *self.light_coefficients,
                *self.top_colour_rgb,
                *self.bottom_colour_rgb,
            ]
        )


SCENE_ROW_FIELDS = [
    "x_m",
    "y_m",
    "head_yaw_rad",
    "head_pitch_rad",
    "cam_dx_m",
    "cam_dy_m",
    "cam_dz_m",
    "cam_rx_rad",
    "cam_ry_rad",
    "cam_rz_rad",
    "light_dx",
    "light_dy",
    "light_dz",
    "light_r",
    "light_g",
    "light_b",
    "ambient",
    "diffuse",
    "specular",
    "top_r",
    "top_g",
    "top_b",
    "bottom_r",
    "bottom_g",
    "bottom_b",
]


def draw_position(rng: np.random.Generator) -> tuple[float, float]:
    """A uniform table position in the paper's area."""
    return float(rng.uniform(*AREA_X_M)), float(rng.uniform(*AREA_Y_M))


def draw_scene(rng: np.random.Generator, randomisation: Randomisation, base: SimConfig) -> SceneDraw:
    r = randomisation
    x, y = draw_position(rng)
    yaw0, pitch0 = base.look_at_table_head_rad
    head = (yaw0 + rng.uniform(-1, 1) * r.head_noise_rad, pitch0 + rng.uniform(-1, 1) * r.head_noise_rad)
    offset = tuple(float(v) for v in rng.uniform(-1, 1, 3) * r.camera_position_noise_m)
    rotation = tuple(float(v) for v in rng.normal(0.0, 1.0, 3) * r.camera_rotation_noise_rad)
    # A light from above, anywhere in a cone of 60 degrees around the vertical.
    azimuth = rng.uniform(0.0, 2 * math.pi)
    tilt = rng.uniform(0.0, math.radians(60.0))
    direction = (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt))
    light = tuple(float(v) for v in 1.0 - rng.uniform(0.0, 1.0, 3) * r.light_colour_spread)
    coefficients = (float(rng.uniform(*r.ambient)), float(rng.uniform(*r.diffuse)), float(rng.uniform(*r.specular)))
    default = grasp_object()

    def shade(colour: tuple[float, float, float]) -> tuple[float, float, float]:
        shaded = np.clip(np.asarray(colour) + rng.uniform(-1, 1, 3) * r.colour_shade, 0.0, 1.0)
        return float(shaded[0]), float(shaded[1]), float(shaded[2])

    return SceneDraw(
        (x, y),
        (float(head[0]), float(head[1])),
        (offset[0], offset[1], offset[2]),
        (rotation[0], rotation[1], rotation[2]),
        direction,
        (light[0], light[1], light[2]),
        coefficients,
        shade(default.top_colour_rgb),
        shade(default.bottom_colour_rgb),
    )


def _axis_angle_matrix(rotation_vector: npt.ArrayLike) -> FloatArray:
    vector = np.asarray(rotation_vector, dtype=float)
    matrix, _ = cv2.Rodrigues(vector.reshape(3, 1))
    return np.asarray(matrix, dtype=float)


class VisionScene:
    """NICOL at the table with the grasp object, rendering left-eye pictures of randomised scenes."""

    def __init__(self, config: SimConfig | None = None) -> None:
        base = config or SimConfig()
        objects = [item for item in base.objects if item.name != OBJECT_NAME]
        self.config = base.model_copy(update={"objects": [grasp_object(), *objects]})
        self.robot = SimRobot(self.config)
        self.robot.connect()
        world = self.robot.world
        camera = self.config.cameras.left_eye
        self.frame_size_px = (camera.width_px, camera.height_px)
        intrinsics = PinholeIntrinsics.from_fov(camera.width_px, camera.height_px, camera.horizontal_fov_rad)
        self._projection = world.client.computeProjectionMatrixFOV(
            math.degrees(intrinsics.vertical_fov_rad), camera.width_px / camera.height_px, camera.near_m, camera.far_m
        )
        world.prepare_render()

    def close(self) -> None:
        self.robot.disconnect()

    def place_object(self, table_xy_m: tuple[float, float] | None) -> None:
        """Put the object at a table position; None takes it off the table (out of every camera's sight)."""
        world = self.robot.world
        if table_xy_m is None:
            body = world.get_object(OBJECT_NAME).body
            world.client.resetBasePositionAndOrientation(body, [0.0, 0.0, -5.0], [0.0, 0.0, 0.0, 1.0])
        else:
            world.move_object(OBJECT_NAME, table_xy_m)

    def _recolour(self, draw: SceneDraw) -> None:
        """The object again with this draw's shades (through its configuration, as the simulator builds it)."""
        world = self.robot.world
        current = world.get_object(OBJECT_NAME).config
        if (current.top_colour_rgb, current.bottom_colour_rgb) == (draw.top_colour_rgb, draw.bottom_colour_rgb):
            return
        shaded = current.model_copy(
            update={"top_colour_rgb": draw.top_colour_rgb, "bottom_colour_rgb": draw.bottom_colour_rgb}
        )
        world.remove_object(OBJECT_NAME)
        world.add_object(shaded)

    def camera_pose(self, draw: SceneDraw) -> tuple[FloatArray, FloatArray]:
        """Where the eye camera is in this draw (world position [m], rotation: x right, y down, z ahead)."""
        self.robot.world.reset_joints(dict(zip(HEAD_JOINTS, draw.head_rad, strict=True)))
        pose = self.robot.world.frame_pose(EYE_CAMERA_FRAMES[EYE_CAMERA])
        rotation = pose.rotation @ _axis_angle_matrix(draw.camera_rotation_rad)
        return pose.position_m + np.asarray(draw.camera_offset_m), rotation

    def render(self, draw: SceneDraw, *, with_object: bool = True) -> UInt8Array:
        """The full-resolution left-eye frame (RGB) of one drawn scene."""
        world = self.robot.world
        client = world.client
        self._recolour(draw)
        self.place_object(draw.table_xy_m if with_object else None)
        eye_m, rotation = self.camera_pose(draw)
        ahead, down = rotation[:, 2], rotation[:, 1]
        view = client.computeViewMatrix(eye_m.tolist(), (eye_m + ahead).tolist(), (-down).tolist())
        width, height = self.frame_size_px
        ambient, diffuse, specular = draw.light_coefficients
        world.prepare_render()
        _, _, rgba, _, _ = client.getCameraImage(
            width,
            height,
            view,
            self._projection,
            lightDirection=list(draw.light_direction),
            lightColor=list(draw.light_colour),
            lightAmbientCoeff=ambient,
            lightDiffuseCoeff=diffuse,
            lightSpecularCoeff=specular,
            renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        pixels = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        return np.ascontiguousarray(pixels[:, :, :3])
