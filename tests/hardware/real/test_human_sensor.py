"""The camera human sensor: pixel box -> world point, checked against the simulator's renderer, and the Haar detector.

What is tested where:
- the pixel-to-world mapping (intrinsics, optical frame, eye pose from the kinematics table) end to end on frames
  pybullet renders from the sim's left eye, with a test-only detector that finds the sim person's skin-coloured
  head (the sim head has no face for a face detector to find);
- OpenCV's Haar cascade on drawn faces (eyes, brows, nose, mouth on a face oval), alone and through the sensor;
  OpenCV 4.x ships the cascade (5.x moved it out of the main package, and the refusal for that is tested too).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.interfaces import Camera
from nicol.hardware.model.camera import EyeModel, PinholeIntrinsics, PoseOnHead
from nicol.hardware.real.human_sensor import (
    CameraHumanSensor,
    CameraHumanSensorConfig,
    FaceBox,
    FaceDetectorUnavailableError,
    HaarFaceDetector,
    face_point_m,
    haar_detector_available,
)
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.gaze import GazeSolver

HAAR = haar_detector_available()
needs_haar = pytest.mark.skipif(not HAAR, reason=f"OpenCV {cv2.__version__} ships no Haar cascade")


def test_a_centred_box_maps_straight_ahead_at_the_depth_its_width_gives() -> None:
    intrinsics = PinholeIntrinsics.from_fov(640, 480, math.radians(90.0))
    assert intrinsics.fx_px == pytest.approx(320.0)
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 1.0]
    box = FaceBox(320 - 40, 240 - 40, 80, 80)  # 80 px wide, centred
    point = face_point_m(box, intrinsics, pose, face_width_m=0.16)
    assert point == pytest.approx([0.1, 0.2, 1.0 + 320 * 0.16 / 80])
    right_low = face_point_m(FaceBox(480, 320, 80, 80), intrinsics, pose, 0.16)
    depth = 0.64
    assert right_low == pytest.approx([0.1 + (520 - 320) * depth / 320, 0.2 + (360 - 240) * depth / 320, 1.0 + depth])


# --- the mapping against the simulator's renderer ---------------------------------------------------------------
class SkinBlobDetector:
    """Test stand-in for a face detector: the largest blob of the sim person's skin colour, as a square box."""

    def detect(self, rgb: UInt8Array) -> list[FaceBox]:
        pixels = rgb.astype(int)
        red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
        skin = ((red > 90) & (red - green > 15) & (green - blue > 12) & (red - blue > 40)).astype(np.uint8)
        count, _, stats, _ = cv2.connectedComponentsWithStats(skin)
        if count < 2:
            return []
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, width, height = (float(value) for value in stats[largest, :4])
        return [FaceBox(x, y, width, height)]


EYE = CameraConfig(width_px=320, height_px=240, horizontal_fov_rad=0.9, near_m=0.03)


@pytest.fixture(params=["pinhole", "fisheye"])
def robot(request: pytest.FixtureRequest) -> Iterator[SimRobot]:
    """The sim's eyes as pinhole renders, or rendered through the fisheye lens and rectified to the same view."""
    cameras = CamerasConfig(eyes=request.param, fisheye_resolution_px=(2048, 1080), left_eye=EYE, right_eye=EYE)
    with SimRobot(SimConfig(cameras=cameras)) as sim_robot:
        yield sim_robot


@pytest.mark.parametrize("head_m", [(1.35, -0.1, 1.45), (1.5, 0.35, 1.3)])
def test_the_sensor_finds_the_sim_persons_head_where_the_simulator_put_it(
    robot: SimRobot, head_m: tuple[float, float, float]
) -> None:
    person = robot.person
    assert person is not None
    target = np.array(head_m)
    robot.world.client.resetBasePositionAndOrientation(person.head_body, target.tolist(), [0, 0, 0, 1])
    person.head_position_m = target.copy()
    person.move_head(target)
    # Aim a little off the head so it is not in the image centre: the off-axis mapping is checked too.
    solution = GazeSolver().solve(target + np.array([0.0, 0.12, -0.08]))
    robot.world.reset_joints({"joint_head_z": solution.yaw_rad, "joint_head_y": solution.pitch_rad})
    robot.head.stop()
    config = CameraHumanSensorConfig(camera="left_eye", face_width_m=0.2)  # the view: the camera's own data
    sensor = CameraHumanSensor(robot.camera("left_eye"), robot.head, config, detector=SkinBlobDetector())
    seen = sensor.sense().face_position_m
    assert seen is not None, "the head was not in the picture"
    box = sensor.last_boxes[0]
    assert abs(box.centre_px[0] - EYE.width_px / 2) > 10  # really off the image centre
    eye = sensor.camera_pose()[:3, 3]
    seen_direction = (seen - eye) / np.linalg.norm(seen - eye)
    true_direction = (target - eye) / np.linalg.norm(target - eye)
    assert math.degrees(math.acos(min(1.0, float(seen_direction @ true_direction)))) < 1.0
    assert np.linalg.norm(seen - eye) == pytest.approx(np.linalg.norm(target - eye), rel=0.06)


class MovedEye(Camera):
    """The sim's left eye, its data saying it sits 1 cm further forward on the head."""

    def __init__(self, eye: Camera) -> None:
        assert eye.camera_model is not None and eye.camera_model.pose_on_head is not None
        self.eye, self.name, self.width_px, self.height_px = eye, eye.name, eye.width_px, eye.height_px
        on_head = eye.camera_model.pose_on_head
        x, y, z = on_head.translation_m
        self.camera_model = replace(eye.camera_model, pose_on_head=PoseOnHead((x + 0.01, y, z), on_head.rpy_rad))

    def capture(self) -> UInt8Array:
        return self.eye.capture()


def test_the_sensor_places_the_eye_where_the_cameras_data_puts_it(robot: SimRobot) -> None:
    robot.world.reset_joints({"joint_head_z": 0.2, "joint_head_y": 0.5})
    config = CameraHumanSensorConfig(camera="left_eye")
    moved = CameraHumanSensor(MovedEye(robot.camera("left_eye")), robot.head, config, detector=SkinBlobDetector())
    where_modelled = CameraHumanSensor(robot.camera("left_eye"), robot.head, config, detector=SkinBlobDetector())
    shift = moved.camera_pose()[:3, 3] - where_modelled.camera_pose()[:3, 3]
    face_x = EyeModel().pose("left_eye", robot.head.read())[:3, 2]  # the head link's x is the eye's optical axis
    assert shift == pytest.approx(0.01 * face_x, abs=1e-9)


# --- OpenCV's Haar cascade on drawn faces -----------------------------------------------------------------------
def draw_face(
    size_px: tuple[int, int], centre_px: tuple[int, int], face_width_px: int, features: bool = True
) -> UInt8Array:
    """A face as a person would sketch it: a skin oval under dark hair, brows, eyes, a bright nose, a mouth."""
    width, height = size_px
    image = np.full((height, width, 3), 90, np.uint8)
    cx, cy = centre_px
    fw, fh = face_width_px, int(face_width_px * 1.3)
    cv2.ellipse(image, (cx, cy - fh // 6), (fw // 2 + 8, fh // 2 + 6), 0, 180, 360, (40, 30, 25), -1)
    cv2.ellipse(image, (cx, cy), (fw // 2, fh // 2), 0, 0, 360, (200, 170, 150), -1)
    if features:
        eye_dx, eye_y = int(fw * 0.2), cy - int(fh * 0.1)
        for side in (-1, 1):
            x = cx + side * eye_dx
            cv2.ellipse(
                image, (x, eye_y - int(fh * 0.09)), (int(fw * 0.13), int(fh * 0.025)), 0, 0, 360, (50, 40, 35), -1
            )
            cv2.ellipse(image, (x, eye_y), (int(fw * 0.12), int(fh * 0.05)), 0, 0, 360, (120, 95, 85), -1)
            cv2.ellipse(image, (x, eye_y), (int(fw * 0.08), int(fh * 0.03)), 0, 0, 360, (235, 235, 235), -1)
            cv2.circle(image, (x, eye_y), max(2, int(fw * 0.03)), (30, 20, 20), -1)
            cv2.circle(
                image, (cx + side * int(fw * 0.05), cy + int(fh * 0.13)), max(1, int(fw * 0.022)), (110, 80, 70), -1
            )
        cv2.ellipse(image, (cx, cy + int(fh * 0.03)), (int(fw * 0.06), int(fh * 0.12)), 0, 0, 360, (220, 195, 175), -1)
        cv2.ellipse(image, (cx, cy + int(fh * 0.26)), (int(fw * 0.18), int(fh * 0.04)), 0, 0, 360, (120, 60, 60), -1)
    result: UInt8Array = cv2.GaussianBlur(image, (0, 0), 1.5)
    return result


@needs_haar
@pytest.mark.parametrize(("centre_px", "face_width_px"), [((160, 120), 90), ((230, 140), 60), ((120, 110), 130)])
def test_the_haar_cascade_finds_a_drawn_face_and_no_face_in_a_featureless_oval(
    centre_px: tuple[int, int], face_width_px: int
) -> None:
    detector = HaarFaceDetector()
    boxes = detector.detect(draw_face((320, 240), centre_px, face_width_px))
    assert len(boxes) == 1
    u, v = boxes[0].centre_px
    assert abs(u - centre_px[0]) < 0.1 * face_width_px and abs(v - centre_px[1]) < 0.25 * face_width_px
    assert 1.0 < boxes[0].width_px / face_width_px < 1.6  # the cascade's box includes some forehead and cheeks
    assert detector.detect(draw_face((320, 240), centre_px, face_width_px, features=False)) == []


class StillCamera(Camera):
    """A camera that always shows one picture."""

    def __init__(self, image: UInt8Array) -> None:
        self.name = "left_eye"
        self.image = image
        self.height_px, self.width_px = image.shape[:2]

    def capture(self) -> UInt8Array:
        return self.image


@needs_haar
def test_a_detected_face_becomes_a_world_point_in_its_direction(robot: SimRobot) -> None:
    fov = math.radians(70.0)
    camera = StillCamera(draw_face((320, 240), (220, 100), 80))
    config = CameraHumanSensorConfig(camera="left_eye", horizontal_fov_rad=fov, face_width_m=0.2)
    sensor = CameraHumanSensor(camera, robot.head, config)
    seen = sensor.sense().face_position_m
    assert seen is not None and len(sensor.last_boxes) == 1
    box = sensor.last_boxes[0]
    pose = sensor.camera_pose()
    intrinsics = sensor.intrinsics
    u, v = box.centre_px
    ray_optical = np.array([(u - intrinsics.cx_px) / intrinsics.fx_px, (v - intrinsics.cy_px) / intrinsics.fy_px, 1.0])
    ray_world = pose[:3, :3] @ (ray_optical / np.linalg.norm(ray_optical))
    offset = seen - pose[:3, 3]
    assert float(offset @ ray_world) / np.linalg.norm(offset) == pytest.approx(1.0, abs=1e-9)
    assert offset[2] / np.linalg.norm(offset) > float(pose[:3, :3][:, 2][2])  # drawn high in the image: above the axis
    assert float(offset @ pose[:3, 2]) == pytest.approx(intrinsics.fx_px * 0.2 / box.width_px)  # depth along the axis


def test_without_the_cascade_the_detector_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(cv2, "CascadeClassifier")  # as OpenCV 5 ships it
    with pytest.raises(FaceDetectorUnavailableError, match="opencv-python-headless 4"):
        HaarFaceDetector()


def test_a_missing_cascade_file_is_refused_by_field(tmp_path: Path) -> None:
    with pytest.raises(FaceDetectorUnavailableError, match="cascade_path: no Haar cascade file at"):
        HaarFaceDetector(tmp_path / "nowhere.xml")


@needs_haar
def test_a_bad_cascade_file_is_refused_by_field(tmp_path: object) -> None:
    from pathlib import Path

    assert isinstance(tmp_path, Path)
    bogus = tmp_path / "cascade.xml"
    bogus.write_text("<opencv_storage></opencv_storage>")
    with pytest.raises(FaceDetectorUnavailableError, match="cascade_path"):
        HaarFaceDetector(bogus)
