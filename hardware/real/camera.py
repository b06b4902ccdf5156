"""A camera through OpenCV's VideoCapture: the device, resolution and lens come from the robot configuration.

The eye cameras (See3CAM CU135) are UVC devices; OpenCV opens them by index or path. A camera with a lens (the
eyes' fisheye) gives its frames rectified to the pinhole view of its data (`CameraModel.view`), before anything
looks at them: the maps are made once when the device opens (at the resolution it grants), each frame costs one
`cv2.remap` at the small size and the colour conversion of the rectified picture; `capture_raw` gives the frame as
the sensor took it (what `nicol-app camera capture` saves for a calibration). A device that cannot be opened,
or that delivers no frame, raises `CameraError` naming the camera and the device, never a traceback from OpenCV.
The driver reads frames from a `CaptureSource` (what `cv2.VideoCapture` offers); the emulated backend hands it one
that renders the simulator's eye, so its frames arrive through this same code.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, Protocol

import cv2
import numpy as np

from nicol.config.errors import NicolError
from nicol.hardware.arrays import UInt8Array
from nicol.hardware.interfaces import Camera
from nicol.hardware.model.camera import CameraModel, Rectifier
from nicol.hardware.real.config import CameraDeviceConfig

log = logging.getLogger("nicol.camera")


class CameraError(NicolError):
    """A camera could not be opened or gave no frame; `device` is what was opened."""

    def __init__(self, message: str, *, camera: str, device: int | str) -> None:
        super().__init__(message)
        self.camera = camera
        self.device = device


class CaptureSource(Protocol):
    """What the driver uses of an opened capture device: `cv2.VideoCapture` is one; frames are BGR, as OpenCV's."""

    def isOpened(self) -> bool: ...  # noqa: N802 (OpenCV's names)

    def set(self, prop_id: int, value: float) -> bool: ...

    def get(self, prop_id: int) -> float: ...

    def read(self) -> tuple[bool, Any]: ...

    def release(self) -> None: ...


OpenSource = Callable[[int | str], CaptureSource]  # a device (index or path) -> its capture source


def open_video_capture(device: int | str) -> CaptureSource:
    """A UVC device (or a video file) through OpenCV."""
    capture: CaptureSource = cv2.VideoCapture(device)
    return capture


class OpenCvCamera(Camera):
    """One capture device; `open()` asks for the configured resolution and keeps what the device grants (a lens is
    scaled to it where the picture keeps its shape)."""

    def __init__(self, name: str, config: CameraDeviceConfig, *, open_source: OpenSource = open_video_capture) -> None:
        self.name = name
        self.config = config
        self._open_source = open_source
        self._capture: CaptureSource | None = None
        self._rectifier: Rectifier | None = None
        self._use(config.camera_model(name))

    def _use(self, model: CameraModel) -> None:
        self.camera_model = model
        self.width_px, self.height_px = model.view.width_px, model.view.height_px
        view = model.rectified_view()
        self._rectifier = None if view is None else Rectifier(view)

    @property
    def is_open(self) -> bool:
        return self._capture is not None

    def open(self) -> None:
        if self._capture is not None:
            return
        device = self.config.device
        capture = self._open_source(device)
        if not capture.isOpened():
            capture.release()
            raise CameraError(f"camera {self.name}: cannot open device {device!r}", camera=self.name, device=device)
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.config.width_px)
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.config.height_px)
        capture.set(cv2.CAP_PROP_FPS, self.config.fps)
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if (width, height) != (self.config.width_px, self.config.height_px) and width > 0 and height > 0:
            log.warning(
                "camera %s: asked for %dx%d, the device gives %dx%d",
                self.name,
                self.config.width_px,
                self.config.height_px,
                width,
                height,
            )
            aspect_change = abs(width * self.config.height_px / (height * self.config.width_px) - 1.0)
            if self.config.lens is not None and aspect_change > 0.005:
                capture.release()
                raise CameraError(
                    f"camera {self.name}: device {device!r} gives {width}x{height} px, another shape than the "
                    f"{self.config.width_px}x{self.config.height_px} its lens was calibrated at",
                    camera=self.name,
                    device=device,
                )
            self._use(self.config.camera_model(self.name, (width, height)))
        self._capture = capture

    def close(self) -> None:
        capture, self._capture = self._capture, None
        if capture is not None:
            capture.release()

    def _read(self) -> UInt8Array:
        """The next frame as the device gives it (BGR, at the resolution it grants)."""
        if self._capture is None:
            raise CameraError(
                f"camera {self.name} is not open: connect the robot first", camera=self.name, device=self.config.device
            )
        ok, frame = self._capture.read()
        if not ok or frame is None:
            raise CameraError(
                f"camera {self.name}: device {self.config.device!r} gave no frame (unplugged, or at the end of a file)",
                camera=self.name,
                device=self.config.device,
            )
        return np.asarray(frame, dtype=np.uint8)

    def capture_raw(self) -> UInt8Array:
        """The next frame as the sensor gives it, in RGB and never rectified: what a lens calibration looks at."""
        return np.ascontiguousarray(cv2.cvtColor(self._read(), cv2.COLOR_BGR2RGB), dtype=np.uint8)

    def capture(self) -> UInt8Array:
        frame = self._read()
        if self._rectifier is None:
            rgb: UInt8Array = np.ascontiguousarray(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), dtype=np.uint8)
            self.height_px, self.width_px = rgb.shape[:2]
            if self.camera_model is None or (self.width_px, self.height_px) != self.camera_model.resolution_px:
                self._use(self.config.camera_model(self.name, (self.width_px, self.height_px)))
            return rgb
        try:
            rectified = self._rectifier.rectify(frame)
        except NicolError as error:
            raise CameraError(f"camera {self.name}: {error}", camera=self.name, device=self.config.device) from None
        return np.ascontiguousarray(cv2.cvtColor(rectified, cv2.COLOR_BGR2RGB), dtype=np.uint8)
