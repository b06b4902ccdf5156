"""The pinhole camera model of NICOL's cameras: intrinsics, a posed view (projection and rays), the eyes' poses.

One model for every reader of a frame: `locate` (described objects), the camera human sensor (a face's box to a
world point), the simulator's and the lab's renderers (the vertical field of view they render with). The
intrinsics are a small value (resolution, focal lengths and principal point [px]), built today from a horizontal
field of view; an eye's pose comes from the head's joint angles through the eye frame's forward kinematics.

The model is a pinhole: an eye camera's fisheye frame must be rectified first (the intrinsics are those of the
rectified image).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import ModelError
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HEAD_JOINTS
from nicol.hardware.model.table import KinematicsTable, load_table

# NICOL's eye cameras: the horizontal field of view of the rectified image the real eyes give, and the one the
# simulator renders the eyes with (as NICOL's Gazebo model does).
EYE_HORIZONTAL_FOV_RAD = 2.5
# Where the principal point lies from the frame's middle [px, right and down]: the simulator's renderer (an OpenGL
# grid, rows counted from the bottom) puts it half a pixel right and up; a real eye gives it from its calibration.
SIM_PRINCIPAL_OFFSET_PX = (0.5, -0.5)


@dataclass(frozen=True)
class PinholeIntrinsics:
    """A pinhole image: its resolution, focal lengths and principal point [px] (pixel centres at +0.5)."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    @classmethod
    def from_fov(
        cls,
        width_px: int,
        height_px: int,
        horizontal_fov_rad: float,
        principal_offset_px: tuple[float, float] = (0.0, 0.0),
    ) -> PinholeIntrinsics:
        """Square pixels, the principal point `principal_offset_px` from the image's middle."""
        if width_px <= 0 or height_px <= 0:
            raise ModelError(f"a camera image needs a positive size, got {width_px}x{height_px} px")
        if not 0.0 < horizontal_fov_rad < math.pi:
            raise ModelError(
                f"a pinhole camera's horizontal field of view lies in (0, pi) rad, got {horizontal_fov_rad}"
            )
        focal_px = (width_px / 2.0) / math.tan(horizontal_fov_rad / 2.0)
        dx, dy = principal_offset_px
        return cls(width_px, height_px, focal_px, focal_px, width_px / 2.0 + dx, height_px / 2.0 + dy)

    @property
    def horizontal_fov_rad(self) -> float:
        return 2.0 * math.atan((self.width_px / 2.0) / self.fx_px)

    @property
    def vertical_fov_rad(self) -> float:
        """What a renderer's projection (OpenGL's, pybullet's) is given."""
        return 2.0 * math.atan((self.height_px / 2.0) / self.fy_px)

    def directions(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """Camera-frame directions (N, 3) through pixel coordinates, scaled to depth 1 (z = 1)."""
        return np.stack(
            [(u_px - self.cx_px) / self.fx_px, (v_px - self.cy_px) / self.fy_px, np.ones_like(u_px)], axis=-1
        )

    def pixels(self, local_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2) of camera-frame points (N, 3); points behind the camera get NaN."""
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(local_m[:, 2] > 1e-6, local_m[:, 2], np.nan)
            u = self.fx_px * local_m[:, 0] / z + self.cx_px
            v = self.fy_px * local_m[:, 1] / z + self.cy_px
        return np.stack([u, v], axis=-1)


@dataclass(frozen=True)
class CameraView:
    """A camera where it is: its intrinsics and its optical frame's world pose (position [m]; rotation, columns
    the frame's x right, y down, z ahead in the image)."""

    intrinsics: PinholeIntrinsics
    position_m: FloatArray
    rotation: FloatArray

    @classmethod
    def from_pose(cls, intrinsics: PinholeIntrinsics, pose: FloatArray) -> CameraView:
        """From the optical frame's 4x4 world pose."""
        return cls(intrinsics, np.array(pose[:3, 3], dtype=np.float64), np.array(pose[:3, :3], dtype=np.float64))

    @property
    def width_px(self) -> int:
        return self.intrinsics.width_px

    @property
    def height_px(self) -> int:
        return self.intrinsics.height_px

    @property
    def focal_px(self) -> float:
        """The horizontal focal length: what an object's width in pixels is measured with."""
        return self.intrinsics.fx_px

    def rays(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """World directions (N, 3) of the rays through pixel coordinates, scaled to depth 1 along the optical axis."""
        return np.asarray(self.intrinsics.directions(u_px, v_px) @ self.rotation.T, dtype=np.float64)

    def unproject(self, u_px: FloatArray, v_px: FloatArray, depth_m: FloatArray | float) -> FloatArray:
        """World points (N, 3) seen at pixel coordinates, `depth_m` ahead along the optical axis."""
        depth = np.asarray(depth_m, dtype=np.float64).reshape(-1, 1)
        return np.asarray(self.position_m + depth * self.rays(u_px, v_px), dtype=np.float64)

    def project(self, points_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2) of world points; points behind the camera get NaN."""
        return self.intrinsics.pixels((np.atleast_2d(points_m) - self.position_m) @ self.rotation)


class EyeModel:
    """The eye cameras' poses from the head joints (forward kinematics of the kinematics table)."""

    def __init__(self, table: KinematicsTable | None = None) -> None:
        table = table or load_table()
        self._chains = {eye: ChainFK(frame, table) for eye, frame in EYE_CAMERA_FRAMES.items()}
        for eye, chain in self._chains.items():
            if tuple(chain.joint_names) != HEAD_JOINTS:
                raise ModelError(f"the {eye} frame should hang on {HEAD_JOINTS}, not {chain.joint_names}")

    def pose(self, eye: str, head_rad: Sequence[float] | FloatArray) -> FloatArray:
        """The eye's optical frame (4x4, world) at the head's angles (yaw, pitch)."""
        chain = self._chains.get(eye)
        if chain is None:
            raise ModelError(f"{eye!r} is not an eye camera; choose {', '.join(self._chains)}")
        return chain.forward(np.asarray(head_rad, dtype=np.float64))

    def view(self, eye: str, head_rad: Sequence[float] | FloatArray, intrinsics: PinholeIntrinsics) -> CameraView:
        return CameraView.from_pose(intrinsics, self.pose(eye, head_rad))


def frame_intrinsics(
    camera: object, width_px: int, height_px: int, horizontal_fov_rad: float | None = None
) -> PinholeIntrinsics:
    """The pinhole model of a frame a camera gave, for every reader of its frames (`locate`, the human sensor).

    The horizontal field of view: `horizontal_fov_rad` where the reader's configuration gives it, else the camera's
    configuration's where it has one (a simulated camera), else NICOL's eye. The principal point: where the
    simulator's renderer puts it (a real eye's calibration would give its own)."""
    if horizontal_fov_rad is None:
        config = getattr(camera, "config", None)
        value = getattr(config, "horizontal_fov_rad", None)
        horizontal_fov_rad = float(value) if isinstance(value, int | float) else EYE_HORIZONTAL_FOV_RAD
    return PinholeIntrinsics.from_fov(width_px, height_px, horizontal_fov_rad, SIM_PRINCIPAL_OFFSET_PX)
