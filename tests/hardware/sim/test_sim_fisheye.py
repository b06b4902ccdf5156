"""The simulator's eyes through the fisheye lens: rendered from a cube of pinhole renders, rectified as the real eyes'
frames are; and the calibration board, whose printed corners lie where `board_corners_m` says."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.model.camera import EyeModel, FisheyeLens
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.fisheye import render_fisheye
from nicol.hardware.sim.parts import SimFisheyeEye
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ChessboardConfig, ObjectConfig, board_corners_m, calibration_board, grasp_object

EYE = CameraConfig(width_px=320, height_px=240, horizontal_fov_rad=1.6, near_m=0.03)
CUP = grasp_object((0.45, -0.2), name="cup")
BOARD = calibration_board(position_xy_m=(0.66, 0.06), squares=(7, 5), square_m=0.045, yaw_rad=0.3)


def red(frame: UInt8Array) -> np.ndarray:
    r, g, b = (frame[..., channel].astype(int) for channel in range(3))
    return (r > 120) & (g < 80) & (b < 80)


@pytest.fixture(scope="module")
def robots() -> Iterator[tuple[SimRobot, SimRobot]]:
    """The same scene seen by pinhole eyes and by fisheye eyes (each eye with the same pinhole view)."""
    made = []
    for eyes in ("pinhole", "fisheye"):
        cameras = CamerasConfig(eyes=eyes, fisheye_resolution_px=(1024, 540), left_eye=EYE, right_eye=EYE)
        robot = SimRobot(SimConfig(objects=[CUP, BOARD], cameras=cameras))
        robot.connect()
        made.append(robot)
    yield made[0], made[1]
    for robot in made:
        robot.disconnect()


def test_a_fisheye_frame_rectifies_to_nearly_the_pinhole_render(robots: tuple[SimRobot, SimRobot]) -> None:
    pinhole, fisheye = (robot.cameras["left_eye"].capture() for robot in robots)
    assert pinhole.shape == fisheye.shape == (240, 320, 3)
    seen, rectified = red(pinhole), red(fisheye)
    assert seen.sum() > 150  # the cup's red top, well in view
    iou = (seen & rectified).sum() / (seen | rectified).sum()
    assert iou > 0.9


def test_the_fisheye_frame_shows_an_object_where_the_lens_projects_it(robots: tuple[SimRobot, SimRobot]) -> None:
    camera = robots[1].cameras["left_eye"]
    assert isinstance(camera, SimFisheyeEye) and camera.camera_model is not None
    frame = camera.capture_fisheye()
    lens = camera.camera_model.lens
    assert lens is not None and frame.shape == (540, 1024, 3)
    assert not frame[:, :100].any() and not frame[:, -100:].any()  # beyond the lens's circle: no light
    pose = EyeModel().pose("left_eye", robots[1].head.read())
    top_m = np.array([*CUP.position_xy_m, TABLE_TOP_Z_M + 0.75 * CUP.object_height_m])
    expected_px = lens.pixels((top_m - pose[:3, 3]) @ pose[:3, :3])[0]
    rows, columns = np.nonzero(red(frame))
    assert np.hypot(columns.mean() - expected_px[0], rows.mean() - expected_px[1]) < 1.5
    again = render_fisheye(robots[1].world, pose, lens, (1024, 540))  # the same picture, from Python
    assert np.abs(again.astype(int) - frame.astype(int)).mean() < 1.0


def test_the_boards_corners_are_found_where_board_corners_m_puts_them(robots: tuple[SimRobot, SimRobot]) -> None:
    assert BOARD.chessboard is not None
    for robot in robots:
        camera = robot.cameras["left_eye"]
        frame = camera.capture()
        gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        ok, found = cv2.findChessboardCorners(gray, BOARD.chessboard.inner_corners)
        assert ok, robot.config.cameras.eyes
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        found_px = cv2.cornerSubPix(gray, found, (5, 5), (-1, -1), criteria).reshape(-1, 2) + 0.5
        view = EyeModel().camera_view("left_eye", camera, robot.head.read(), frame.shape[1], frame.shape[0])
        expected_px = view.project(np.array(board_corners_m(BOARD)))
        nearest = np.linalg.norm(found_px[:, None] - expected_px[None], axis=2).min(axis=1)
        assert np.median(nearest) < 0.5 and nearest.max() < 1.5, robot.config.cameras.eyes


def test_a_board_is_checked_and_its_corners_follow_its_yaw() -> None:
    with pytest.raises(ValidationError, match="does not fit on the box's top"):
        ObjectConfig(
            name="b",
            shape="box",
            position_xy_m=(0.5, 0.0),
            size_m=(0.1, 0.1, 0.004),
            chessboard={"squares": (8, 6), "square_m": 0.03},
        )
    with pytest.raises(ValidationError, match="a chessboard is printed on a box"):
        ObjectConfig(
            name="b",
            shape="cylinder",
            position_xy_m=(0.5, 0.0),
            radius_m=0.05,
            height_m=0.01,
            chessboard=ChessboardConfig(squares=(3, 3), square_m=0.01),
        )
    board = calibration_board(position_xy_m=(0.5, 0.1), squares=(4, 3), square_m=0.05, yaw_rad=np.pi / 2)
    corners = np.array(board_corners_m(board))
    assert corners.shape == (3 * 2, 3) and np.allclose(corners[:, 2], TABLE_TOP_Z_M + 0.004)
    # the first row runs along the board's x, turned a quarter to the world's y
    assert np.allclose(corners[1] - corners[0], (0.0, 0.05, 0.0)) and np.allclose(
        corners[3] - corners[0], (-0.05, 0.0, 0.0)
    )
    assert np.allclose(corners.mean(axis=0)[:2], (0.5, 0.1))


def test_the_fisheye_option_is_checked() -> None:
    with pytest.raises(ValidationError, match=r"within 16\.\.4096 px"):
        CamerasConfig(eyes="fisheye", fisheye_resolution_px=(8192, 540))
    with pytest.raises(ValidationError, match="eyes"):
        CamerasConfig.model_validate({"eyes": "wide"})
    lens = CamerasConfig(eyes="fisheye", fisheye_resolution_px=(2048, 1080)).eye_model("left_eye", EyeModel()).lens
    assert lens is not None and lens.fx_px == pytest.approx(FisheyeLens.ideal(4096, 2160).fx_px / 2)
