"""The simulator's eyes as the real ones see: fisheye frames rendered from a cube of pinhole renders.

pybullet renders pinhole pictures only. A fisheye frame is put together from five of them, the faces of a cube
around the camera (ahead, right, left, down, up: a lens up to 270 degrees wide needs no face behind), each
rendered with TinyRenderer, stacked into one atlas; one `cv2.remap` takes every fisheye pixel from the face its
ray goes through. The maps follow from the lens alone (`FisheyeLens.directions`), so they are made once per lens
and resolution and shared by every eye with that lens (both eyes of a robot, each robot a process builds:
`cube_fisheye`); a frame costs five renders and one remap. The faces are rendered a little wider than 90 degrees
so that no sample near a face's edge blends in its neighbour in the atlas; pixels outside the lens's field are
black.

The faces' pixel density matches the lens's at its centre (a face's focal length is the lens's), so the fisheye
frame is neither blurred nor aliased where the rectified view takes most of its pixels from.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.errors import ModelError
from nicol.hardware.model.camera import SIM_PRINCIPAL_OFFSET_PX, FisheyeLens, PinholeIntrinsics
from nicol.hardware.sim.world import SimWorld

# The cube's faces in the camera's optical frame (x right, y down, z ahead): each face's view direction and its
# picture's down direction (its right is down x ahead, so every face is a right-handed optical frame too).
CUBE_FACES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),  # ahead
    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # right
    ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # left
    ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),  # down
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),  # up
)
FACE_MARGIN_PX = 2.0  # each face reaches this far past 90 degrees on every side


def _face_axes() -> FloatArray:
    """(faces, 3, 3): each face's right, down and ahead directions (rows) in the camera frame."""
    axes = []
    for ahead, down in CUBE_FACES:
        a, d = np.array(ahead), np.array(down)
        axes.append(np.stack([np.cross(d, a), d, a]))
    return np.asarray(axes, dtype=np.float64)


class CubeFisheye:
    """The maps from a lens's fisheye frame into the atlas of cube faces (made once per lens and resolution)."""

    def __init__(self, lens: FisheyeLens, resolution_px: tuple[int, int], face_px: int | None = None) -> None:
        if lens.field_of_view_rad >= 1.5 * math.pi:
            raise ModelError(f"the cube renders lenses up to 270 degrees wide, not {lens.field_of_view_rad} rad")
        self.lens = lens
        self.resolution_px = resolution_px
        self.face_px = face_px or 2 * math.ceil(max(lens.fx_px, lens.fy_px) + FACE_MARGIN_PX)
        half = self.face_px / 2.0
        face_focal_px = half - FACE_MARGIN_PX
        self.face_intrinsics = PinholeIntrinsics.from_fov(
            self.face_px, self.face_px, 2.0 * math.atan(half / face_focal_px), SIM_PRINCIPAL_OFFSET_PX
        )
        self.face_axes = _face_axes()
        self._first, self._second = self._maps()

    def _maps(self) -> tuple[npt.NDArray[np.int16], npt.NDArray[np.uint16]]:
        width, height = self.resolution_px
        map_x = np.empty((height, width), dtype=np.float32)
        map_y = np.empty((height, width), dtype=np.float32)
        for top in range(0, height, 128):  # in bands of rows: a full 4096 x 2160 frame at once would take gigabytes
            rows = slice(top, min(height, top + 128))
            map_x[rows], map_y[rows] = self._band(np.arange(rows.start, rows.stop, dtype=np.float64), width)
        first, second = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
        maps = np.asarray(first, dtype=np.int16), np.asarray(second, dtype=np.uint16)
        for shared in maps:  # `cube_fisheye` hands one set of maps to every renderer of the lens
            shared.setflags(write=False)
        return maps

    def _band(self, rows: FloatArray, width: int) -> tuple[FloatArray, FloatArray]:
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), rows)
        rays = self.lens.directions(u, v)  # (rows, width, 3), NaN beyond the field
        seen = ~np.isnan(rays[..., 0])
        rays[~seen] = (0.0, 0.0, 1.0)
        local = np.einsum("fij,hwj->fhwi", self.face_axes, rays)  # each ray in each face's frame
        face = np.argmax(local[..., 2], axis=0)
        chosen = np.take_along_axis(local, face[None, ..., None], axis=0)[0]
        intrinsics = self.face_intrinsics.opencv_matrix()
        x = intrinsics[0, 0] * chosen[..., 0] / chosen[..., 2] + intrinsics[0, 2]
        y = intrinsics[1, 1] * chosen[..., 1] / chosen[..., 2] + intrinsics[1, 2]
        inside = seen & (x >= 0) & (x <= self.face_px - 1) & (y >= 0) & (y <= self.face_px - 1)
        return np.where(inside, x, -10.0), np.where(inside, y + face * self.face_px, -10.0)

    def fisheye(self, atlas: UInt8Array) -> UInt8Array:
        """The fisheye frame from the faces' pictures stacked top to bottom in `CUBE_FACES` order."""
        frame = cv2.remap(atlas, self._first, self._second, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return np.asarray(frame, dtype=np.uint8)


@functools.lru_cache(maxsize=8)
def cube_fisheye(lens: FisheyeLens, resolution_px: tuple[int, int], face_px: int | None = None) -> CubeFisheye:
    """The maps of a lens at a resolution, made once per process (a 1024 x 540 frame's take a quarter of a second)."""
    return CubeFisheye(lens, resolution_px, face_px)


class FisheyeRenderer:
    """Renders a world's fisheye frames through one lens, from wherever the camera is (a pose per frame)."""

    def __init__(
        self,
        world: SimWorld,
        lens: FisheyeLens,
        resolution_px: tuple[int, int],
        near_m: float = 0.03,
        far_m: float = 6.0,
        face_px: int | None = None,
    ) -> None:
        self.world = world
        self.cube = cube_fisheye(lens, resolution_px, face_px)
        size = self.cube.face_px
        self._projection = world.client.computeProjectionMatrixFOV(
            math.degrees(self.cube.face_intrinsics.vertical_fov_rad), 1.0, near_m, far_m
        )
        self._atlas = np.empty((len(CUBE_FACES) * size, size, 3), dtype=np.uint8)

    def render(self, camera_pose: FloatArray) -> UInt8Array:
        """The fisheye frame of a camera whose optical frame (x right, y down, z ahead) has this 4x4 world pose."""
        self.world.prepare_render()
        position, rotation = camera_pose[:3, 3], camera_pose[:3, :3]
        size = self.cube.face_px
        for index, axes in enumerate(self.cube.face_axes):
            down, ahead = rotation @ axes[1], rotation @ axes[2]
            view = self.world.client.computeViewMatrix(position.tolist(), (position + ahead).tolist(), (-down).tolist())
            _, _, rgba, _, _ = self.world.client.getCameraImage(
                size,
                size,
                view,
                self._projection,
                renderer=pybullet.ER_TINY_RENDERER,
                flags=pybullet.ER_NO_SEGMENTATION_MASK,
            )
            pixels = np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)
            self._atlas[index * size : (index + 1) * size] = pixels[:, :, :3]
        return self.cube.fisheye(self._atlas)


def render_fisheye(
    world: SimWorld,
    camera_pose: FloatArray,
    lens: FisheyeLens,
    resolution_px: tuple[int, int],
    near_m: float = 0.03,
    far_m: float = 6.0,
) -> UInt8Array:
    """One fisheye frame of the world from a camera pose (4x4, optical frame); for many, keep a `FisheyeRenderer`
    (its maps are made once)."""
    return FisheyeRenderer(world, lens, resolution_px, near_m, far_m).render(camera_pose)
