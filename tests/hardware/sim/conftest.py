"""Shared set-up for the simulator tests: a small, fast configuration."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot

SMALL_CAMERA = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=2.5, near_m=0.03)


def small_config(**changes: object) -> SimConfig:
    cameras = CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA)
    return SimConfig(cameras=cameras).model_copy(update=changes)


@pytest.fixture
def robot() -> Iterator[SimRobot]:
    with SimRobot(small_config()) as sim_robot:
        yield sim_robot
