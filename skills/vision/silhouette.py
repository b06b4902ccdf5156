"""The declared shape's silhouette in a view: what share of each pixel each colour part covers, ray-cast.

The shape (a cylinder or a turned box standing on the table) is ray-cast along supersampled rays through a pixel
window, so the predicted centroids move smoothly as the shape moves on the table. The ray casting is most of a
search's time, so it is compiled by numba (cached on disk: compiled once, then loaded).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numba
import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.camera import CameraView
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.skills.vision.looks import ObjectLooks

Function = TypeVar("Function", bound=Callable[..., Any])

SUPERSAMPLE = 2  # rays per pixel side when the shape is ray-cast


def _compiled(function: Function) -> Function:
    """numba, cached on disk (compiled once, then loaded); numpy's error model: a ray parallel to a face divides by
    zero to an infinity, as in numpy."""
    return cast(Function, numba.njit(cache=True, nogil=True, error_model="numpy")(function))


@_compiled
def hit_height(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, shape: Any) -> float:
    """Height above the table where one ray from (ox, oy, oz) first meets the object, NaN where it misses.

    `shape`: (0 cylinder / 1 box, x, y, height, radius, half size x, half size y, cos yaw, sin yaw)."""
    kind, x_m, y_m, height_m, radius_m, half_x, half_y, cos_yaw, sin_yaw = shape
    top = TABLE_TOP_Z_M + height_m
    best = math.inf
    if kind == 0.0:
        px, py = ox - x_m, oy - y_m
        a = dx * dx + dy * dy
        bq = 2.0 * (px * dx + py * dy)
        c = px * px + py * py - radius_m * radius_m
        disc = bq * bq - 4.0 * a * c
        if disc >= 0.0 and a > 0.0:
            t_side = (-bq - math.sqrt(disc)) / (2.0 * a)
            z_side = oz + t_side * dz
            if t_side > 0.0 and TABLE_TOP_Z_M <= z_side <= top:
                best = t_side
        if dz != 0.0:
            t_cap = (top - oz) / dz
            cx, cy = px + t_cap * dx, py + t_cap * dy
            if t_cap > 0.0 and cx * cx + cy * cy <= radius_m * radius_m and t_cap < best:
                best = t_cap
    else:
        rx, ry, rz = ox - x_m, oy - y_m, oz - (TABLE_TOP_Z_M + height_m / 2.0)
        local_o = (cos_yaw * rx + sin_yaw * ry, -sin_yaw * rx + cos_yaw * ry, rz)
        local_d = (cos_yaw * dx + sin_yaw * dy, -sin_yaw * dx + cos_yaw * dy, dz)
        halves = (half_x, half_y, height_m / 2.0)
        t_near, t_far = -math.inf, math.inf
        for axis in range(3):
            o, d, half = local_o[axis], local_d[axis], halves[axis]
            if d == 0.0:
                if abs(o) > half:
                    return math.nan  # parallel to this slab and outside it
                continue
            t1, t2 = (-half - o) / d, (half - o) / d
            t_near = max(t_near, min(t1, t2))
            t_far = min(t_far, max(t1, t2))
        if t_near <= t_far and t_near > 0.0:
            best = t_near
    if best == math.inf:
        return math.nan
    return oz + best * dz - TABLE_TOP_Z_M


@_compiled
def cover_shares(
    rays: Any, origin: Any, shape: Any, part_low: Any, part_high: Any, width: int, supersample: int, out: Any
) -> None:
    """Per colour part, the share (0..1) of each window pixel the part covers, into out (parts, pixels): the shape
    ray-cast along every supersampled ray (rows of `rays`: the window's sub-pixel grid, row by row)."""
    out[:] = 0.0
    sub_width = width * supersample
    weight = 1.0 / (supersample * supersample)
    ox, oy, oz = origin[0], origin[1], origin[2]
    for index in range(rays.shape[0]):
        z = hit_height(ox, oy, oz, rays[index, 0], rays[index, 1], rays[index, 2], shape)
        if math.isnan(z):
            continue
        pixel = (index // sub_width // supersample) * width + (index % sub_width) // supersample
        for part in range(part_low.shape[0]):
            if part_low[part] - 1e-9 <= z <= part_high[part] + 1e-9:
                out[part, pixel] += weight


def warm_up_ray_casting() -> None:
    """Run the ray casting once on one ray: numba compiles it (or loads it) on its first call."""
    cylinder = ObjectLooks("warm-up", "cylinder", 0.1, radius_m=0.03)
    shares = np.empty((1, 1))
    rays = np.array([[0.0, 0.0, -1.0]])
    cover_shares(
        rays,
        np.array([0.5, 0.0, 1.5]),
        shape_parameters(cylinder, np.array([0.5, 0.0])),
        np.zeros(1),
        np.ones(1),
        1,
        1,
        shares,
    )


def shape_parameters(looks: ObjectLooks, xy_m: FloatArray) -> tuple[float, ...]:
    """The object's shape at a table position, as `hit_height` takes it."""
    kind = 0.0 if looks.shape == "cylinder" else 1.0
    half_x, half_y = looks.size_m[0] / 2.0, looks.size_m[1] / 2.0
    cos_yaw, sin_yaw = math.cos(looks.yaw_rad), math.sin(looks.yaw_rad)
    return (kind, float(xy_m[0]), float(xy_m[1]), looks.height_m, looks.radius_m, half_x, half_y, cos_yaw, sin_yaw)


@dataclass(frozen=True)
class Window:
    """A pixel window of the frame: its corner and size, and its supersampled rays."""

    left: int
    top: int
    width: int
    height: int
    rays: FloatArray
    centres_u: FloatArray  # pixel-centre coordinates of each window pixel (flattened), frame pixels
    centres_v: FloatArray
    visible: FloatArray | None = None  # per pixel 0 where another declared object's colour shows: it hides this one

    @classmethod
    def around(cls, view: CameraView, left: int, top: int, width: int, height: int) -> Window:
        s = SUPERSAMPLE
        offsets = (np.arange(s) + 0.5) / s
        us = (left + np.arange(width)[:, None] + offsets[None, :]).reshape(-1)
        vs = (top + np.arange(height)[:, None] + offsets[None, :]).reshape(-1)
        grid_u, grid_v = np.meshgrid(us, vs)
        rays = np.ascontiguousarray(view.rays(grid_u.reshape(-1), grid_v.reshape(-1)))
        cu, cv = np.meshgrid(left + np.arange(width) + 0.5, top + np.arange(height) + 0.5)
        return cls(left, top, width, height, rays, cu.reshape(-1), cv.reshape(-1))

    def predicted(self, looks: ObjectLooks, xy_m: FloatArray, origin: FloatArray, hidden: bool = True) -> FloatArray:
        """Per colour part (rows), the share (0..1) of each window pixel the object's part covers; where another
        declared object's colour shows, none unless `hidden` is False (that object stands in front)."""
        parts = looks.parts()
        low = np.array([part[1] for part in parts])
        high = np.array([part[2] for part in parts])
        shares = np.empty((len(parts), self.width * self.height))
        shape = shape_parameters(looks, xy_m)
        cover_shares(
            self.rays, np.ascontiguousarray(origin, dtype=np.float64), shape, low, high, self.width, SUPERSAMPLE, shares
        )
        if hidden and self.visible is not None:
            shares *= self.visible
        return shares


def table_window(view: CameraView, object_height_m: float) -> tuple[int, int, int, int]:
    """The frame's part (left, top, right, bottom) where an object standing on the table can show."""
    corners = np.array(
        [[x, y, TABLE_TOP_Z_M + z] for x in TABLE_X_RANGE_M for y in TABLE_Y_RANGE_M for z in (0.0, object_height_m)]
    )
    pixels = view.project(corners)
    if not np.all(np.isfinite(pixels)):
        return 0, 0, view.width_px, view.height_px  # a corner behind the camera: the table's outline is unbounded
    u_low, u_high = float(pixels[:, 0].min()), float(pixels[:, 0].max())
    v_low, v_high = float(pixels[:, 1].min()), float(pixels[:, 1].max())
    left = min(max(math.floor(u_low) - 2, 0), view.width_px)
    right = min(max(math.ceil(u_high) + 2, 0), view.width_px)
    top = min(max(math.floor(v_low) - 2, 0), view.height_px)
    bottom = min(max(math.ceil(v_high) + 2, 0), view.height_px)
    return left, top, right, bottom
