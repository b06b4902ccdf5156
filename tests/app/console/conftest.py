"""A small sim scenario with a decision point, started for the console's tests (cameras small, so it is fast)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TypeVar

import pytest

from nicol.app.console.bridge import ConsoleBridge
from nicol.app.runner import ScenarioRun
from nicol.hardware.sim.config import CameraConfig, CamerasConfig

DECISION_SCENARIO = Path(__file__).with_name("decision.yaml")
WAIT_S = 10.0
Answer = TypeVar("Answer")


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


def between_ticks(bridge: ConsoleBridge, run: ScenarioRun, send: Callable[[], Answer]) -> Answer:
    """`send()` (a request to the console) from another thread, while this one plays the run's thread: between
    two ticks it applies what was handed over, and the console answers."""
    with ThreadPoolExecutor(1) as pool:
        answer = pool.submit(send)
        while not answer.done():
            if bridge.action_arrived.wait(WAIT_S / 100):
                bridge.after_tick(run)
        return answer.result(timeout=WAIT_S)
