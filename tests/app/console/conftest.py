"""A small sim scenario with a decision point, started for the console's tests (cameras small, so it is fast)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from nicol.app.runner import ScenarioRun
from nicol.hardware.sim.config import CameraConfig, CamerasConfig

DECISION_SCENARIO = Path(__file__).with_name("decision.yaml")


def small_cameras() -> CamerasConfig:
    small = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=1.0)
    return CamerasConfig(left_eye=small, right_eye=small, overview=small)


@pytest.fixture
def decision_run(tmp_path: Path) -> Iterator[ScenarioRun]:
    with ScenarioRun(
        DECISION_SCENARIO, log_path=tmp_path / "log.jsonl", output_dir=tmp_path / "out", cameras=small_cameras()
    ) as run:
        yield run


def at_decision(run: ScenarioRun) -> bool:
    return run.node("ready?").status.name == "RUNNING"
