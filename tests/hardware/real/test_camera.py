"""The OpenCV camera: refusals name the device; frames come back RGB (a video file stands in for the device)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from nicol.config.errors import NicolError
from nicol.hardware.model.camera import PinholeIntrinsics, frame_intrinsics
from nicol.hardware.real.camera import CameraError, OpenCvCamera
from nicol.hardware.real.config import CameraDeviceConfig, FisheyeLensConfig, RectifiedViewConfig


def _video(path: Path, width: int, height: int, frames: int) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (width, height))
    assert writer.isOpened()
    frame = np.zeros((height, width, 3), dtype=np.uint8)
    frame[:, :, 2] = 230  # red, in OpenCV's BGR order
    for _ in range(frames):
        writer.write(frame)
    writer.release()
    return path


def test_a_missing_device_is_refused_by_name() -> None:
    camera = OpenCvCamera("left_eye", CameraDeviceConfig(device="/dev/nicol-camera-missing"))
    with pytest.raises(CameraError, match="camera left_eye: cannot open device '/dev/nicol-camera-missing'") as caught:
        camera.open()
    assert isinstance(caught.value, NicolError) and caught.value.device == "/dev/nicol-camera-missing"
    with pytest.raises(CameraError, match="is not open"):
        camera.capture()


def test_frames_are_rgb_at_the_device_resolution(tmp_path: Path) -> None:
    path = _video(tmp_path / "eye.avi", 64, 48, frames=2)
    camera = OpenCvCamera("right_eye", CameraDeviceConfig(device=str(path), width_px=64, height_px=48))
    camera.open()
    try:
        frame = camera.capture()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
        assert frame[..., 0].mean() > 200 and frame[..., 2].mean() < 30  # red arrives in the R channel
        camera.capture()
        with pytest.raises(CameraError, match="gave no frame"):
            camera.capture()
    finally:
        camera.close()
    assert not camera.is_open


def test_config_checks_the_resolution() -> None:
    with pytest.raises(ValueError, match="width_px"):
        CameraDeviceConfig(device=0, width_px=0)


def test_an_eye_with_a_lens_gives_its_frames_rectified_to_its_view(tmp_path: Path) -> None:
    """The device grants 64 x 48 of the 128 x 96 asked: the lens is scaled to it, the frames rectified to the view."""
    path = _video(tmp_path / "eye.avi", 64, 48, frames=1)
    lens = FisheyeLensConfig(fx_px=40.0, fy_px=40.0, cx_px=63.5, cy_px=47.5)
    config = CameraDeviceConfig(
        device=str(path),
        width_px=128,
        height_px=96,
        lens=lens,
        rectified=RectifiedViewConfig(width_px=32, height_px=24),
    )
    camera = OpenCvCamera("left_eye", config)
    assert (camera.width_px, camera.height_px) == (32, 24)  # what every reader is told before the device opens
    camera.open()
    try:
        assert camera.camera_model is not None and camera.camera_model.resolution_px == (64, 48)
        assert camera.camera_model.lens is not None and camera.camera_model.lens.fx_px == 20.0
        assert camera.camera_model.view == PinholeIntrinsics.from_fov(32, 24, 2.5)
        assert frame_intrinsics(camera, 32, 24) == camera.camera_model.view
        frame = camera.capture()
        assert frame.shape == (24, 32, 3) and frame[..., 0].mean() > 200 and frame[..., 2].mean() < 30
    finally:
        camera.close()


def test_a_device_giving_another_shape_than_its_lens_was_calibrated_at_is_refused(tmp_path: Path) -> None:
    path = _video(tmp_path / "eye.avi", 64, 48, frames=1)
    lens = FisheyeLensConfig(fx_px=40.0, fy_px=40.0, cx_px=63.5, cy_px=35.5)
    camera = OpenCvCamera("left_eye", CameraDeviceConfig(device=str(path), width_px=128, height_px=72, lens=lens))
    with pytest.raises(CameraError, match="gives 64x48 px, another shape than the 128x72 its lens was calibrated at"):
        camera.open()
    assert not camera.is_open
