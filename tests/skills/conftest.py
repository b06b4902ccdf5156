"""What the skill tests on the simulator share: cameras too small to cost render time, and driving an action to its
end on the robot's clock."""

from __future__ import annotations

from typing import Any

from nicol.hardware.sim.config import CameraConfig, CamerasConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.action import SkillAction, SkillStatus

TICK_S = 1.0 / 60.0
TINY_CAMERA = CameraConfig(width_px=32, height_px=24, horizontal_fov_rad=2.5, near_m=0.03)
CAMERAS = CamerasConfig(
    left_eye=TINY_CAMERA, right_eye=TINY_CAMERA, table=TINY_CAMERA, overview=TINY_CAMERA, face=TINY_CAMERA
)


def run(robot: SimRobot, action: SkillAction[Any], max_ticks: int = 1500) -> None:
    """Poll `action` once a tick, advancing the robot's clock, until it ends (an AssertionError if it never does)."""
    for _ in range(max_ticks):
        if action.poll() is not SkillStatus.RUNNING:
            return
        robot.clock.advance(TICK_S)
    raise AssertionError(f"{action} still running after {max_ticks} ticks")
