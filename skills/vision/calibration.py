"""Calibrating an eye: its fisheye lens from chessboard pictures, and where it sits on the head.

Pure functions over frames and corner lists, so every step is testable on simulated views; `nicol-app camera
calibrate` and `nicol-app camera extrinsics` read the pictures and write the robot.yaml fragments.

- `find_board`: the board's inner corners in a frame (`cv2.findChessboardCornersSB`, else
  `cv2.findChessboardCorners` refined by `cv2.cornerSubPix`), pixel centres at integers as OpenCV counts them.
- `calibrate_lens`: OpenCV's fisheye calibration over the views (`cv2.fisheye.calibrate`, started from the nominal
  lens: an equidistant lens whose field's circle fits the frame's height, which a 202 degree lens on NICOL's sensor
  nearly is); a view the calibration finds ill-conditioned is left out by name and the calibration run again.
- `locate_eye`: the board lying at a known place, the head at known angles: each view's camera pose from the
  undistorted corners (`cv2.fisheye.undistortPoints`, `cv2.solvePnP`), carried into the head link through the head's
  forward kinematics, the poses averaged (rotations by `Rotation.mean`) and refined on every view's corners at once.

The board's frame: its origin at the middle of the inner corners, x along the first count of `--board`, y along the
second, z out of the printed face; its corners x fastest, then y (`Chessboard.object_points`). The corners a frame
gives may come in another of the grid's orders (turned 180 degrees, or mirrored as OpenCV counts the other way
round): the lens does not care, the eye's pose takes the order in which the camera sees the printed face from
above and that puts the eye nearest where the robot model has it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.model.camera import EYE_FISHEYE_FOV_RAD, EyeModel, FisheyeLens, PoseOnHead
from nicol.skills.vision.detector import VisionError

IndexArray = npt.NDArray[np.intp]
MIN_CALIBRATION_VIEWS = 4  # fewer leave the lens's eight numbers poorly held (20 or so, all over the frame, is good)
MIN_EXTRINSICS_VIEWS = 1
# OpenCV's fisheye model projects through x/z: a corner at 90 degrees or more off the axis cannot be used, and one
# near it breaks the calibration's start; corners beyond this (by the nominal lens) leave their view out.
MAX_OFF_AXIS_RAD = math.radians(80.0)
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
_CALIBRATION_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)
_ILL_CONDITIONED = re.compile(r"CALIB_CHECK_COND.*input array (\d+)")
# An order of the corners that puts the eye this far from where the robot model has it is not the board's.
PRIOR_REACH_M = 0.15
PRIOR_REACH_RAD = math.radians(30.0)


class CalibrationError(VisionError):
    """A calibration that cannot be made: too few usable views, a board that is not where it is said to be."""


@dataclass(frozen=True)
class Chessboard:
    """A printed chessboard: its inner corners (along x, along y: what `cv2.findChessboardCorners` is asked for)
    and the edge of one square [m]."""

    inner_corners: tuple[int, int]
    square_m: float

    def __post_init__(self) -> None:
        if min(self.inner_corners) < 2 or max(self.inner_corners) > 40:
            raise CalibrationError(f"a chessboard has 2 to 40 inner corners each way, got {self.inner_corners}")
        if not 0.001 <= self.square_m <= 0.5:
            raise CalibrationError(f"a square's edge lies within 1..500 mm, got {self.square_m * 1000:g} mm")

    @property
    def corner_count(self) -> int:
        return self.inner_corners[0] * self.inner_corners[1]

    def object_points(self) -> FloatArray:
        """The inner corners in the board's frame (N, 3) [m]: centred, x fastest, then y, on z = 0."""
        columns, rows = self.inner_corners
        x = (np.arange(columns) - (columns - 1) / 2.0) * self.square_m
        y = (np.arange(rows) - (rows - 1) / 2.0) * self.square_m
        grid_x, grid_y = np.meshgrid(x, y)
        return np.stack([grid_x.ravel(), grid_y.ravel(), np.zeros(grid_x.size)], axis=1)

    def orders(self) -> list[IndexArray]:
        """The four orders the grid's corners can be given in (as is, turned 180 degrees, each way mirrored): index
        arrays into a found corner list that put it in `object_points`' order."""
        columns, rows = self.inner_corners
        grid = np.arange(self.corner_count).reshape(rows, columns)
        return [grid.ravel(), grid[::-1, ::-1].ravel(), grid[:, ::-1].ravel(), grid[::-1, :].ravel()]


@dataclass(frozen=True)
class BoardView:
    """A picture's name and the board's inner corners found in it (N, 2) [px, OpenCV's convention]."""

    name: str
    corners_px: FloatArray


@dataclass(frozen=True)
class UnusedView:
    """A picture that could not be used, and why (one line)."""

    name: str
    reason: str


def _gray(frame: UInt8Array) -> UInt8Array:
    if frame.ndim == 2:
        return frame
    return np.asarray(cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), dtype=np.uint8)


def find_board(frame: UInt8Array, board: Chessboard) -> FloatArray | None:
    """The board's inner corners (N, 2) [px, pixel centres at integers] in a frame (RGB or grey), None where no
    whole board is seen. `cv2.findChessboardCornersSB` first: on the simulator's fisheye frames its corners lie
    0.13 px RMS from the true ones, against 0.28 px for `cv2.findChessboardCorners` refined by `cv2.cornerSubPix`,
    which is the fallback (its refinement window follows the squares' size in the picture)."""
    gray = _gray(frame)
    found, corners = cv2.findChessboardCornersSB(gray, board.inner_corners, flags=cv2.CALIB_CB_ACCURACY)
    if found and corners is not None:
        return np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.inner_corners, flags=flags)
    if not found or corners is None:
        return None
    corners = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    grid = corners.reshape(board.inner_corners[1], board.inner_corners[0], 2)
    spacing_px = min(
        float(np.linalg.norm(np.diff(grid, axis=1), axis=2).min()),
        float(np.linalg.norm(np.diff(grid, axis=0), axis=2).min()),
    )
    half = int(np.clip(spacing_px * 0.4, 2, 11))
    refined = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return np.asarray(refined, dtype=np.float64).reshape(-1, 2)


def board_views(
    frames: Sequence[tuple[str, UInt8Array]], board: Chessboard
) -> tuple[list[BoardView], list[UnusedView], tuple[int, int] | None]:
    """The boards found in named frames, the frames that cannot be used (another size than most of them, no board
    found) and the frames' size (width, height; None without frames)."""
    if not frames:
        return [], [], None
    sizes = [(frame.shape[1], frame.shape[0]) for _, frame in frames]
    resolution = max(set(sizes), key=lambda size: (sizes.count(size), size))
    views: list[BoardView] = []
    unused: list[UnusedView] = []
    for (name, frame), size in zip(frames, sizes, strict=True):
        if size != resolution:
            unused.append(
                UnusedView(
                    name, f"{size[0]}x{size[1]} px, another size than the others ({resolution[0]}x{resolution[1]})"
                )
            )
            continue
        corners = find_board(frame, board)
        if corners is None:
            columns, rows = board.inner_corners
            unused.append(UnusedView(name, f"no whole {columns}x{rows} board found"))
            continue
        views.append(BoardView(name, corners))
    return views, unused, resolution


@dataclass(frozen=True)
class LensCalibration:
    """A calibrated lens at `resolution_px`, its RMS reprojection error [px] over all corners, each used view's
    RMS [px], and the views left out."""

    lens: FisheyeLens
    resolution_px: tuple[int, int]
    rms_px: float
    view_rms_px: dict[str, float]
    unused: list[UnusedView]


def _fisheye_calibrate(
    views: Sequence[BoardView],
    board: Chessboard,
    resolution_px: tuple[int, int],
    guess: FisheyeLens,
    fixed_lens: bool = False,
) -> tuple[float, FloatArray, FloatArray, list[FloatArray], list[FloatArray]]:
    objects = [board.object_points().reshape(-1, 1, 3)] * len(views)
    images = [view.corners_px.reshape(-1, 1, 2) for view in views]
    flags = (
        cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC
        | cv2.fisheye.CALIB_CHECK_COND
        | cv2.fisheye.CALIB_FIX_SKEW
        | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
        | (cv2.fisheye.CALIB_FIX_INTRINSIC if fixed_lens else 0)
    )
    rms, matrix, coefficients, rotations, translations = cv2.fisheye.calibrate(
        objects,
        images,
        resolution_px,
        guess.camera_matrix(),
        guess.coefficients(),
        flags=flags,
        criteria=_CALIBRATION_CRITERIA,
    )
    return (
        float(rms),
        np.asarray(matrix, dtype=np.float64),
        np.asarray(coefficients, dtype=np.float64),
        [np.asarray(rotation, dtype=np.float64) for rotation in rotations],
        [np.asarray(translation, dtype=np.float64) for translation in translations],
    )


_ILL_CONDITIONED_REASON = "ill-conditioned in the calibration (the board too small, far or oblique in it)"


def _refused_alone(
    views: Sequence[BoardView], board: Chessboard, resolution_px: tuple[int, int], guess: FisheyeLens
) -> list[BoardView]:
    """The views OpenCV cannot place even alone with the lens held at the guess (an error that names no view, e.g.
    its start failing on a board near the edge of the field)."""
    refused = []
    for view in views:
        try:
            _fisheye_calibrate([view], board, resolution_px, guess, fixed_lens=True)
        except cv2.error:
            refused.append(view)
    return refused


def calibrate_lens(
    views: Sequence[BoardView],
    board: Chessboard,
    resolution_px: tuple[int, int],
    field_of_view_rad: float = EYE_FISHEYE_FOV_RAD,
    unused: Sequence[UnusedView] = (),
) -> LensCalibration:
    """OpenCV's fisheye calibration over the views; an ill-conditioned view is left out and the calibration run
    again without it. Fewer than `MIN_CALIBRATION_VIEWS` usable views raise `CalibrationError`."""
    left_out = list(unused)
    guess = FisheyeLens.ideal(*resolution_px, field_of_view_rad)
    kept = []
    for view in views:
        off_axis_rad = float(np.nanmax(np.arccos(np.clip(guess.directions(*view.corners_px.T)[:, 2], -1.0, 1.0))))
        if off_axis_rad > MAX_OFF_AXIS_RAD:
            left_out.append(
                UnusedView(
                    view.name,
                    f"the board reaches {math.degrees(off_axis_rad):.0f} degrees off the axis, beyond the "
                    f"{math.degrees(MAX_OFF_AXIS_RAD):.0f} OpenCV's fisheye calibration can use",
                )
            )
        else:
            kept.append(view)
    while True:
        if len(kept) < MIN_CALIBRATION_VIEWS:
            dropped = left_out[len(unused) :]
            also = (
                "; left out here: " + ", ".join(f"{view.name} ({view.reason})" for view in dropped) if dropped else ""
            )
            raise CalibrationError(
                f"{len(kept)} usable view{'s' if len(kept) != 1 else ''} of the board, a calibration needs at least "
                f"{MIN_CALIBRATION_VIEWS} (20 or so, the board all over the frame, is good){also}"
            )
        try:
            rms, matrix, coefficients, rotations, translations = _fisheye_calibrate(kept, board, resolution_px, guess)
        except cv2.error as error:
            match = _ILL_CONDITIONED.search(str(error))
            if match is not None and int(match.group(1)) < len(kept):
                bad = kept.pop(int(match.group(1)))
                left_out.append(UnusedView(bad.name, _ILL_CONDITIONED_REASON))
                continue
            refused = _refused_alone(kept, board, resolution_px, guess)
            if not refused:
                gist = str(error).strip().splitlines()[-1]
                raise CalibrationError(f"the fisheye calibration failed: {gist}") from None
            left_out += [UnusedView(view.name, _ILL_CONDITIONED_REASON) for view in refused]
            kept = [view for view in kept if view not in refused]
            continue
        break
    k = tuple(float(value) for value in np.asarray(coefficients).ravel()[:4])
    lens = FisheyeLens(
        float(matrix[0, 0]),
        float(matrix[1, 1]),
        float(matrix[0, 2]),
        float(matrix[1, 2]),
        (k[0], k[1], k[2], k[3]),
        field_of_view_rad,
    )
    view_rms: dict[str, float] = {}
    points = board.object_points().reshape(-1, 1, 3)
    for view, rotation, translation in zip(kept, rotations, translations, strict=True):
        projected, _ = cv2.fisheye.projectPoints(points, rotation, translation, matrix, coefficients)
        residual = projected.reshape(-1, 2) - view.corners_px
        view_rms[view.name] = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    return LensCalibration(lens, resolution_px, rms, view_rms, left_out)


# --- where the eye sits on the head ------------------------------------------------------------------------------


@dataclass(frozen=True)
class BoardPlacement:
    """Where the board lies: the middle of its inner corners [m, world] and its yaw about the world's z [rad] (the
    board's x along the world's x at 0), printed face up."""

    position_m: tuple[float, float, float]
    yaw_rad: float

    def matrix(self) -> FloatArray:
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_euler("z", self.yaw_rad).as_matrix()
        pose[:3, 3] = self.position_m
        return pose


@dataclass(frozen=True)
class HeadView:
    """A picture's board corners and the head's angles (yaw, pitch) [rad] it was taken at."""

    view: BoardView
    head_rad: tuple[float, float]


@dataclass(frozen=True)
class ViewPose:
    """One picture's estimate: the eye's pose on the head from it alone, how far it lies from the combined pose
    [mm, degrees], and the picture's reprojection error under the combined pose [px RMS]."""

    name: str
    on_head: FloatArray
    spread_mm: float
    spread_deg: float
    reprojection_px: float


@dataclass(frozen=True)
class EyePose:
    """The eye's pose on its head link from every usable picture, each picture's estimate, the pictures left out."""

    pose_on_head: PoseOnHead
    mount_link: str
    views: list[ViewPose]
    unused: list[UnusedView]

    @property
    def reprojection_px(self) -> float:
        """The RMS reprojection error [px] over every used picture's corners."""
        return float(np.sqrt(np.mean([view.reprojection_px**2 for view in self.views])))


def _transform(rotation: FloatArray, translation: FloatArray) -> FloatArray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, np.asarray(translation, dtype=np.float64).ravel()
    return pose


def _board_in_camera(corners_px: FloatArray, points_m: FloatArray, lens: FisheyeLens) -> tuple[FloatArray, float]:
    """The board's pose in the camera (4x4) from its corners: PnP on the undistorted points, refined on the lens's
    own projection; and its RMS reprojection error [px]."""
    normalised = cv2.fisheye.undistortPoints(corners_px.reshape(-1, 1, 2), lens.camera_matrix(), lens.coefficients())
    ok, rvec, tvec = cv2.solvePnP(points_m, normalised.reshape(-1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return np.full((4, 4), np.nan), math.inf
    start = np.concatenate([np.asarray(rvec).ravel(), np.asarray(tvec).ravel()])

    def residual(parameters: FloatArray) -> FloatArray:
        rotation = Rotation.from_rotvec(parameters[:3]).as_matrix()
        local = points_m @ rotation.T + parameters[3:]
        return np.asarray(lens.pixels(local) - corners_px, dtype=np.float64).ravel()

    fitted = least_squares(residual, start, method="lm")
    rms = float(np.sqrt(np.mean(np.sum(fitted.fun.reshape(-1, 2) ** 2, axis=1))))
    return _transform(Rotation.from_rotvec(fitted.x[:3]).as_matrix(), fitted.x[3:]), rms


def _pose_gap(first: FloatArray, second: FloatArray) -> tuple[float, float]:
    """(distance [m], angle [rad]) between two poses."""
    distance = float(np.linalg.norm(first[:3, 3] - second[:3, 3]))
    angle = float(Rotation.from_matrix(first[:3, :3].T @ second[:3, :3]).magnitude())
    return distance, angle


def locate_eye(
    views: Sequence[HeadView],
    board: Chessboard,
    placement: BoardPlacement,
    lens: FisheyeLens,
    eye: str,
    eyes: EyeModel | None = None,
    unused: Sequence[UnusedView] = (),
) -> EyePose:
    """The eye's pose on its head link (`EyeModel.mount_link`) from pictures of the board lying at `placement`,
    each taken at known head angles: per picture the camera's pose in the board's frame, carried into the head
    link, then the poses averaged and refined on every picture's corners at once. A picture whose board cannot be
    put within reach of where the robot model has the eye is left out by name."""
    eyes = eyes or EyeModel()
    model_pose = eyes.model_pose_on_head(eye).matrix()
    points_m = board.object_points()
    board_world = placement.matrix()
    left_out = list(unused)
    estimates: list[tuple[HeadView, FloatArray, FloatArray]] = []  # the view, its corners in order, eye on head
    for item in views:
        mount = eyes.mount_pose(eye, item.head_rad)
        best: tuple[float, FloatArray, FloatArray] | None = None
        for order in board.orders():
            corners = item.view.corners_px[order]
            board_in_camera, rms = _board_in_camera(corners, points_m, lens)
            if not math.isfinite(rms):
                continue
            camera_in_board = np.linalg.inv(board_in_camera)
            if camera_in_board[2, 3] <= 0.0:  # the printed face is seen from above only
                continue
            on_head = np.linalg.inv(mount) @ board_world @ camera_in_board
            distance, angle = _pose_gap(on_head, model_pose)
            if distance > PRIOR_REACH_M or angle > PRIOR_REACH_RAD:
                continue
            score = distance / PRIOR_REACH_M + angle / PRIOR_REACH_RAD + rms
            if best is None or score < best[0]:
                best = (score, corners, on_head)
        if best is None:
            left_out.append(
                UnusedView(
                    item.view.name,
                    f"the board seen here puts the eye more than {PRIOR_REACH_M * 1000:.0f} mm or "
                    f"{math.degrees(PRIOR_REACH_RAD):.0f} degrees from where the robot model has it "
                    "(check --board-pose and --head)",
                )
            )
            continue
        estimates.append((item, best[1], best[2]))
    if len(estimates) < MIN_EXTRINSICS_VIEWS:
        misplaced = len(left_out) - len(unused)
        why = f": {misplaced} put the eye too far from where the robot model has it" if misplaced else ""
        raise CalibrationError(f"no picture of the board could place the eye on the head{why}")
    mean_rotation = Rotation.from_matrix(np.array([pose[:3, :3] for _, _, pose in estimates])).mean()
    mean_translation = np.mean([pose[:3, 3] for _, _, pose in estimates], axis=0)
    board_from_world = np.linalg.inv(board_world)
    mounts_in_board = [board_from_world @ eyes.mount_pose(eye, item.head_rad) for item, _, _ in estimates]

    def residual(parameters: FloatArray) -> FloatArray:
        on_head = _transform(Rotation.from_rotvec(parameters[:3]).as_matrix(), parameters[3:])
        gaps = []
        for (_, corners, _), mount_in_board in zip(estimates, mounts_in_board, strict=True):
            board_in_camera = np.linalg.inv(mount_in_board @ on_head)
            local = points_m @ board_in_camera[:3, :3].T + board_in_camera[:3, 3]
            gaps.append(lens.pixels(local) - corners)
        return np.asarray(np.concatenate(gaps), dtype=np.float64).ravel()

    start = np.concatenate([mean_rotation.as_rotvec(), mean_translation])
    fitted = least_squares(residual, start, method="lm")
    combined = _transform(Rotation.from_rotvec(fitted.x[:3]).as_matrix(), fitted.x[3:])
    gaps = fitted.fun.reshape(len(estimates), -1, 2)
    per_view = []
    for (item, _, on_head), gap in zip(estimates, gaps, strict=True):
        distance, angle = _pose_gap(on_head, combined)
        rms = float(np.sqrt(np.mean(np.sum(gap**2, axis=1))))
        per_view.append(ViewPose(item.view.name, on_head, distance * 1000.0, math.degrees(angle), rms))
    return EyePose(PoseOnHead.from_matrix(combined), eyes.mount_link(eye), per_view, left_out)
