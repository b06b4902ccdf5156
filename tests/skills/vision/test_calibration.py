"""Calibrating an eye on simulated fisheye pictures: the lens against the simulator's, the eye's pose on the head
against where the simulator puts it, and the views that cannot be used, each named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.model.camera import EyeModel, FisheyeLens
from nicol.hardware.world import board_corners_m
from nicol.lab.camera_bench import (
    HeadPictures,
    bench_board,
    bench_chessboard,
    board_view_poses,
    lens_errors,
    pose_errors,
    render_board_views,
    render_head_views,
    sim_eye_lens,
)
from nicol.skills.vision.calibration import (
    BoardPlacement,
    BoardView,
    CalibrationError,
    HeadView,
    LensCalibration,
    board_views,
    calibrate_lens,
    find_board,
    locate_eye,
)

RESOLUTION_PX = (1024, 540)
BOARD = bench_chessboard()


@pytest.fixture(scope="module")
def frames() -> list[tuple[str, UInt8Array]]:
    return render_board_views(9, RESOLUTION_PX, seed=0)


@pytest.fixture(scope="module")
def calibration(frames: list[tuple[str, UInt8Array]]) -> LensCalibration:
    views, unused, resolution = board_views(frames, BOARD)
    assert resolution == RESOLUTION_PX and not unused
    return calibrate_lens(views, BOARD, RESOLUTION_PX)


@pytest.fixture(scope="module")
def head_pictures() -> HeadPictures:
    return render_head_views(((0.0, 0.9), (0.25, 0.85), (-0.2, 0.95), (0.1, 0.7), (-0.1, 1.1)), RESOLUTION_PX)


@pytest.fixture(scope="module")
def head_views(head_pictures: HeadPictures) -> list[HeadView]:
    """The head pictures' corners, found once."""
    found, unused, _ = board_views(head_pictures.frames, BOARD)
    assert not unused
    return [HeadView(view, head) for view, head in zip(found, head_pictures.head_rad, strict=True)]


def test_the_lens_comes_out_as_the_simulator_renders_it(calibration: LensCalibration) -> None:
    errors = lens_errors(calibration.lens, sim_eye_lens(RESOLUTION_PX))
    assert abs(errors["fx_pct"]) < 1.0 and abs(errors["fy_pct"]) < 1.0, errors
    assert abs(errors["cx_px"]) < 1.5 and abs(errors["cy_px"]) < 1.5, errors
    assert calibration.rms_px < 0.3
    assert len(calibration.view_rms_px) + len(calibration.unused) == 9 and len(calibration.view_rms_px) >= 6
    assert max(calibration.view_rms_px.values()) < 0.5


def test_the_corners_found_lie_where_the_lens_projects_the_board(frames: list[tuple[str, UInt8Array]]) -> None:
    board = bench_board()
    lens = sim_eye_lens(RESOLUTION_PX)
    pose = board_view_poses(1, board, np.random.default_rng(0))[0]  # the first view's camera
    expected = lens.pixels((np.array(board_corners_m(board)) - pose[:3, 3]) @ pose[:3, :3])
    found = find_board(frames[0][1], BOARD)
    assert found is not None and found.shape == (BOARD.corner_count, 2)
    nearest = np.linalg.norm(found[:, None] - expected[None], axis=2).min(axis=1)
    assert np.sqrt(np.mean(nearest**2)) < 0.3


def test_the_eye_is_found_where_the_simulator_puts_it(head_pictures: HeadPictures, head_views: list[HeadView]) -> None:
    found = locate_eye(head_views, BOARD, head_pictures.placement, sim_eye_lens(RESOLUTION_PX), "left_eye")
    distance_mm, angle_deg = pose_errors(found.pose_on_head, head_pictures.true_pose_on_head)
    assert distance_mm < 2.0 and angle_deg < 0.2, (distance_mm, angle_deg)
    assert found.mount_link == "face_link" and len(found.views) == 5 and not found.unused
    assert found.reprojection_px < 0.3
    assert all(view.spread_mm < 15.0 and view.spread_deg < 1.5 for view in found.views)


def test_the_eye_is_found_with_the_calibrated_lens(
    head_pictures: HeadPictures, head_views: list[HeadView], calibration: LensCalibration
) -> None:
    found = locate_eye(head_views, BOARD, head_pictures.placement, calibration.lens, "left_eye")
    distance_mm, angle_deg = pose_errors(found.pose_on_head, head_pictures.true_pose_on_head)
    assert distance_mm < 5.0 and angle_deg < 0.3, (distance_mm, angle_deg)


def test_any_order_of_the_corners_gives_the_same_pose(head_pictures: HeadPictures, head_views: list[HeadView]) -> None:
    """OpenCV may give the grid turned 180 degrees or counted the other way: the pose does not care."""
    lens = sim_eye_lens(RESOLUTION_PX)
    name, corners = head_views[0].view.name, head_views[0].view.corners_px
    poses = []
    for order in BOARD.orders():
        view = HeadView(BoardView(name, corners[order]), head_pictures.head_rad[0])
        poses.append(locate_eye([view], BOARD, head_pictures.placement, lens, "left_eye").pose_on_head)
    for pose in poses[1:]:
        assert pose_errors(pose, poses[0]) == pytest.approx((0.0, 0.0), abs=1e-3)


def test_a_board_not_where_it_is_said_to_be_is_refused(head_pictures: HeadPictures, head_views: list[HeadView]) -> None:
    x, y, z = head_pictures.placement.position_m
    elsewhere = BoardPlacement((x + 0.3, y, z), head_pictures.placement.yaw_rad)
    view = head_views[0]
    corners = view.view.corners_px
    with pytest.raises(CalibrationError, match="no picture of the board could place the eye"):
        locate_eye([view], BOARD, elsewhere, sim_eye_lens(RESOLUTION_PX), "left_eye")
    found = locate_eye(
        [view, HeadView(BoardView("second", corners), head_pictures.head_rad[0])],
        BOARD,
        head_pictures.placement,
        sim_eye_lens(RESOLUTION_PX),
        "left_eye",
    )
    assert len(found.views) == 2
    wrong_head = HeadView(BoardView("wrong_head.png", corners), (0.8, 0.2))
    found = locate_eye([view, wrong_head], BOARD, head_pictures.placement, sim_eye_lens(RESOLUTION_PX), "left_eye")
    assert [item.name for item in found.unused] == ["wrong_head.png"]
    assert "check --board-pose and --head" in found.unused[0].reason


def _synthetic_views(lens: FisheyeLens, count: int, seed: int) -> list[BoardView]:
    """Exact corners (a little noise) of the bench board seen from the bench's camera poses."""
    board = bench_board()
    rng = np.random.default_rng(seed)
    corners = np.array(board_corners_m(board))
    views = []
    for index, pose in enumerate(board_view_poses(count, board, rng)):
        pixels = lens.pixels((corners - pose[:3, 3]) @ pose[:3, :3])
        views.append(BoardView(f"view_{index}.png", pixels + rng.normal(0.0, 0.05, pixels.shape)))
    return views


def test_too_few_views_are_one_error() -> None:
    lens = sim_eye_lens(RESOLUTION_PX)
    with pytest.raises(CalibrationError, match="3 usable views of the board, a calibration needs at least 4"):
        calibrate_lens(_synthetic_views(lens, 3, seed=1), BOARD, RESOLUTION_PX)


def test_a_board_reaching_past_the_models_reach_is_left_out_by_name() -> None:
    lens = sim_eye_lens(RESOLUTION_PX)
    views = _synthetic_views(lens, 8, seed=2)
    # The board nearly beside the camera: its corners 80 to 88 degrees off the axis.
    theta = np.linspace(math.radians(80.5), math.radians(88.0), BOARD.corner_count)
    edge = np.stack([lens.cx_px + lens.fx_px * theta, np.full_like(theta, lens.cy_px)], axis=1)
    calibration = calibrate_lens([*views, BoardView("beside.png", edge)], BOARD, RESOLUTION_PX)
    assert [item.name for item in calibration.unused] == ["beside.png"]
    assert "88 degrees off the axis" in calibration.unused[0].reason
    assert abs(lens_errors(calibration.lens, lens)["fx_pct"]) < 0.5


def test_an_ill_conditioned_view_is_left_out_and_the_calibration_run_again() -> None:
    lens = sim_eye_lens(RESOLUTION_PX)
    views = _synthetic_views(lens, 8, seed=3)
    # A board seen edge on: every corner on one line, which no pose can be started from.
    line = np.stack([np.linspace(400.0, 600.0, BOARD.corner_count), np.full(BOARD.corner_count, 260.0)], axis=1)
    calibration = calibrate_lens([*views[:4], BoardView("edge_on.png", line), *views[4:]], BOARD, RESOLUTION_PX)
    assert [item.name for item in calibration.unused] == ["edge_on.png"]
    assert "ill-conditioned" in calibration.unused[0].reason
    assert len(calibration.view_rms_px) == 8 and calibration.rms_px < 0.1


def test_pictures_of_another_size_or_without_a_board_are_named(frames: list[tuple[str, UInt8Array]]) -> None:
    blank = np.full((540, 1024, 3), 200, dtype=np.uint8)
    small = np.zeros((270, 512, 3), dtype=np.uint8)
    views, unused, resolution = board_views([frames[0], ("blank.png", blank), ("small.png", small)], BOARD)
    assert resolution == RESOLUTION_PX and [view.name for view in views] == [frames[0][0]]
    assert [(item.name, item.reason) for item in unused] == [
        ("blank.png", "no whole 9x6 board found"),
        ("small.png", "512x270 px, another size than the others (1024x540)"),
    ]


def test_the_mount_pose_carries_the_model_pose_to_the_eye() -> None:
    eyes = EyeModel()
    head = (0.2, 0.7)
    on_head = eyes.model_pose_on_head("left_eye")
    assert np.allclose(eyes.mount_pose("left_eye", head) @ on_head.matrix(), eyes.pose("left_eye", head), atol=1e-9)
