"""`nicol-app bench camera`: calibrating the eyes on simulated pictures, against the simulator's own lens and pose.

The simulator's eye is exact (`CamerasConfig.eye_model`: the ideal lens scaled to the fisheye frame, the eye where
the robot model puts it), so a calibration can be held to it. Two sets of pictures, both fisheye frames rendered
through that lens (`nicol.hardware.sim.fisheye`):

- board views for the lens: the board lying on the table, the camera held at varied places around it (varied
  distance, elevation and roll, the board anywhere up to `MAX_OFF_AXIS_RAD` off the axis), as a lab moves a board
  in front of the eye;
- head views for the eye's pose: the board lying still at a known place, the eye seeing it from the head at varied
  angles, as the real robot does for `nicol-app camera extrinsics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.model.camera import EyeModel, FisheyeLens, PoseOnHead
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES
from nicol.hardware.sim.config import CamerasConfig, SimConfig
from nicol.hardware.sim.fisheye import FisheyeRenderer
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.world import ObjectConfig, board_corners_m, calibration_board
from nicol.skills.vision.calibration import (
    BoardPlacement,
    BoardView,
    Chessboard,
    EyePose,
    HeadView,
    LensCalibration,
    UnusedView,
    board_views,
    calibrate_lens,
    locate_eye,
)

_console = Console(highlight=False, emoji=False)

BENCH_RESOLUTION_PX = (1024, 540)  # the simulator's default fisheye frame: the See3CAM's 4096 x 2160 scaled by 1/4
BOARD_SQUARES = (10, 7)  # 9 x 6 inner corners, OpenCV's classic board
BOARD_SQUARE_M = 0.03  # an A3 print
BOARD_MARGIN_M = 0.02
BOARD_XY_M = (0.55, 0.05)
BOARD_YAW_RAD = 0.25
MAX_OFF_AXIS_RAD = math.radians(55.0)  # how far off the axis a board view puts the board's middle
# The head views: yaw and pitch around looking at the table, the board within view of the left eye.
HEAD_VIEWS_RAD: tuple[tuple[float, float], ...] = (
    (0.0, 0.9),
    (0.25, 0.85),
    (-0.2, 0.95),
    (0.1, 0.7),
    (-0.1, 1.1),
    (0.35, 1.0),
    (-0.3, 0.8),
    (0.15, 1.15),
)


def bench_board(square_m: float = BOARD_SQUARE_M) -> ObjectConfig:
    return calibration_board(
        position_xy_m=BOARD_XY_M,
        squares=BOARD_SQUARES,
        square_m=square_m,
        yaw_rad=BOARD_YAW_RAD,
        margin_m=BOARD_MARGIN_M,
    )


def bench_chessboard(square_m: float = BOARD_SQUARE_M) -> Chessboard:
    return Chessboard((BOARD_SQUARES[0] - 1, BOARD_SQUARES[1] - 1), square_m)


def sim_eye_lens(resolution_px: tuple[int, int], eye: str = "left_eye") -> FisheyeLens:
    """The lens the simulator renders an eye's fisheye frames through, at that frame size."""
    model = CamerasConfig(eyes="fisheye", fisheye_resolution_px=resolution_px).eye_model(eye, EyeModel())
    assert model.lens is not None
    return model.lens


def board_placement(board: ObjectConfig) -> BoardPlacement:
    """Where a board declared in the world lies: the middle of its inner corners, its yaw."""
    middle = np.mean(np.array(board_corners_m(board)), axis=0)
    x, y, z = (float(value) for value in middle)
    return BoardPlacement((x, y, z), board.yaw_rad)


def _looking_at(eye_m: FloatArray, target_m: FloatArray, roll_rad: float) -> FloatArray:
    """An optical frame's rotation (x right, y down, z ahead) at `eye_m` looking at `target_m`, rolled about z."""
    ahead = (target_m - eye_m) / np.linalg.norm(target_m - eye_m)
    right = np.cross(ahead, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    down = np.cross(ahead, right)
    return np.asarray(np.stack([right, down, ahead], axis=1) @ Rotation.from_rotvec((0.0, 0.0, roll_rad)).as_matrix())


def board_view_poses(count: int, board: ObjectConfig, rng: np.random.Generator) -> list[FloatArray]:
    """Camera poses (4x4, optical frame, world) around a board lying on the table: 0.2 to 0.45 m from its middle,
    40 to 85 degrees above it, any roll, the board's middle up to `MAX_OFF_AXIS_RAD` off the axis."""
    middle = np.mean(np.array(board_corners_m(board)), axis=0)
    poses = []
    for _ in range(count):
        distance = rng.uniform(0.2, 0.45)
        elevation = rng.uniform(math.radians(40.0), math.radians(85.0))
        azimuth = rng.uniform(-math.pi, math.pi)
        ray = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth)])
        eye = middle + distance * np.array([*ray, math.sin(elevation)])
        rotation = _looking_at(eye, middle, rng.uniform(-math.pi, math.pi))
        off_axis, towards = math.sqrt(rng.uniform(0.0, 1.0)) * MAX_OFF_AXIS_RAD, rng.uniform(-math.pi, math.pi)
        rotation = (
            rotation
            @ Rotation.from_rotvec(off_axis * np.array([math.cos(towards), math.sin(towards), 0.0])).as_matrix()
        )
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation, eye
        poses.append(pose)
    return poses


def render_board_views(
    count: int, resolution_px: tuple[int, int] = BENCH_RESOLUTION_PX, seed: int = 0
) -> list[tuple[str, UInt8Array]]:
    """`count` named fisheye frames of the bench board, seen through the simulator's eye lens from varied places."""
    board = bench_board()
    world = SimWorld(SimConfig(objects=[board], seed=seed))
    try:
        renderer = FisheyeRenderer(world, sim_eye_lens(resolution_px), resolution_px)
        poses = board_view_poses(count, board, np.random.default_rng(seed))
        return [(f"board_{index:02d}.png", renderer.render(pose)) for index, pose in enumerate(poses)]
    finally:
        world.close()


@dataclass(frozen=True)
class HeadPictures:
    """Fisheye frames an eye took of the still board at head angles, and what the simulator knows of them."""

    frames: list[tuple[str, UInt8Array]]
    head_rad: list[tuple[float, float]]
    placement: BoardPlacement
    true_pose_on_head: PoseOnHead


def render_head_views(
    head_rad: Sequence[tuple[float, float]] = HEAD_VIEWS_RAD,
    resolution_px: tuple[int, int] = BENCH_RESOLUTION_PX,
    eye: str = "left_eye",
) -> HeadPictures:
    """The eye's fisheye frames of the bench board at each head pose, rendered where the simulator puts the eye."""
    board = bench_board()
    world = SimWorld(SimConfig(objects=[board]))
    try:
        renderer = FisheyeRenderer(world, sim_eye_lens(resolution_px, eye), resolution_px)
        frames = []
        for index, (yaw, pitch) in enumerate(head_rad):
            world.reset_joints({"joint_head_z": yaw, "joint_head_y": pitch})
            pose = world.frame_pose(EYE_CAMERA_FRAMES[eye])
            transform = np.eye(4)
            transform[:3, :3], transform[:3, 3] = pose.rotation, pose.position_m
            frames.append((f"head_{index:02d}.png", renderer.render(transform)))
    finally:
        world.close()
    truth = CamerasConfig(eyes="fisheye", fisheye_resolution_px=resolution_px).eye_model(eye, EyeModel()).pose_on_head
    assert truth is not None
    return HeadPictures(frames, list(head_rad), board_placement(board), truth)


def lens_errors(lens: FisheyeLens, truth: FisheyeLens) -> dict[str, float]:
    """The calibrated lens against the true one: focal lengths [% off], principal point [px off]."""
    return {
        "fx_pct": 100.0 * (lens.fx_px / truth.fx_px - 1.0),
        "fy_pct": 100.0 * (lens.fy_px / truth.fy_px - 1.0),
        "cx_px": lens.cx_px - truth.cx_px,
        "cy_px": lens.cy_px - truth.cy_px,
    }


def pose_errors(found: PoseOnHead, truth: PoseOnHead) -> tuple[float, float]:
    """How far a found pose on the head lies from the true one: [mm] and [degrees]."""
    first, second = found.matrix(), truth.matrix()
    distance = float(np.linalg.norm(first[:3, 3] - second[:3, 3]))
    angle = float(Rotation.from_matrix(first[:3, :3].T @ second[:3, :3]).magnitude())
    return distance * 1000.0, math.degrees(angle)


def calibrate_views(frames: Sequence[tuple[str, UInt8Array]], board: Chessboard) -> LensCalibration:
    views, unused, resolution = board_views(frames, board)
    assert resolution is not None
    return calibrate_lens(views, board, resolution, unused=unused)


def locate_on_head(pictures: HeadPictures, board: Chessboard, lens: FisheyeLens, eye: str = "left_eye") -> EyePose:
    found, unused, _ = board_views(pictures.frames, board)
    heads = dict(zip((name for name, _ in pictures.frames), pictures.head_rad, strict=True))
    views = [HeadView(BoardView(view.name, view.corners_px), heads[view.name]) for view in found]
    return locate_eye(views, board, pictures.placement, lens, eye, unused=unused)


def _print_unused(unused: Sequence[UnusedView]) -> None:
    for item in unused:
        _console.print(f"  not used: {item.name}: {item.reason}", soft_wrap=True)


def bench_camera(
    views: Annotated[int, typer.Option("--views", min=4, max=100, help="board views for the lens")] = 20,
    width_px: Annotated[int, typer.Option("--width", min=64, max=4096, help="fisheye frame width [px]")] = 1024,
    height_px: Annotated[int, typer.Option("--height", min=32, max=4096, help="fisheye frame height [px]")] = 540,
    seed: Annotated[int, typer.Option("--seed", help="where the board views are taken from")] = 0,
) -> None:
    """Calibrate the simulated left eye's lens from board views and its pose on the head from head views, and
    compare both with the simulator's own (targets: focal lengths within 0.5 %, RMS <= 0.3 px, pose within 2 mm
    and 0.2 degrees)."""
    resolution = (width_px, height_px)
    board = bench_chessboard()
    started = time.perf_counter()
    frames = render_board_views(views, resolution, seed)
    rendered_s = time.perf_counter() - started
    started = time.perf_counter()
    calibration = calibrate_views(frames, board)
    calibrated_s = time.perf_counter() - started
    truth = sim_eye_lens(resolution)
    errors = lens_errors(calibration.lens, truth)
    used = len(calibration.view_rms_px)
    table = Table(title=f"lens from {used} of {views} board views at {width_px}x{height_px} px")
    for column in ("", "calibrated", "simulator's", "off"):
        table.add_column(column, justify="right")
    lens = calibration.lens
    table.add_row("fx [px]", f"{lens.fx_px:.3f}", f"{truth.fx_px:.3f}", f"{errors['fx_pct']:+.3f} %")
    table.add_row("fy [px]", f"{lens.fy_px:.3f}", f"{truth.fy_px:.3f}", f"{errors['fy_pct']:+.3f} %")
    table.add_row("cx [px]", f"{lens.cx_px:.3f}", f"{truth.cx_px:.3f}", f"{errors['cx_px']:+.3f} px")
    table.add_row("cy [px]", f"{lens.cy_px:.3f}", f"{truth.cy_px:.3f}", f"{errors['cy_px']:+.3f} px")
    table.add_row("k1..k4", " ".join(f"{value:+.4f}" for value in lens.k), "0 0 0 0", "")
    table.add_row("RMS [px]", f"{calibration.rms_px:.3f}", "", "")
    _console.print(table)
    _print_unused(calibration.unused)
    started = time.perf_counter()
    pictures = render_head_views(resolution_px=resolution)
    head_rendered_s = time.perf_counter() - started
    started = time.perf_counter()
    found = locate_on_head(pictures, board, calibration.lens)
    located_s = time.perf_counter() - started
    distance_mm, angle_deg = pose_errors(found.pose_on_head, pictures.true_pose_on_head)
    _console.print(
        f"eye on {found.mount_link} from {len(found.views)} of {len(pictures.frames)} head views: "
        f"{distance_mm:.2f} mm and {angle_deg:.3f} degrees from the simulator's, reprojection "
        f"{found.reprojection_px:.3f} px RMS; per view spread up to {max(v.spread_mm for v in found.views):.1f} mm, "
        f"{max(v.spread_deg for v in found.views):.2f} degrees",
        soft_wrap=True,
    )
    _print_unused(found.unused)
    _console.print(
        f"time: rendering {rendered_s:.1f} s + {head_rendered_s:.1f} s, calibration {calibrated_s:.2f} s, "
        f"extrinsics {located_s:.2f} s"
    )
