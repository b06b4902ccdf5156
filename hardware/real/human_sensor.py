"""Where the person's face is, from an eye camera: a face detector, then the pixel box mapped to a world point.

A detected face's centre gives the direction from the camera, its width in pixels the distance (a face is about
`face_width_m` wide), and the eye camera's pose from the kinematics table at the head's measured angles turns the
point into the world frame the gaze solver works in. The detector is OpenCV's Haar cascade for frontal faces,
loaded from the cascade files OpenCV ships (`cv2.data.haarcascades`), so nothing is downloaded. OpenCV 5 moved the
cascades out of the main package; with such an OpenCV, `HaarFaceDetector` refuses with what to install, or takes
a cascade file from configuration.

The mapping is the robot's pinhole camera model (`nicol.hardware.model.camera`, as `locate` uses it): the eye
cameras' fisheye frames must be rectified first (the intrinsics given here are those of the rectified image).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from nicol.config.errors import NicolError
from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.interfaces import Camera, Head, HumanSensor, HumanState
from nicol.hardware.model.camera import CameraView, EyeModel, PinholeIntrinsics, camera_model_of, frame_intrinsics
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES
from nicol.hardware.model.table import KinematicsTable

FRONTAL_FACE_CASCADE = "haarcascade_frontalface_default.xml"


class FaceDetectorUnavailableError(NicolError):
    """The face detector cannot run: OpenCV lacks the cascade classifier or its cascade file."""


class FaceBox(NamedTuple):
    """A detected face in pixels: top-left corner, width and height."""

    x_px: float
    y_px: float
    width_px: float
    height_px: float

    @property
    def centre_px(self) -> tuple[float, float]:
        return self.x_px + self.width_px / 2.0, self.y_px + self.height_px / 2.0


class FaceDetector(Protocol):
    """Finds faces in an RGB frame."""

    def detect(self, rgb: UInt8Array) -> list[FaceBox]: ...


class HaarFaceDetector:
    """OpenCV's Viola-Jones cascade for frontal faces, on the histogram-equalised grey image."""

    def __init__(
        self,
        cascade_path: Path | None = None,
        *,
        scale_factor: float = 1.1,
        min_neighbors: int = 5,
        min_size_px: int = 24,
    ) -> None:
        import cv2

        if not hasattr(cv2, "CascadeClassifier"):
            raise FaceDetectorUnavailableError(
                f"OpenCV {cv2.__version__} has no Haar cascade classifier (OpenCV 5 moved it out of the main "
                "package); install opencv-python-headless 4.x, which ships it with its cascade files"
            )
        path = cascade_path or _bundled_cascade(cv2)
        if path is None or not path.is_file():
            where = str(path) if path is not None else "cv2.data.haarcascades"
            raise FaceDetectorUnavailableError(f"cascade_path: no Haar cascade file at {where}")
        self.cascade_path = path
        try:
            self._cascade: Any = cv2.CascadeClassifier(str(path))
        except (cv2.error, SystemError) as error:  # a malformed file fails inside the constructor
            raise FaceDetectorUnavailableError(f"cascade_path: {path} is not a cascade OpenCV can load") from error
        if self._cascade.empty():
            raise FaceDetectorUnavailableError(f"cascade_path: {path} is not a cascade OpenCV can load")
        self._cv2 = cv2
        self.scale_factor = scale_factor
        self.min_neighbors = min_neighbors
        self.min_size_px = min_size_px

    def detect(self, rgb: UInt8Array) -> list[FaceBox]:
        cv2 = self._cv2
        grey = cv2.equalizeHist(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY))
        found = self._cascade.detectMultiScale(
            grey,
            scaleFactor=self.scale_factor,
            minNeighbors=self.min_neighbors,
            minSize=(self.min_size_px, self.min_size_px),
        )
        return [FaceBox(float(x), float(y), float(w), float(h)) for x, y, w, h in np.reshape(found, (-1, 4))]


def _bundled_cascade(cv2: Any) -> Path | None:
    folder = getattr(getattr(cv2, "data", None), "haarcascades", None)
    return Path(folder) / FRONTAL_FACE_CASCADE if folder else None


def haar_detector_available() -> bool:
    """True when OpenCV here can run the bundled frontal-face cascade."""
    try:
        HaarFaceDetector()
    except FaceDetectorUnavailableError:
        return False
    return True


def face_point_m(
    box: FaceBox, intrinsics: PinholeIntrinsics, camera_pose: FloatArray, face_width_m: float
) -> FloatArray:
    """The face's centre in the world: depth from its pixel width, direction from its pixel centre.

    `camera_pose` is the optical frame's 4x4 world pose (z ahead, x right, y down in the image).
    """
    if box.width_px <= 0:
        raise NicolError(f"a face box needs a positive width, got {box.width_px} px")
    depth_m = intrinsics.fx_px * face_width_m / box.width_px
    u, v = box.centre_px
    view = CameraView.from_pose(intrinsics, camera_pose)
    point: FloatArray = view.unproject(np.array([u]), np.array([v]), depth_m)[0]
    return point


class CameraHumanSensorConfig(BaseModel):
    """Which eye looks for the person, and what the mapping assumes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    camera: str = Field("left_eye", description="left_eye or right_eye")
    horizontal_fov_rad: float | None = Field(
        None, gt=0, lt=3.1, description="overrides the camera's own (its data's pinhole view); None: the camera's"
    )
    face_width_m: float = Field(0.16, gt=0.05, lt=0.4, description="assumed width of a detected face box [m]")
    cascade_path: Path | None = Field(None, description="a Haar cascade file; None: the one OpenCV ships")


class CameraHumanSensor(HumanSensor):
    """The person's face from an eye camera; hands are not seen (the state carries none)."""

    def __init__(
        self,
        camera: Camera,
        head: Head,
        config: CameraHumanSensorConfig,
        *,
        detector: FaceDetector | None = None,
        table: KinematicsTable | None = None,
        now_s: Callable[[], float] = time.monotonic,
    ) -> None:
        if config.camera not in EYE_CAMERA_FRAMES:
            raise NicolError(f"camera: {config.camera!r} is not an eye camera; choose {', '.join(EYE_CAMERA_FRAMES)}")
        self.camera = camera
        self.head = head
        self.config = config
        self.detector = detector or HaarFaceDetector(config.cascade_path)
        self.intrinsics = frame_intrinsics(camera, camera.width_px, camera.height_px, config.horizontal_fov_rad)
        self._eyes = EyeModel(table)
        self._now_s = now_s
        self.last_boxes: list[FaceBox] = []

    def camera_pose(self) -> FloatArray:
        """The eye camera's optical frame in the world at the head's measured angles, where its data puts it."""
        model = camera_model_of(self.camera)
        return self._eyes.pose(self.config.camera, self.head.read(), None if model is None else model.pose_on_head)

    def sense(self) -> HumanState:
        pose = self.camera_pose()
        image = self.camera.capture()
        boxes = self.detector.detect(image)
        self.last_boxes = boxes
        if not boxes:
            return HumanState(self._now_s(), None, {})
        nearest = max(boxes, key=lambda box: box.width_px)  # the largest face is the person at the table
        return HumanState(self._now_s(), face_point_m(nearest, self.intrinsics, pose, self.config.face_width_m), {})
