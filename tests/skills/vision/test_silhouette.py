"""The declared shape's ray-cast silhouette: the compiled ray casting against a marched one, a cap seen from above."""

from __future__ import annotations

import math

import numpy as np

from nicol.hardware.model.camera import SIM_PRINCIPAL_OFFSET_PX, CameraView, PinholeIntrinsics
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.skills.vision.looks import ObjectLooks
from nicol.skills.vision.silhouette import Window, hit_height, shape_parameters

GREEN = (0.1, 0.7, 0.2)
RED = (0.85, 0.1, 0.1)
LOOKING_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # camera x: world x, ahead: down


def marched_heights(looks: ObjectLooks, xy: tuple[float, float], origin: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """Height above the table of each ray's first point inside the object (NaN: none), by marching 0.2 mm steps."""
    t = np.arange(0.3, 0.7, 0.0002)  # the objects below stand 0.4-0.6 m from the eye
    points = origin[None, None, :] + t[None, :, None] * rays[:, None, :]
    rel = points - np.array([xy[0], xy[1], TABLE_TOP_Z_M])
    within_height = (rel[..., 2] >= 0.0) & (rel[..., 2] <= looks.height_m)
    if looks.shape == "cylinder":
        inside = within_height & (rel[..., 0] ** 2 + rel[..., 1] ** 2 <= looks.radius_m**2)
    else:
        cos_y, sin_y = math.cos(looks.yaw_rad), math.sin(looks.yaw_rad)
        local_x = cos_y * rel[..., 0] + sin_y * rel[..., 1]
        local_y = -sin_y * rel[..., 0] + cos_y * rel[..., 1]
        half = np.array(looks.size_m) / 2.0
        inside = within_height & (np.abs(local_x) <= half[0]) & (np.abs(local_y) <= half[1])
    first = np.argmax(inside, axis=1)
    heights = rel[np.arange(len(rays)), first, 2]
    return np.where(inside.any(axis=1), heights, np.nan)


def test_the_compiled_ray_casting_meets_a_marched_one_for_a_cylinder_and_a_turned_box() -> None:
    origin = np.array([0.35, 0.05, 1.3])
    rng = np.random.default_rng(5)
    objects = [
        ObjectLooks("cup", "cylinder", 0.12, radius_m=0.035),
        ObjectLooks("box", "box", 0.09, size_m=(0.07, 0.04, 0.09), yaw_rad=0.6),
    ]
    for looks in objects:
        xy = (0.5, -0.05)
        target = np.array([xy[0], xy[1], TABLE_TOP_Z_M + looks.height_m / 2.0])
        rays = (target - origin) + rng.uniform(-0.06, 0.06, size=(1000, 3))
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        shape = shape_parameters(looks, np.array(xy))
        cast = np.array([hit_height(*origin, *ray, shape) for ray in rays])
        marched = marched_heights(looks, xy, origin, rays)
        agree = np.isnan(cast) == np.isnan(marched)
        assert agree.mean() > 0.99, looks.shape  # only rays grazing the outline may disagree, by a step
        both = ~np.isnan(cast) & ~np.isnan(marched)
        assert both.sum() > 150 and (~np.isnan(cast)).sum() < len(rays) - 150  # hits and misses both tried
        assert np.nanmax(np.abs(cast[both] - marched[both])) < 0.003


def test_a_cylinders_top_seen_from_straight_above_covers_its_disc() -> None:
    looks = ObjectLooks("cup", "cylinder", 0.1, radius_m=0.04, top_colour_rgb=RED, bottom_colour_rgb=GREEN)
    intrinsics = PinholeIntrinsics.from_fov(640, 480, 1.0, SIM_PRINCIPAL_OFFSET_PX)
    view = CameraView(intrinsics, np.array([0.5, 0.0, 1.5]), LOOKING_DOWN)
    centre_u, centre_v = view.project(np.array([[0.5, 0.0, TABLE_TOP_Z_M + 0.1]]))[0]
    window = Window.around(view, int(centre_u) - 40, int(centre_v) - 40, 80, 80)
    bottom, top = window.predicted(looks, np.array([0.5, 0.0]), view.position_m)
    disc_px = math.pi * (0.04 * view.focal_px / 0.6) ** 2
    assert abs(top.sum() - disc_px) < 0.01 * disc_px
    assert bottom.sum() == 0.0  # the lower half hides under the top, seen from straight above
    assert top.min() >= 0.0 and top.max() <= 1.0
