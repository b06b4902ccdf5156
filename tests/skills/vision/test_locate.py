"""The shipped models locate the grasp object in fresh sim scenes; "not found" is a failure, not a guess."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future
from typing import Any

import numpy as np
import pytest

from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import grasp_object
from nicol.lab.vision.scene import Randomisation, VisionScene, draw_scene
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.vision.detector import ColourDetector, VisionError
from nicol.skills.vision.locate import WEIGHTS_DIR, Location, Locator, ObjectNotFoundError, locate

# The accuracy the shipped models are held to on fresh scenes (docs/benchmarks.md has the measured figures).
CNN_TOLERANCE_M = 0.010
COLOUR_TOLERANCE_M = 0.010


@pytest.fixture(scope="module")
def locator() -> Locator:
    return Locator()


@pytest.fixture(scope="module")
def scene() -> Iterator[VisionScene]:
    built = VisionScene()
    yield built
    built.close()


def test_the_shipped_weights_are_small_and_carry_their_recipe(locator: Locator) -> None:
    total_bytes = sum(path.stat().st_size for path in WEIGHTS_DIR.iterdir())
    assert total_bytes < 5 * 1024 * 1024
    for card in (locator.cnn_card, locator.mlp_card):
        assert card.command.startswith("nicol-app vision train")
        assert card.dataset["made_with"] and card.dataset["made_with"][0].startswith("nicol-app dataset make")
        assert card.train["seed"] is not None


def test_both_pipelines_locate_the_object_in_fresh_scenes(locator: Locator, scene: VisionScene) -> None:
    rng = np.random.default_rng(2026)  # scenes no dataset was drawn from
    cnn_errors, colour_errors = [], []
    while len(cnn_errors) < 6:
        draw = draw_scene(rng, Randomisation(), scene.config)
        frame = scene.render(draw)
        try:
            cnn = locator.locate_frame(frame, "cnn")
        except ObjectNotFoundError:
            continue  # hidden behind a hand or at the picture's edge: the detector refuses it
        colour = locator.locate_frame(frame, "colour")
        cnn_errors.append(np.hypot(cnn.x_m - draw.table_xy_m[0], cnn.y_m - draw.table_xy_m[1]))
        colour_errors.append(np.hypot(colour.x_m - draw.table_xy_m[0], colour.y_m - draw.table_xy_m[1]))
        assert 0.0 < cnn.confidence <= 1.0 and cnn.confidence == colour.confidence
    assert float(np.median(cnn_errors)) < CNN_TOLERANCE_M, cnn_errors
    assert float(np.median(colour_errors)) < COLOUR_TOLERANCE_M, colour_errors


def test_an_empty_table_is_not_found(locator: Locator, scene: VisionScene) -> None:
    draw = draw_scene(np.random.default_rng(1), Randomisation(), scene.config)
    with pytest.raises(ObjectNotFoundError, match="not found"):
        locator.locate_frame(scene.render(draw, with_object=False))


def test_a_picture_of_another_camera_shape_is_refused(locator: Locator) -> None:
    with pytest.raises(VisionError, match="trained on 640x480"):
        locator.locate_frame(np.zeros((100, 400, 3), dtype=np.uint8))


def _run(robot: SimRobot, action: SkillAction[Location], limit_s: float = 5.0) -> None:
    while not action.done and robot.clock.now_s() < limit_s:
        robot.clock.advance(0.05)
        action.poll()


def test_the_skill_turns_the_head_and_finds_the_object(locator: Locator) -> None:
    config = SimConfig(objects=[grasp_object((0.6, -0.4))], look_at_table_head_rad=(0.3, 0.5))
    with SimRobot(config) as robot:
        action = locate(robot, "grasp_object", locator)
        assert action.status is SkillStatus.RUNNING  # the head has to turn first
        _run(robot, action)
        assert action.status is SkillStatus.SUCCEEDED, action.reason
        assert action.value is not None
        assert np.hypot(action.value.x_m - 0.6, action.value.y_m + 0.4) < CNN_TOLERANCE_M
        assert np.allclose(robot.head.read(), (0.0, 0.9), atol=0.01)


def test_the_skill_fails_clearly_without_the_object(locator: Locator) -> None:
    with SimRobot(SimConfig(objects=[])) as robot:
        action = locate(robot, "grasp_object", locator, pipeline="colour")
        _run(robot, action)
        assert action.status is SkillStatus.FAILED and "not found" in action.reason
    with SimRobot(SimConfig(objects=[])) as robot:
        unknown = locate(robot, "teapot", locator)
        assert unknown.status is SkillStatus.FAILED and "teapot" in unknown.reason


@pytest.mark.parametrize("pipeline", ["cnn", "colour"])
def test_a_second_object_that_looks_the_same_is_ambiguous_not_answered(locator: Locator, pipeline: str) -> None:
    """Observed: with a second red/blue cylinder on the table, both learned pipelines answered for the decoy."""
    objects = [grasp_object((0.5, -0.3)), grasp_object((0.4, -0.6), name="decoy")]
    with SimRobot(SimConfig(objects=objects)) as robot:
        action = locate(robot, "grasp_object", locator, pipeline=pipeline)  # type: ignore[arg-type]
        _run(robot, action)
        assert action.status is SkillStatus.FAILED, action.value
        assert "ambiguous: 2 red tops" in action.reason and "pipeline: describe" in action.reason
        named = [tuple(map(float, pair)) for pair in re.findall(r"\((-?[0-9.]+), (-?[0-9.]+)\)", action.reason)]
        for truth in ((0.5, -0.3), (0.4, -0.6)):
            assert any(math.dist(place, truth) < COLOUR_TOLERANCE_M for place in named), (truth, named)


def test_a_red_top_without_a_blue_bottom_does_not_hide_the_object() -> None:
    """The largest red blob (a red box) has no blue bottom: the next red top, which has, is the object."""
    detector = ColourDetector()
    frame = np.zeros((48, 64, 3), dtype=np.uint8)
    frame[5:20, 5:20] = (220, 20, 20)  # a big red box, nothing blue under it
    frame[30:34, 40:44] = (220, 20, 20)  # the object's red top
    frame[34:40, 40:44] = (20, 40, 220)  # and its blue bottom
    found = detector.detect_all(frame)
    assert len(found) == 1
    detection = detector.detect(frame)
    assert detection is not None and abs(detection.top_xy_px[0] - 41.5) < 0.5


class _HeldExecutor(Executor):
    """Keeps every job pending until `finish()`: the frame's work running elsewhere, as on a thread pool."""

    def __init__(self) -> None:
        self.jobs: list[tuple[Future[Any], Callable[[], Any]]] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        self.jobs.append((future, lambda: fn(*args, **kwargs)))
        return future

    def finish(self) -> None:
        for future, job in self.jobs:
            if future.set_running_or_notify_cancel():
                future.set_result(job())


def test_the_frame_is_worked_on_in_the_executor_and_a_cancel_drops_it(locator: Locator) -> None:
    config = SimConfig(objects=[grasp_object((0.6, -0.4))])
    with SimRobot(config) as robot:
        held = _HeldExecutor()
        action = locate(robot, "grasp_object", locator, executor=held)
        _run(robot, action, limit_s=2.0)  # the head is there, the frame's job waits in the executor
        assert action.status is SkillStatus.RUNNING and len(held.jobs) == 1
        held.finish()
        assert action.poll() is SkillStatus.SUCCEEDED and action.value is not None
        cancelled = locate(robot, "grasp_object", locator, executor=(second := _HeldExecutor()))
        _run(robot, cancelled, limit_s=4.0)
        cancelled.cancel("the person left")
        assert cancelled.status is SkillStatus.CANCELLED and second.jobs[0][0].cancelled()


def test_an_error_in_the_frames_work_fails_the_skill_with_it(locator: Locator, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*_: object) -> Location:
        raise RuntimeError("the model file went away")

    monkeypatch.setattr(locator, "locate_frame", broken)
    with SimRobot(SimConfig(objects=[grasp_object((0.6, -0.4))])) as robot:
        action = locate(robot, "grasp_object", locator)
        _run(robot, action)
        assert action.status is SkillStatus.FAILED and action.reason == "the model file went away"
