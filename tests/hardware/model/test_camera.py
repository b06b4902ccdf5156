"""The pinhole camera model: projection and back, intrinsics from a field of view, one model for every reader."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from nicol.hardware.errors import ModelError
from nicol.hardware.model.camera import (
    EYE_HORIZONTAL_FOV_RAD,
    SIM_PRINCIPAL_OFFSET_PX,
    CameraModel,
    CameraView,
    EyeModel,
    FisheyeLens,
    PinholeIntrinsics,
    PoseOnHead,
    RectifiedView,
    Rectifier,
    frame_intrinsics,
)
from nicol.hardware.real.human_sensor import CameraHumanSensor, CameraHumanSensorConfig, FaceBox, face_point_m
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.vision.describe import DescribedLocator


def turned_view(intrinsics: PinholeIntrinsics) -> CameraView:
    rotation, _ = cv2.Rodrigues(np.array([[0.4], [-0.9], [0.3]]))
    return CameraView(intrinsics, np.array([0.1, -0.2, 1.4]), np.asarray(rotation, dtype=np.float64))


def test_a_point_projected_and_unprojected_at_its_depth_comes_back() -> None:
    view = turned_view(PinholeIntrinsics(640, 480, 300.0, 310.0, 330.0, 230.0))
    rng = np.random.default_rng(4)
    local = np.column_stack([rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.4, 0.4, 50), rng.uniform(0.2, 2.0, 50)])
    points = view.position_m + local @ view.rotation.T
    pixels = view.project(points)
    back = view.unproject(pixels[:, 0], pixels[:, 1], local[:, 2])
    assert np.allclose(back, points, atol=1e-12)
    rays = view.rays(pixels[:, 0], pixels[:, 1])  # each ray, scaled by the depth, reaches its point
    assert np.allclose(view.position_m + local[:, 2:3] * rays, points, atol=1e-12)
    behind = view.position_m - view.rotation[:, 2]
    assert np.isnan(view.project(behind)).all()


def test_intrinsics_from_a_field_of_view_are_what_locate_used() -> None:
    """The focal length, principal point and rays the describe pipeline computed from the eye's field of view."""
    intrinsics = PinholeIntrinsics.from_fov(640, 480, EYE_HORIZONTAL_FOV_RAD, SIM_PRINCIPAL_OFFSET_PX)
    focal_px = 320.0 / math.tan(EYE_HORIZONTAL_FOV_RAD / 2.0)
    assert (intrinsics.fx_px, intrinsics.fy_px) == (focal_px, focal_px)
    assert (intrinsics.cx_px, intrinsics.cy_px) == (320.5, 239.5)
    assert intrinsics.horizontal_fov_rad == pytest.approx(EYE_HORIZONTAL_FOV_RAD, abs=1e-12)
    rendered_vertical_rad = 2.0 * math.atan(math.tan(EYE_HORIZONTAL_FOV_RAD / 2.0) / (640 / 480))
    assert intrinsics.vertical_fov_rad == pytest.approx(rendered_vertical_rad, abs=1e-12)
    view = turned_view(intrinsics)
    u, v = np.array([0.5, 320.5, 639.5]), np.array([479.5, 239.5, 0.5])
    before = np.stack([(u - 320.5) / focal_px, (v - 239.5) / focal_px, np.ones(3)], axis=-1) @ view.rotation.T
    assert np.array_equal(view.rays(u, v), before)
    eye = SimConfig().cameras.left_eye
    assert eye.horizontal_fov_rad == EYE_HORIZONTAL_FOV_RAD
    assert frame_intrinsics(None, 640, 480) == intrinsics  # a camera without a field of view: NICOL's eye
    assert frame_intrinsics(None, 640, 480, 1.0) == PinholeIntrinsics.from_fov(640, 480, 1.0, SIM_PRINCIPAL_OFFSET_PX)


def test_a_field_of_view_or_an_eye_the_model_cannot_have_is_refused() -> None:
    with pytest.raises(ModelError, match="field of view"):
        PinholeIntrinsics.from_fov(640, 480, math.pi)
    with pytest.raises(ModelError, match="positive size"):
        PinholeIntrinsics.from_fov(0, 480, 1.0)
    with pytest.raises(ModelError, match="'third_eye' is not an eye camera; choose left_eye, right_eye"):
        EyeModel().pose("third_eye", (0.0, 0.0))


class NoFaces:
    def detect(self, rgb: object) -> list[FaceBox]:
        return []


def test_the_human_sensor_and_locate_see_through_one_camera_model() -> None:
    small = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=EYE_HORIZONTAL_FOV_RAD, near_m=0.03)
    with SimRobot(SimConfig(objects=[], cameras=CamerasConfig(left_eye=small, right_eye=small))) as robot:
        robot.world.reset_joints({"joint_head_z": 0.3, "joint_head_y": 0.4})
        camera = robot.camera("left_eye")
        config = CameraHumanSensorConfig(camera="left_eye", horizontal_fov_rad=EYE_HORIZONTAL_FOV_RAD)
        sensor = CameraHumanSensor(camera, robot.head, config, detector=NoFaces())
        frame = camera.capture()
        # as `locate` builds the view of a frame it took
        view = DescribedLocator().eye_model.view(
            "left_eye", robot.head.read(), frame_intrinsics(camera, frame.shape[1], frame.shape[0])
        )
        pose = sensor.camera_pose()
    assert sensor.intrinsics == view.intrinsics
    assert np.allclose(pose[:3, 3], view.position_m) and np.allclose(pose[:3, :3], view.rotation)
    face_m = view.position_m + 0.9 * view.rotation[:, 2] + 0.1 * view.rotation[:, 0] - 0.05 * view.rotation[:, 1]
    (u, v), depth_m = view.project(face_m)[0], float((face_m - view.position_m) @ view.rotation[:, 2])
    width_px = view.intrinsics.fx_px * 0.16 / depth_m
    box = FaceBox(u - width_px / 2.0, v - width_px / 2.0, width_px, width_px)
    assert face_point_m(box, sensor.intrinsics, pose, face_width_m=0.16) == pytest.approx(face_m, abs=1e-9)


# --- the camera as data: a fisheye lens, its rectified view, the pose on the head ---------------------------------
CALIBRATED_LENS = FisheyeLens(310.0, 312.0, 515.2, 268.9, (0.03, -0.012, 0.004, -0.0006))


def test_the_rectified_view_is_derived_from_the_lens_and_chosen_in_one_place() -> None:
    model = CameraModel.fisheye(CALIBRATED_LENS, (1024, 540), None, (640, 480), 2.5)
    view = model.rectified_view()
    assert view is not None and view.intrinsics == model.view
    focal_px = 320.0 / math.tan(1.25)
    assert (model.view.fx_px, model.view.fy_px, model.view.cx_px, model.view.cy_px) == (focal_px, focal_px, 320, 240)

    class Eye:  # any camera that carries its data
        camera_model = model

    assert frame_intrinsics(Eye(), 640, 480) == model.view
    preview = frame_intrinsics(Eye(), 240, 180)  # a smaller picture of the same view
    assert preview.horizontal_fov_rad == pytest.approx(2.5) and (preview.cx_px, preview.cy_px) == (120, 90)
    pinhole = CameraModel(None, (640, 480), None, PinholeIntrinsics.from_fov(640, 480, 1.1, SIM_PRINCIPAL_OFFSET_PX))
    assert pinhole.rectified_view() is None
    Eye.camera_model = pinhole
    assert frame_intrinsics(Eye(), 640, 480) == pinhole.view
    assert frame_intrinsics(Eye(), 320, 240) == PinholeIntrinsics.from_fov(320, 240, 1.1, SIM_PRINCIPAL_OFFSET_PX)


def test_a_point_through_the_fisheye_and_the_rectification_maps_lands_where_the_pinhole_view_projects_it() -> None:
    view = RectifiedView.looking_ahead(CALIBRATED_LENS, (1024, 540), (640, 480), 2.5)
    rng = np.random.default_rng(7)
    pixels_px = np.column_stack([rng.uniform(5, 635, 200), rng.uniform(5, 475, 200)])  # project convention
    depth_m = rng.uniform(0.3, 2.0, 200)[:, None]
    local_m = depth_m * view.intrinsics.directions(pixels_px[:, 0], pixels_px[:, 1])
    fisheye_px, _ = cv2.fisheye.projectPoints(
        local_m.reshape(-1, 1, 3),
        np.zeros(3),
        np.zeros(3),
        CALIBRATED_LENS.camera_matrix(),
        CALIBRATED_LENS.coefficients(),
    )
    fisheye_px = fisheye_px.reshape(-1, 2)
    assert np.allclose(CALIBRATED_LENS.pixels(local_m), fisheye_px, atol=1e-6)  # the lens's own model is OpenCV's
    directions = CALIBRATED_LENS.directions(fisheye_px[:, 0], fisheye_px[:, 1])  # and back, to the rays
    assert np.allclose(directions, local_m / np.linalg.norm(local_m, axis=1, keepdims=True), atol=1e-9)
    first, second = view.maps()  # the maps `Rectifier` remaps with: where each rectified pixel lies in the fisheye
    map_x, map_y = cv2.convertMaps(first, second, cv2.CV_32FC1)
    at = pixels_px - 0.5  # the rectified pixel's index coordinates (OpenCV's)
    sampled = np.column_stack(
        [
            cv2.remap(map_x, at[:, 0:1].astype(np.float32), at[:, 1:2].astype(np.float32), cv2.INTER_LINEAR)[:, 0],
            cv2.remap(map_y, at[:, 0:1].astype(np.float32), at[:, 1:2].astype(np.float32), cv2.INTER_LINEAR)[:, 0],
        ]
    )
    assert np.abs(sampled - fisheye_px).max() < 0.2


def test_a_frame_is_rectified_where_its_lens_says_and_a_wrong_size_is_refused() -> None:
    view = RectifiedView.looking_ahead(CALIBRATED_LENS, (1024, 540), (64, 48), 2.0)
    rectifier = Rectifier(view)
    target = view.intrinsics.directions(np.array([40.5]), np.array([12.5]))  # a rectified pixel's ray
    u, v = CALIBRATED_LENS.pixels(target)[0]
    fisheye = np.zeros((540, 1024, 3), dtype=np.uint8)
    cv2.circle(fisheye, (round(u), round(v)), 12, (255, 255, 255), -1)
    rectified = rectifier.rectify(fisheye)
    assert rectified.shape == (48, 64, 3)
    rows, columns = np.nonzero(rectified[:, :, 0] > 128)
    assert abs(columns.mean() - 40) <= 1 and abs(rows.mean() - 12) <= 1
    with pytest.raises(ModelError, match="the fisheye frame is 512x270 px, its lens was given for 1024x540 px"):
        rectifier.rectify(fisheye[::2, ::2])


def test_an_eye_sits_where_its_pose_on_the_head_puts_it() -> None:
    eyes = EyeModel()
    head_rad = (0.3, 0.7)
    for eye in ("left_eye", "right_eye"):
        assert eyes.mount_link(eye) == "face_link"
        on_head = eyes.model_pose_on_head(eye)
        assert on_head.translation_m == pytest.approx((0.111, 0.0465 if eye == "left_eye" else -0.0465, 0.0985))
        assert np.allclose(eyes.pose(eye, head_rad, on_head), eyes.pose(eye, head_rad), atol=1e-12)
        moved = PoseOnHead((on_head.translation_m[0] + 0.01, *on_head.translation_m[1:]), on_head.rpy_rad)
        shift = eyes.pose(eye, head_rad, moved)[:3, 3] - eyes.pose(eye, head_rad)[:3, 3]
        assert np.linalg.norm(shift) == pytest.approx(0.01)
    turned = np.eye(4)
    turned[:3, :3] = cv2.Rodrigues(np.array([0.2, -0.4, 1.1]))[0]
    assert np.allclose(PoseOnHead.from_matrix(turned).matrix(), turned, atol=1e-12)


def test_the_lens_is_checked() -> None:
    with pytest.raises(ModelError, match="positive focal lengths"):
        FisheyeLens(0.0, 300.0, 10.0, 10.0)
    scaled, small = FisheyeLens.ideal(4096, 2160).scaled(0.25, 0.25), FisheyeLens.ideal(1024, 540)
    fields = ("fx_px", "fy_px", "cx_px", "cy_px")  # the same lens on a sensor read smaller
    assert [getattr(scaled, name) for name in fields] == pytest.approx([getattr(small, name) for name in fields])
    assert (small.cx_px, small.cy_px) == (511.5, 269.5)  # the middle of the frame, in OpenCV's pixel convention
