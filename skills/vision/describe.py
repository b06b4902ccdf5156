"""Locate a declared object by its description: shape, size and colours, with no training per object.

The scenario declares each object (`world.objects`: shape, size, top and bottom colour); on the robot the same
declarations describe the real objects. One eye frame is searched like this:

1. Segment each declared colour by hue (a per-colour hue tolerance, saturation and brightness floors that the
   renderer's shading keeps above), so lighting changes brightness without changing which pixels match.
2. Group the matching pixels into connected blobs; a two-coloured cylinder needs a top blob touching a bottom blob
   (a single-coloured box or cylinder: one blob).
3. Seed the table position by intersecting the ray through the blob's centroid with the plane at the object's
   mid-height (the camera's pose comes from the head joints through the eye frame's forward kinematics; the
   intrinsics from the camera's horizontal field of view).
4. Refine it by Gauss-Newton: the declared shape is ray-cast into the blob's window (supersampled, so its
   centroids move smoothly; compiled by numba, as it is most of a search's time), and the table x, y is moved until
   the predicted centroid of each colour meets the seen one to a fraction of a pixel. The step comes from the
   projection of each colour part's middle (exact enough, and not noise for a far object), halved until it lowers
   the residual. Where another declared object's colour shows in the window, that object stands in front: the
   prediction leaves those pixels out. The fit is repeated from the seen pixels near its outline only, and, where
   a colour another declared object also has lies in several pieces (a neighbour's touching the blob), from each
   piece alone; the fit that matches the blob best (intersection over union) is judged.
5. Judge the fit: seen pixels far outside the predicted silhouette mean the shape or size is not the declared one
   (a decoy of the same colours), colours whose centroids stay apart (`MAX_RESIDUAL_PX`) are not one object of
   this shape, and the seen share of the predicted area is the confidence (a hand in front of the object lowers
   it). The answer must stand on the table.
6. Ask the other declared objects that share a colour: each is fitted to the blob (its other colour where it
   shows around the blob, or, where none shows, left to its fit: a cylinder's cap seen steeply from above hides
   its lower half); one that matches the blob better (`RIVAL_MARGIN`) takes it. Beside much of another object's
   other colour (a red blob on a blue one, a red-over-blue cylinder declared) this object must match better than
   that one instead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal, Protocol, TypeVar, cast

import cv2
import numba
import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HEAD_JOINTS
from nicol.hardware.model.table import load_table
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.skills.vision.detector import VisionError, check_frame

Function = TypeVar("Function", bound=Callable[..., Any])

# Where the principal point lies from the frame's middle [px, right and down]: the simulator's renderer (an OpenGL
# grid, rows counted from the bottom) puts it half a pixel right and up; a real eye gives it from its calibration.
SIM_PRINCIPAL_OFFSET_PX = (0.5, -0.5)
DEFAULT_EYE_FOV_RAD = 2.5  # NICOL's eye cameras: horizontal field of view of the rectified image
HUE_TOLERANCE_DEG = 14.0  # a seen hue within this of the declared one matches (shading keeps hue)
MIN_SATURATION_SHARE = 0.55  # a seen saturation at least this share of the declared one matches
MIN_VALUE = 0.12  # darker pixels (shadow) match nothing
MIN_DECLARED_SATURATION = 0.35  # a declared colour greyer than this cannot be told from the table by hue
MIN_BLOB_PX = 6
SUPERSAMPLE = 2  # rays per pixel side when the shape is ray-cast
REFINE_ITERATIONS = 6
REFINE_STEP_M = 0.0005
MAX_EXCESS_SHARE = 0.2  # seen pixels outside the (dilated) predicted silhouette: more is another shape or size
MIN_COVERAGE = 0.3  # below this share of the predicted area the blob is too little to be the object
SEED_MARGIN_M = 0.1  # a blob whose rough position is this far off the table is not judged further
MAX_SIZE_RATIO = 2.0  # a blob wider than this many times the object's projected size is not the object
PARTNER_RING_SHARE = 0.15  # this much of another object's other colour around a blob makes it that object's part
TRIM_ROUNDS = 3  # refits from the pixels near the fitted outline (a touching neighbour of the same colour left out)
MAX_RESIDUAL_PX = 1.5  # colours' centroids this far from the fit's (rms) cannot be one object of this shape
START_PIECES = 2  # a colour in several pieces: fits are started from each of its this many largest alone
RIVAL_MARGIN = 0.05  # another declared object must match a blob this much better to take it from this one
SAME_OBJECT_M = 0.02  # candidates closer than this are one object seen twice (two blobs, two head poses)


class ObjectDeclaration(Protocol):
    """A declared object as a scenario's `world.objects` gives it (the fields of the world's ObjectConfig)."""

    @property
    def name(self) -> str: ...
    @property
    def shape(self) -> str: ...
    @property
    def radius_m(self) -> float | None: ...
    @property
    def height_m(self) -> float | None: ...
    @property
    def size_m(self) -> tuple[float, float, float] | None: ...
    @property
    def yaw_rad(self) -> float: ...
    @property
    def top_colour_rgb(self) -> tuple[float, float, float]: ...
    @property
    def bottom_colour_rgb(self) -> tuple[float, float, float]: ...


def _rgb(colour: Sequence[float]) -> tuple[float, float, float]:
    r, g, b = (float(c) for c in colour)
    return r, g, b


@dataclass(frozen=True)
class ObjectLooks:
    """What a declared object looks like: shape, size and the colours a camera sees.

    A cylinder shows its top colour on its upper half and its bottom colour on the lower half; a box shows one
    colour all over, its bottom colour (as the simulator paints a box and as the paper's objects are made).
    """

    name: str
    shape: Literal["cylinder", "box"]
    height_m: float
    radius_m: float = 0.0
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    top_colour_rgb: tuple[float, float, float] = (0.85, 0.1, 0.1)
    bottom_colour_rgb: tuple[float, float, float] = (0.1, 0.25, 0.85)

    @classmethod
    def from_declaration(cls, item: ObjectDeclaration) -> ObjectLooks:
        """From a `world.objects` entry (the scenario's declaration, ObjectConfig's fields)."""
        top, bottom = _rgb(item.top_colour_rgb), _rgb(item.bottom_colour_rgb)
        if item.shape == "box":
            if item.size_m is None:
                raise VisionError(f"object {item.name!r}: a box needs size_m")
            x, y, z = (float(v) for v in item.size_m)
            return cls(
                item.name,
                "box",
                z,
                size_m=(x, y, z),
                yaw_rad=float(item.yaw_rad),
                top_colour_rgb=top,
                bottom_colour_rgb=bottom,
            )
        if item.height_m is None or item.radius_m is None:
            raise VisionError(f"object {item.name!r}: a cylinder needs radius_m and height_m")
        return cls(
            item.name,
            "cylinder",
            float(item.height_m),
            radius_m=float(item.radius_m),
            top_colour_rgb=top,
            bottom_colour_rgb=bottom,
        )

    def parts(self) -> list[tuple[tuple[float, float, float], float, float]]:
        """(colour, lowest z, highest z above the table [m]) of each differently coloured part."""
        h = self.height_m
        if self.shape == "box" or _same_colour(self.top_colour_rgb, self.bottom_colour_rgb):
            return [(self.bottom_colour_rgb, 0.0, h)]
        return [(self.bottom_colour_rgb, 0.0, h / 2.0), (self.top_colour_rgb, h / 2.0, h)]

    @property
    def footprint_radius_m(self) -> float:
        return self.radius_m if self.shape == "cylinder" else 0.5 * math.hypot(self.size_m[0], self.size_m[1])

    @property
    def bounding_radius_m(self) -> float:
        return math.hypot(self.footprint_radius_m, self.height_m / 2.0)

    def description(self) -> tuple[object, ...]:
        """Two objects with equal descriptions cannot be told apart by looking."""
        colours = tuple(tuple(round(c, 3) for c in colour) for colour, _, _ in self.parts())
        size = (round(self.radius_m, 4),) if self.shape == "cylinder" else tuple(round(v, 4) for v in self.size_m)
        return (self.shape, round(self.height_m, 4), size, colours)


def _same_colour(a: Sequence[float], b: Sequence[float]) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) < 1e-6


@dataclass(frozen=True)
class CameraView:
    """Where an eye camera is (world position [m], rotation: x right, y down, z ahead) and its pinhole model."""

    position_m: FloatArray
    rotation: FloatArray
    width_px: int
    height_px: int
    horizontal_fov_rad: float
    principal_offset_px: tuple[float, float] = SIM_PRINCIPAL_OFFSET_PX

    @property
    def centre_px(self) -> tuple[float, float]:
        dx, dy = self.principal_offset_px
        return self.width_px / 2.0 + dx, self.height_px / 2.0 + dy

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2.0) / math.tan(self.horizontal_fov_rad / 2.0)

    def rays(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """World directions (N, 3) of the rays through pixel coordinates (pixel centres at +0.5)."""
        f = self.focal_px
        local = np.stack([(u_px - self.centre_px[0]) / f, (v_px - self.centre_px[1]) / f, np.ones_like(u_px)], axis=-1)
        return np.asarray(local @ self.rotation.T, dtype=np.float64)

    def project(self, points_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2) of world points; points behind the camera get NaN."""
        local = (np.atleast_2d(points_m) - self.position_m) @ self.rotation
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(local[:, 2] > 1e-6, local[:, 2], np.nan)
            u = self.focal_px * local[:, 0] / z + self.centre_px[0]
            v = self.focal_px * local[:, 1] / z + self.centre_px[1]
        return np.stack([u, v], axis=-1)


class EyeModel:
    """The eye cameras' poses from the head joints (forward kinematics of the kinematics table)."""

    def __init__(self) -> None:
        table = load_table()
        self._chains = {eye: ChainFK(frame, table) for eye, frame in EYE_CAMERA_FRAMES.items()}
        for eye, chain in self._chains.items():
            if tuple(chain.joint_names) != HEAD_JOINTS:
                raise VisionError(f"the {eye} frame should hang on {HEAD_JOINTS}, not {chain.joint_names}")

    def view(
        self, eye: str, head_rad: Sequence[float] | FloatArray, width_px: int, height_px: int, fov_rad: float
    ) -> CameraView:
        pose = self._chains[eye].forward(np.asarray(head_rad, dtype=np.float64))
        return CameraView(pose[:3, 3].copy(), pose[:3, :3].copy(), width_px, height_px, fov_rad)


def horizontal_fov_rad(camera: object) -> float:
    """A camera's horizontal field of view: from its configuration when it has one, else NICOL's eye."""
    config = getattr(camera, "config", None)
    value = getattr(config, "horizontal_fov_rad", None)
    return float(value) if isinstance(value, int | float) else DEFAULT_EYE_FOV_RAD


@dataclass(frozen=True)
class Candidate:
    """One blob that fits the description: where it stands, how much of it is seen, and its fit."""

    x_m: float
    y_m: float
    confidence: float
    excess_share: float
    residual_px: float
    pixels: int

    def as_json(self) -> dict[str, object]:
        return {
            "position_m": [round(self.x_m, 4), round(self.y_m, 4)],
            "confidence": round(self.confidence, 3),
            "pixels": self.pixels,
        }


@dataclass
class FrameSearch:
    """What one frame showed: the candidates that fit, and how many blobs of the colours were judged."""

    candidates: list[Candidate] = field(default_factory=list)
    blobs_judged: int = 0


def colour_mask(hsv_full: UInt8Array, colour_rgb: Sequence[float]) -> UInt8Array:
    """Pixels (0 / 255) whose hue is within the tolerance of the declared colour's and that are saturated enough."""
    mask: UInt8Array | None = None
    for low, high in _hsv_bounds(_rgb(colour_rgb)):
        part = np.asarray(cv2.inRange(hsv_full, low, high), dtype=np.uint8)
        mask = part if mask is None else np.asarray(cv2.bitwise_or(mask, part), dtype=np.uint8)
    assert mask is not None  # one range at least
    return mask


@lru_cache(maxsize=256)
def _hsv_bounds(colour_rgb: tuple[float, float, float]) -> tuple[tuple[UInt8Array, UInt8Array], ...]:
    """The (low, high) HSV bounds of the pixels that match a declared colour: two where its hue range wraps (red).
    Kept per colour, as every frame of every look asks again."""
    declared = cv2.cvtColor(np.array([[colour_rgb]], dtype=np.float32), cv2.COLOR_RGB2HSV)[0, 0]
    hue_deg, saturation = float(declared[0]), float(declared[1])
    if saturation < MIN_DECLARED_SATURATION:
        raise VisionError(
            f"colour {list(colour_rgb)} is too grey (saturation {saturation:.2f}, at least "
            f"{MIN_DECLARED_SATURATION} needed) to be told from the table by its hue"
        )
    centre = round(hue_deg * 256.0 / 360.0) % 256
    tolerance = round(HUE_TOLERANCE_DEG * 256.0 / 360.0)
    low_s, low_v = int(255 * MIN_SATURATION_SHARE * saturation), int(255 * MIN_VALUE)
    low, high = centre - tolerance, centre + tolerance
    ranges = [(max(0, low), min(255, high))]
    if low < 0:
        ranges.append((256 + low, 255))  # the hue circle wraps (red)
    if high > 255:
        ranges.append((0, high - 256))
    return tuple(
        (np.array([h_low, low_s, low_v], np.uint8), np.array([h_high, 255, 255], np.uint8)) for h_low, h_high in ranges
    )


@lru_cache(maxsize=256)
def _segmentable(colour_rgb: tuple[float, float, float]) -> bool:
    """Whether a declared colour is saturated enough to be masked (a grey one cannot be told from the table)."""
    saturation = float(cv2.cvtColor(np.array([[colour_rgb]], dtype=np.float32), cv2.COLOR_RGB2HSV)[0, 0, 1])
    return saturation >= MIN_DECLARED_SATURATION


def _compiled(function: Function) -> Function:
    """numba, cached on disk (compiled once, then loaded); numpy's error model: a ray parallel to a face divides by
    zero to an infinity, as in numpy."""
    return cast(Function, numba.njit(cache=True, nogil=True, error_model="numpy")(function))


@_compiled
def _hit_height(ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, shape: Any) -> float:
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
def _cover_shares(
    rays: Any, origin: Any, shape: Any, part_low: Any, part_high: Any, width: int, supersample: int, out: Any
) -> None:
    """Per colour part, the share (0..1) of each window pixel the part covers, into out (parts, pixels): the shape
    ray-cast along every supersampled ray (rows of `rays`: the window's sub-pixel grid, row by row)."""
    out[:] = 0.0
    sub_width = width * supersample
    weight = 1.0 / (supersample * supersample)
    ox, oy, oz = origin[0], origin[1], origin[2]
    for index in range(rays.shape[0]):
        z = _hit_height(ox, oy, oz, rays[index, 0], rays[index, 1], rays[index, 2], shape)
        if math.isnan(z):
            continue
        pixel = (index // sub_width // supersample) * width + (index % sub_width) // supersample
        for part in range(part_low.shape[0]):
            if part_low[part] - 1e-9 <= z <= part_high[part] + 1e-9:
                out[part, pixel] += weight


def _warm_up() -> None:
    """Run the ray casting once on one ray: numba compiles it (or loads it) on its first call."""
    cylinder = ObjectLooks("warm-up", "cylinder", 0.1, radius_m=0.03)
    shares = np.empty((1, 1))
    rays = np.array([[0.0, 0.0, -1.0]])
    _cover_shares(
        rays,
        np.array([0.5, 0.0, 1.5]),
        _shape_parameters(cylinder, np.array([0.5, 0.0])),
        np.zeros(1),
        np.ones(1),
        1,
        1,
        shares,
    )


def _shape_parameters(looks: ObjectLooks, xy_m: FloatArray) -> tuple[float, ...]:
    """The object's shape at a table position, as `_hit_height` takes it."""
    kind = 0.0 if looks.shape == "cylinder" else 1.0
    half_x, half_y = looks.size_m[0] / 2.0, looks.size_m[1] / 2.0
    cos_yaw, sin_yaw = math.cos(looks.yaw_rad), math.sin(looks.yaw_rad)
    return (kind, float(xy_m[0]), float(xy_m[1]), looks.height_m, looks.radius_m, half_x, half_y, cos_yaw, sin_yaw)


@dataclass(frozen=True)
class _Window:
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
    def around(cls, view: CameraView, left: int, top: int, width: int, height: int) -> _Window:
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
        shape = _shape_parameters(looks, xy_m)
        _cover_shares(
            self.rays, np.ascontiguousarray(origin, dtype=np.float64), shape, low, high, self.width, SUPERSAMPLE, shares
        )
        if hidden and self.visible is not None:
            shares *= self.visible
        return shares


def _centroid(weights: FloatArray, us: FloatArray, vs: FloatArray) -> tuple[float, float, float]:
    total = float(weights.sum())
    if total <= 0:
        return math.nan, math.nan, 0.0
    return float((weights * us).sum() / total), float((weights * vs).sum() / total), total


class DescribedLocator:
    """Finds declared objects in eye frames by their description (see the module docstring)."""

    def __init__(self, eye_model: EyeModel | None = None) -> None:
        self.eye_model = eye_model or EyeModel()

    @staticmethod
    def warm_up() -> None:
        """Compile the ray casting, or load it compiled from the disk cache (about a second, once per process; a few
        seconds the first time after an install). Otherwise the first search does it: a benchmark calls this before
        it times, a skill lets its search thread pay it."""
        _warm_up()

    def search(
        self, frame_rgb: UInt8Array, view: CameraView, looks: ObjectLooks, others: Sequence[ObjectLooks] = ()
    ) -> FrameSearch:
        """Every blob in the frame that fits the object's description, with its table position.

        `others` are the other declared objects: a blob that is one part of another's two colours (the red top of a
        red-over-blue cylinder, when a red box is asked for) is that object, not this one.
        """
        check_frame(frame_rgb)
        height, width = frame_rgb.shape[:2]
        if (width, height) != (view.width_px, view.height_px):
            raise VisionError(f"the frame is {width}x{height}, the camera model {view.width_px}x{view.height_px}")
        left, top, right, bottom = table_window(view, looks.height_m)
        found = FrameSearch()
        if right <= left or bottom <= top:
            return found  # the table is out of this frame
        window_rgb = np.ascontiguousarray(frame_rgb[top:bottom, left:right])
        hsv = np.asarray(cv2.cvtColor(window_rgb, cv2.COLOR_RGB2HSV_FULL), dtype=np.uint8)
        masks = [colour_mask(hsv, colour) for colour, _, _ in looks.parts()]
        union = masks[0] if len(masks) == 1 else np.asarray(cv2.bitwise_or(masks[0], masks[1]), dtype=np.uint8)
        count, labels, stats = _blobs(_Placed(union, left, top))
        seen = _Seen(
            _Placed(hsv, left, top),
            [_Placed(mask, left, top) for mask in masks],
            labels,
            _partner_colours(looks, others),
            looks.parts(),
            _rivals(looks, others),
            _foreign_colours(looks, others),
        )
        for label in range(1, count):
            area = int(stats[label, cv2.CC_STAT_AREA])
            if area < MIN_BLOB_PX:
                continue
            found.blobs_judged += 1
            candidate = self._judge(label, stats[label], seen, view, looks)
            if candidate is not None:
                found.candidates.append(candidate)
        return found

    def _judge(
        self, label: int, stat: npt.NDArray[np.int32], seen: _Seen, view: CameraView, looks: ObjectLooks
    ) -> Candidate | None:
        x0, y0, w, h = (int(v) for v in stat[:4])
        if x0 <= 0 or y0 <= 0 or x0 + w >= view.width_px or y0 + h >= view.height_px:
            return None  # cut by the frame's border: another head pose sees all of it
        rough = self._seed(view, looks, x0 + w / 2.0, y0 + h / 2.0)
        if rough is None or not _stands_on_table(float(rough[0]), float(rough[1]), SEED_MARGIN_M):
            return None
        distance_m = float(np.linalg.norm(np.array([*rough, TABLE_TOP_Z_M + looks.height_m / 2]) - view.position_m))
        widest_px = 2.0 * looks.bounding_radius_m * view.focal_px / max(distance_m, 1e-3)
        if max(w, h) > MAX_SIZE_RATIO * widest_px + 3:
            return None  # far bigger than the object would look there: something else of its colours
        margin = max(3, int(0.15 * max(w, h)))
        box = (
            max(0, x0 - margin),
            max(0, y0 - margin),
            min(view.width_px, x0 + w + margin),
            min(view.height_px, y0 + h + margin),
        )
        blob = seen.labels.cut(box) == label
        hsv = seen.hsv.cut(box)
        colours = _WindowColours(hsv)
        ringed = _ring_colours(blob, colours, seen.partner_colours)
        parts = [((mask.cut(box) > 0) & blob).reshape(-1).astype(np.float64) for mask in seen.masks]
        if any(part.sum() < 2 for part in parts):
            return None  # a two-coloured object shows both colours, touching
        window = _Window.around(view, box[0], box[1], box[2] - box[0], box[3] - box[1])
        window = dataclasses.replace(window, visible=colours.visible(seen.foreign_colours))
        judged: list[_Judged] = []
        for start_parts in _starts(parts, blob.shape, seen.shared):
            start_blob = np.clip(sum(start_parts), 0.0, 1.0).reshape(blob.shape) > 0
            fit = self._refine(window, view, looks, start_blob, start_parts)
            if fit is not None:
                trimmed = self._trimmed(window, view, looks, start_blob, start_parts, fit)
                judged.append(_Judged.of(trimmed, blob, parts, start_blob))
        if not judged:
            return None
        best = max(judged, key=lambda j: j.match)
        if window.visible is not None:  # the confidence is the seen share of all the object, hidden parts included
            whole_px = float(
                np.clip(window.predicted(looks, best.xy, view.position_m, hidden=False).sum(axis=0), 0.0, 1.0).sum()
            )
            best = dataclasses.replace(best, coverage=min(1.0, best.covered / max(1e-9, whole_px)))
        if best.excess > MAX_EXCESS_SHARE or best.coverage < MIN_COVERAGE or best.residual_px > MAX_RESIDUAL_PX:
            return None
        if not _stands_on_table(float(best.xy[0]), float(best.xy[1])):
            return None
        for rival in seen.rivals:
            # beside another's other colour (a red blob on a blue one, the red-over-blue cylinder declared) this
            # object must explain the blob better than that one; elsewhere that one must explain it better
            beside = any(_same_colour(colour, near) for colour, _, _ in rival.parts() for near in ringed)
            needed = -RIVAL_MARGIN if beside else RIVAL_MARGIN
            if self._rival_match(window, view, rival, blob, parts, seen, colours, best.match + needed) > (
                best.match + needed
            ):
                return None
        return Candidate(
            float(best.xy[0]), float(best.xy[1]), best.coverage, best.excess, best.residual_px, int(blob.sum())
        )

    def _trimmed(
        self,
        window: _Window,
        view: CameraView,
        looks: ObjectLooks,
        blob: npt.NDArray[np.bool_],
        parts: list[FloatArray],
        fit: tuple[FloatArray, FloatArray, FloatArray],
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The fit again from the seen pixels near its silhouette only, until none is left out: a neighbour of the
        same colour that touches the blob in the picture (two cylinders sharing a bottom colour, one behind the
        other) pulls the first fit's centroids toward itself; this one's pixels lie outside the fitted outline."""
        for _ in range(TRIM_ROUNDS):
            inside = _near_silhouette(fit[2], blob.shape).reshape(-1)
            if not (blob.reshape(-1) & ~inside).any():
                break
            kept = [part * inside for part in parts]
            if any(part.sum() < 2 for part in kept):
                break
            observed = [_centroid(part, window.centres_u, window.centres_v) for part in kept]
            refit = self._refine_from(window, view, looks, fit[0], observed)
            if refit is None:
                break
            moved_m = float(np.max(np.abs(refit[0] - fit[0])))
            fit = refit
            if moved_m < 2e-4:
                break
        return fit

    def _rival_match(
        self,
        window: _Window,
        view: CameraView,
        rival: ObjectLooks,
        blob: npt.NDArray[np.bool_],
        parts: list[FloatArray],
        seen: _Seen,
        colours: _WindowColours,
        beat: float,
    ) -> float:
        """How well another declared object sharing a colour explains the blob (intersection over union of its
        fitted silhouette, colour by colour, with the blob and the rival's other colours around it; 0: it cannot,
        or cannot match better than `beat`).

        Its parts of the blob's colours are fitted to the blob's pixels of those colours; a part of another colour
        to that colour's pixels in the window, or, where none is seen, left to the fit to explain (seen steeply
        from above, a two-coloured cylinder's top hides its other colour).
        """
        blob_flat = blob.reshape(-1)
        seen_parts: list[FloatArray] = []
        for colour, _, _ in rival.parts():
            own = [index for index, (mine, _, _) in enumerate(seen.own_parts) if _same_colour(mine, colour)]
            if own:
                seen_parts.append(parts[own[0]])
            elif not _segmentable(colour):
                seen_parts.append(np.zeros(blob_flat.shape))  # a grey part: not seen, left to the fit
            else:
                seen_parts.append((colours.mask(colour) & ~blob_flat).astype(np.float64))
        blob_px = float(blob_flat.sum())
        other_px = sum(
            float(part.sum())
            for part, (colour, _, _) in zip(seen_parts, rival.parts(), strict=True)
            if not any(_same_colour(colour, mine) for mine, _, _ in seen.own_parts)
        )
        explainable_px = sum(float(part.sum()) for part in seen_parts)
        if explainable_px / max(1.0, blob_px + other_px) <= beat:
            return 0.0  # even a perfect fit of its colours' pixels would not match better
        # what hides the rival: the declared colours it has not (this object's among them), as for this object
        hiding = [
            colour
            for colour in [*(mine for mine, _, _ in seen.own_parts), *seen.foreign_colours]
            if _segmentable(colour) and not any(_same_colour(colour, theirs) for theirs, _, _ in rival.parts())
        ]
        window = dataclasses.replace(window, visible=colours.visible(hiding))
        observed = [_centroid(part, window.centres_u, window.centres_v) for part in seen_parts]
        observed = [(u, v, total) if total >= 2 else (math.nan, math.nan, 0.0) for u, v, total in observed]
        if not any(total > 0 for _, _, total in observed):
            return 0.0
        u0, v0, _ = _centroid(blob_flat.astype(np.float64), window.centres_u, window.centres_v)
        xy = self._seed(view, rival, u0, v0)
        if xy is None:
            return 0.0
        fit = self._refine_from(window, view, rival, xy, observed)
        if fit is None:
            return 0.0
        shares = fit[2]
        covered = sum(float(np.minimum(part, share).sum()) for part, share in zip(seen_parts, shares, strict=True))
        return covered / max(1e-9, float(shares.sum()) + blob_px + other_px - covered)

    def _refine(
        self,
        window: _Window,
        view: CameraView,
        looks: ObjectLooks,
        blob: npt.NDArray[np.bool_],
        parts: list[FloatArray],
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Gauss-Newton on the table x, y until each colour's predicted centroid meets the seen one: the position,
        the residual [px] and the predicted shares there; None where the shape leaves the window."""
        observed = [_centroid(part, window.centres_u, window.centres_v) for part in parts]
        u0, v0, _ = _centroid(blob.reshape(-1).astype(np.float64), window.centres_u, window.centres_v)
        xy = self._seed(view, looks, u0, v0)
        if xy is None:
            return None
        return self._refine_from(window, view, looks, xy, observed)

    def _refine_from(
        self,
        window: _Window,
        view: CameraView,
        looks: ObjectLooks,
        xy: FloatArray,
        observed: list[tuple[float, float, float]],
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Gauss-Newton from a start position. The Jacobian is the projection's: a shape moved on the table moves
        each part's image as the part's middle moves (a finite difference of the ray-cast centroids is noise for a
        far object, whose shift of 0.5 mm is a tenth of a pixel); a step that does not lower the residual is
        halved, so the refinement cannot oscillate between two clipped steps."""
        origin = view.position_m
        fit = self._residual(window, looks, xy, origin, observed)
        if fit is None:
            return None
        cost = float(fit[0] @ fit[0])
        used = [seen_px > 0 for _, _, seen_px in observed]
        inverse: FloatArray | None = None
        for _ in range(REFINE_ITERATIONS):
            if inverse is None:  # the projection changes little over the millimetres a refinement moves
                inverse = np.asarray(np.linalg.pinv(_part_jacobian(view, looks, xy, used)), dtype=np.float64)
            full = -(inverse @ fit[0])
            step = np.clip(full, -0.02, 0.02)
            if not np.array_equal(step, full):
                inverse = None  # a long way off: the projection there is another
            for _halving in range(4):
                trial = self._residual(window, looks, xy + step, origin, observed)
                if trial is not None and float(trial[0] @ trial[0]) <= cost:
                    break
                step = step / 2.0
            else:
                break  # no step along this direction lowers the residual: at the least-squares point
            assert trial is not None
            xy, fit, cost = xy + step, trial, float(trial[0] @ trial[0])
            if float(np.max(np.abs(step))) < 5e-5:
                break
        return xy, fit[0], fit[1]

    @staticmethod
    def _seed(view: CameraView, looks: ObjectLooks, u_px: float, v_px: float) -> FloatArray | None:
        ray = view.rays(np.array([u_px]), np.array([v_px]))[0]
        if ray[2] >= -1e-9:
            return None
        t = (TABLE_TOP_Z_M + looks.height_m / 2.0 - view.position_m[2]) / ray[2]
        point = view.position_m + t * ray
        return np.array([point[0], point[1]])

    @staticmethod
    def _residual(
        window: _Window,
        looks: ObjectLooks,
        xy: FloatArray,
        origin: FloatArray,
        observed: list[tuple[float, float, float]],
    ) -> tuple[FloatArray, FloatArray] | None:
        """The predicted minus the seen centroid of each colour [px], and the predicted shares they came from. A
        part seen nowhere (total 0: a rival's colour its own cap hides) is left out."""
        shares = window.predicted(looks, xy, origin)
        values = []
        for share, (ou, ov, seen_px) in zip(shares, observed, strict=True):
            if seen_px <= 0:
                continue
            pu, pv, total = _centroid(share, window.centres_u, window.centres_v)
            if total <= 0:
                return None
            values.extend([pu - ou, pv - ov])
        return np.array(values), shares


def _part_jacobian(view: CameraView, looks: ObjectLooks, xy: FloatArray, used: list[bool]) -> FloatArray:
    """d(image u, v of each used part's middle) / d(table x, y) [px / m]: rows u, v of each, as `_residual` stacks."""
    heights = [
        TABLE_TOP_Z_M + (low_m + high_m) / 2.0
        for (_, low_m, high_m), use in zip(looks.parts(), used, strict=True)
        if use
    ]
    points = np.array(
        [[xy[0] + dx, xy[1] + dy, z] for z in heights for dx, dy in ((0, 0), (REFINE_STEP_M, 0), (0, REFINE_STEP_M))]
    )
    pixels = view.project(points).reshape(len(heights), 3, 2)
    rows = [((at[1:] - at[0]) / REFINE_STEP_M).T for at in pixels]
    return np.asarray(np.vstack(rows), dtype=np.float64)


def _stands_on_table(x_m: float, y_m: float, margin_m: float = 0.0) -> bool:
    (x_low, x_high), (y_low, y_high) = TABLE_X_RANGE_M, TABLE_Y_RANGE_M
    return x_low - margin_m <= x_m <= x_high + margin_m and y_low - margin_m <= y_m <= y_high + margin_m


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


@dataclass(frozen=True)
class _Placed:
    """A per-pixel array of a part of the frame, with where its corner lies in the frame [px]."""

    array: npt.NDArray[Any]
    left: int
    top: int

    def cut(self, box: tuple[int, int, int, int]) -> npt.NDArray[Any]:
        """The box (left, top, right, bottom; frame pixels), zero where it leaves the array (nothing seen there)."""
        left, top, right, bottom = box
        height, width = self.array.shape[:2]
        inside_left, inside_top = max(left, self.left), max(top, self.top)
        inside_right, inside_bottom = min(right, self.left + width), min(bottom, self.top + height)
        if (inside_left, inside_top, inside_right, inside_bottom) == box:
            return self.array[top - self.top : bottom - self.top, left - self.left : right - self.left]
        out = np.zeros((bottom - top, right - left, *self.array.shape[2:]), dtype=self.array.dtype)
        if inside_right > inside_left and inside_bottom > inside_top:
            out[inside_top - top : inside_bottom - top, inside_left - left : inside_right - left] = self.array[
                inside_top - self.top : inside_bottom - self.top, inside_left - self.left : inside_right - self.left
            ]
        return out


@dataclass(frozen=True)
class _Seen:
    """What one frame's search sees: HSV, each colour's mask and the blobs' labels, each over its part of the
    frame, and the colours that would make a blob another object's part."""

    hsv: _Placed
    masks: list[_Placed]
    labels: _Placed
    partner_colours: list[tuple[float, float, float]]
    own_parts: list[tuple[tuple[float, float, float], float, float]]
    rivals: list[ObjectLooks]
    foreign_colours: list[tuple[float, float, float]]

    @property
    def shared(self) -> list[bool]:
        """Per own colour part, whether a rival has that colour too."""
        return [
            any(_same_colour(colour, theirs) for rival in self.rivals for theirs, _, _ in rival.parts())
            for colour, _, _ in self.own_parts
        ]


def _blobs(mask: _Placed) -> tuple[int, _Placed, npt.NDArray[np.int32]]:
    """Connected blobs (8-connected) of a mask: their count (the background counted), labels and stats (frame
    pixels). Labelled only inside the bounding box of the set pixels, as OpenCV's statistics take time in proportion
    to the image, and the colours of one object are a small part of a frame."""
    left, top, box_width, box_height = cv2.boundingRect(mask.array)
    if box_width == 0 or box_height == 0:
        return 1, _Placed(np.zeros((0, 0), dtype=np.int32), mask.left, mask.top), np.zeros((1, 5), dtype=np.int32)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask.array[top : top + box_height, left : left + box_width]), connectivity=8
    )
    stats = np.asarray(stats, dtype=np.int32).copy()
    stats[:, 0] += mask.left + left
    stats[:, 1] += mask.top + top
    return int(count), _Placed(np.asarray(labels, dtype=np.int32), mask.left + left, mask.top + top), stats


def _partner_colours(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[tuple[float, float, float]]:
    """The colours that, beside one of this object's colours, would make another declared object."""
    own = [colour for colour, _, _ in looks.parts()]
    partners: list[tuple[float, float, float]] = []
    for other in others:
        colours = [colour for colour, _, _ in other.parts()]
        if len(colours) != 2 or other.description() == looks.description():
            continue
        for mine, theirs in ((colours[0], colours[1]), (colours[1], colours[0])):
            mine_is_own = any(_same_colour(mine, c) for c in own)
            theirs_is_new = not any(_same_colour(theirs, c) for c in [*own, *partners])
            if mine_is_own and theirs_is_new and _segmentable(theirs):
                partners.append(theirs)
    return partners


class _WindowColours:
    """The masks (flattened) of declared colours over a blob's window, each made once: the ring, the occluders and
    every rival ask for them. Other colours are masked only around a blob: most frames need none."""

    def __init__(self, hsv: UInt8Array) -> None:
        self._hsv = hsv
        self._masks: dict[tuple[float, float, float], npt.NDArray[np.bool_]] = {}

    def mask(self, colour: tuple[float, float, float]) -> npt.NDArray[np.bool_]:
        if colour not in self._masks:
            self._masks[colour] = colour_mask(self._hsv, colour).reshape(-1) > 0
        return self._masks[colour]

    def visible(self, hiding: Sequence[tuple[float, float, float]]) -> FloatArray | None:
        """Per pixel 0 where one of the `hiding` colours shows (an object in front), else 1; None where none does."""
        hidden = np.zeros(self._hsv.shape[0] * self._hsv.shape[1], dtype=bool)
        for colour in hiding:
            hidden |= self.mask(colour)
        return (~hidden).astype(np.float64) if hidden.any() else None


@dataclass(frozen=True)
class _Judged:
    """A fit of the declared shape to a blob, judged: where, how far its colours' centroids miss [px rms], the seen
    share of its predicted area (coverage), the blob's share outside it (excess), and its intersection over union
    with the blob (match)."""

    xy: FloatArray
    residual_px: float
    coverage: float
    excess: float
    match: float
    covered: float

    @classmethod
    def of(
        cls,
        fit: tuple[FloatArray, FloatArray, FloatArray],
        blob: npt.NDArray[np.bool_],
        parts: list[FloatArray],
        fitted: npt.NDArray[np.bool_],
    ) -> _Judged:
        """`fitted`: the blob's pixels the fit started from; a piece left out (another declared object's colour) is
        not counted as excess, but the match is over the whole blob, so fits from different pieces compare."""
        xy, residual, shares = fit
        predicted_area = float(np.clip(shares.sum(axis=0), 0.0, 1.0).sum())
        excess = float((fitted & ~_near_silhouette(shares, blob.shape)).sum()) / max(1.0, float(fitted.sum()))
        covered = sum(float(np.minimum(part, share).sum()) for part, share in zip(parts, shares, strict=True))
        coverage = min(1.0, covered / predicted_area) if predicted_area > 0 else 0.0
        match = covered / max(1e-9, predicted_area + float(blob.sum()) - covered)
        residual_px = float(np.sqrt(np.mean(residual**2))) if residual.size else 0.0
        return cls(xy, residual_px, coverage, excess, match, covered)


def _starts(parts: list[FloatArray], shape: tuple[int, ...], shared: list[bool]) -> list[list[FloatArray]]:
    """The pixels to start a fit from: every pixel of each colour, and, where a colour another declared object also
    has (`shared`) lies in several pieces, each of its two largest pieces alone (one object's colour is one piece
    unless something in front splits it; another piece is often a touching neighbour's, whose pixels would pull
    the fit toward it)."""
    starts = [parts]
    for index, part in enumerate(parts):
        if not shared[index]:
            continue
        count, labels, stats, _ = cv2.connectedComponentsWithStats(
            (part.reshape(shape) > 0).astype(np.uint8), connectivity=8
        )
        if count <= 2:
            continue
        for piece in 1 + np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:START_PIECES]:
            if stats[piece, cv2.CC_STAT_AREA] >= MIN_BLOB_PX:
                alone = (labels.reshape(-1) == piece).astype(np.float64)
                starts.append([alone if other == index else kept for other, kept in enumerate(parts)])
    return starts


def _rivals(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[ObjectLooks]:
    """The other declared objects that have one of this object's colours (and another description): a blob of that
    colour may be theirs."""
    own = [colour for colour, _, _ in looks.parts()]
    return [
        other
        for other in others
        if other.description() != looks.description()
        and any(_same_colour(colour, mine) for colour, _, _ in other.parts() for mine in own)
    ]


def _foreign_colours(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[tuple[float, float, float]]:
    """The other declared objects' colours that this object has not: where they show, one of those stands in front
    of it (or beside it, where this one does not reach)."""
    own = [colour for colour, _, _ in looks.parts()]
    foreign: list[tuple[float, float, float]] = []
    for other in others:
        for colour, _, _ in other.parts():
            if _segmentable(colour) and not any(_same_colour(colour, known) for known in [*own, *foreign]):
                foreign.append(colour)
    return foreign


def _near_silhouette(shares: FloatArray, shape: tuple[int, ...]) -> npt.NDArray[np.bool_]:
    """The pixels the predicted shape covers, grown by one pixel (its outline's antialiasing and rounding)."""
    covered = (shares.sum(axis=0) > 0.0).astype(np.uint8).reshape(shape)
    return np.asarray(cv2.dilate(covered, np.ones((3, 3), np.uint8)) > 0)


def _ring_colours(
    blob: npt.NDArray[np.bool_], colours: _WindowColours, partners: list[tuple[float, float, float]]
) -> list[tuple[float, float, float]]:
    """The partner colours that cover much of the ring around the blob (it may be that object's other half, or that
    object stands in front of this one). Masked only around a blob: most frames need none."""
    if not partners:
        return []
    grown = cv2.dilate(blob.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    ring = (grown & ~blob).reshape(-1)
    ring_px = max(1, int(ring.sum()))
    return [colour for colour in partners if float((ring & colours.mask(colour)).sum()) / ring_px > PARTNER_RING_SHARE]


def merge_candidates(candidates: Sequence[Candidate], footprint_radius_m: float = 0.0) -> list[Candidate]:
    """One candidate per object: two closer than the object's footprint (or `SAME_OBJECT_M`) are one object seen
    twice (two looks, or two blobs of it), as two real objects cannot stand inside each other. The surest is kept."""
    same_m = max(SAME_OBJECT_M, 1.8 * footprint_radius_m)
    kept: list[Candidate] = []
    for candidate in sorted(candidates, key=lambda c: -c.confidence):
        if all(math.hypot(candidate.x_m - k.x_m, candidate.y_m - k.y_m) >= same_m for k in kept):
            kept.append(candidate)
    return kept
