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
    CameraView,
    EyeModel,
    PinholeIntrinsics,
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
