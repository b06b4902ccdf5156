"""Locate a declared object by its description: shape, size and colours, with no training per object.

The scenario declares each object (`world.objects`: shape, size, top and bottom colour; `looks`); on the robot the
same declarations describe the real objects. One eye frame is searched like this (the colours' masks in
`segmentation`, the shape's ray-cast silhouette in `silhouette`, the camera in `nicol.hardware.model.camera`, the
fit here):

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
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.model.camera import CameraView, EyeModel
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.skills.vision.detector import VisionError, check_frame
from nicol.skills.vision.looks import ObjectLooks, foreign_colours, partner_colours, rivals
from nicol.skills.vision.segmentation import Placed, WindowColours, blobs, colour_mask, same_colour, segmentable
from nicol.skills.vision.silhouette import Window, table_window, warm_up_ray_casting

MIN_BLOB_PX = 6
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
        warm_up_ray_casting()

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
        count, labels, stats = blobs(Placed(union, left, top))
        seen = _Seen(
            Placed(hsv, left, top),
            [Placed(mask, left, top) for mask in masks],
            labels,
            partner_colours(looks, others),
            looks.parts(),
            rivals(looks, others),
            foreign_colours(looks, others),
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
        colours = WindowColours(hsv)
        ringed = _ring_colours(blob, colours, seen.partner_colours)
        parts = [((mask.cut(box) > 0) & blob).reshape(-1).astype(np.float64) for mask in seen.masks]
        if any(part.sum() < 2 for part in parts):
            return None  # a two-coloured object shows both colours, touching
        window = Window.around(view, box[0], box[1], box[2] - box[0], box[3] - box[1])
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
            beside = any(same_colour(colour, near) for colour, _, _ in rival.parts() for near in ringed)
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
        window: Window,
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
        window: Window,
        view: CameraView,
        rival: ObjectLooks,
        blob: npt.NDArray[np.bool_],
        parts: list[FloatArray],
        seen: _Seen,
        colours: WindowColours,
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
            own = [index for index, (mine, _, _) in enumerate(seen.own_parts) if same_colour(mine, colour)]
            if own:
                seen_parts.append(parts[own[0]])
            elif not segmentable(colour):
                seen_parts.append(np.zeros(blob_flat.shape))  # a grey part: not seen, left to the fit
            else:
                seen_parts.append((colours.mask(colour) & ~blob_flat).astype(np.float64))
        blob_px = float(blob_flat.sum())
        other_px = sum(
            float(part.sum())
            for part, (colour, _, _) in zip(seen_parts, rival.parts(), strict=True)
            if not any(same_colour(colour, mine) for mine, _, _ in seen.own_parts)
        )
        explainable_px = sum(float(part.sum()) for part in seen_parts)
        if explainable_px / max(1.0, blob_px + other_px) <= beat:
            return 0.0  # even a perfect fit of its colours' pixels would not match better
        # what hides the rival: the declared colours it has not (this object's among them), as for this object
        hiding = [
            colour
            for colour in [*(mine for mine, _, _ in seen.own_parts), *seen.foreign_colours]
            if segmentable(colour) and not any(same_colour(colour, theirs) for theirs, _, _ in rival.parts())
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
        window: Window,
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
        window: Window,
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
        window: Window,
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


@dataclass(frozen=True)
class _Seen:
    """What one frame's search sees: HSV, each colour's mask and the blobs' labels, each over its part of the
    frame, and the colours that would make a blob another object's part."""

    hsv: Placed
    masks: list[Placed]
    labels: Placed
    partner_colours: list[tuple[float, float, float]]
    own_parts: list[tuple[tuple[float, float, float], float, float]]
    rivals: list[ObjectLooks]
    foreign_colours: list[tuple[float, float, float]]

    @property
    def shared(self) -> list[bool]:
        """Per own colour part, whether a rival has that colour too."""
        return [
            any(same_colour(colour, theirs) for rival in self.rivals for theirs, _, _ in rival.parts())
            for colour, _, _ in self.own_parts
        ]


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


def _near_silhouette(shares: FloatArray, shape: tuple[int, ...]) -> npt.NDArray[np.bool_]:
    """The pixels the predicted shape covers, grown by one pixel (its outline's antialiasing and rounding)."""
    covered = (shares.sum(axis=0) > 0.0).astype(np.uint8).reshape(shape)
    return np.asarray(cv2.dilate(covered, np.ones((3, 3), np.uint8)) > 0)


def _ring_colours(
    blob: npt.NDArray[np.bool_], colours: WindowColours, partners: list[tuple[float, float, float]]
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
