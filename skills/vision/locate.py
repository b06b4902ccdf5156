"""`locate(object)`: where the grasp object stands on the table, from one eye-camera picture.

The skill turns the head to the look-at-table pose the models were trained in, takes a left-eye frame, and runs a
pipeline: the CNN (picture -> table x, y, the default) or the colour detector + MLP. Both models are shipped with
the package and read from disk only.

"Not found" is a failure, never a guess: the colour detector must see the object's red top and blue bottom (an
empty table or a hidden object fails), and the answer must lie inside the area the models were trained on. The
confidence is the agreement of the two independent pipelines, exp(-d / 10 mm) for a distance d between their
answers: close to 1 when both see the object in the same place.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
import torch

from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove, Robot
from nicol.skills.action import COMMAND_TO_SKILL_STATUS, FinishedAction, InlineExecutor, SkillAction, SkillStatus
from nicol.skills.vision.detector import ColourDetector, Detection, VisionError, check_frame, downsample
from nicol.skills.vision.models import ModelCard, images_to_tensor, load_model

UInt8Array = npt.NDArray[np.uint8]
LocatePipeline = Literal["cnn", "colour"]
LOCATE_PIPELINES: tuple[LocatePipeline, ...] = ("cnn", "colour")
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CNN_WEIGHTS = "cnn_xy.pt"
MLP_WEIGHTS = "mlp_xy.pt"
EYE_CAMERA = "left_eye"
KNOWN_OBJECTS = ("grasp_object",)  # what the colour detector and the models were trained on
AGREEMENT_SCALE_M = 0.010
AREA_MARGIN_M = 0.02  # answers this far outside the trained area still count as inside (model error)
# The pose the shipped models were trained in (the simulator's standard look-at-table pose, yaw and pitch).
LOOK_AT_TABLE_HEAD_RAD = (0.0, 0.9)


class ObjectNotFoundError(VisionError):
    """The picture does not show the object where the models can place it."""


@dataclass(frozen=True)
class Location:
    """The object's table position [m, world x y], how sure the answer is (0..1), and what gave it."""

    object_name: str
    x_m: float
    y_m: float
    confidence: float
    pipeline: LocatePipeline
    cnn_xy_m: tuple[float, float]
    colour_xy_m: tuple[float, float]

    def as_json(self) -> dict[str, object]:
        return {
            "found": True,
            "object": self.object_name,
            "x_m": round(self.x_m, 5),
            "y_m": round(self.y_m, 5),
            "confidence": round(self.confidence, 4),
            "pipeline": self.pipeline,
            "cnn_xy_m": [round(v, 5) for v in self.cnn_xy_m],
            "colour_xy_m": [round(v, 5) for v in self.colour_xy_m],
        }


class Locator:
    """The shipped CNN and colour + MLP models, and the rules for "not found"."""

    def __init__(self, weights_dir: Path | None = None, detector: ColourDetector | None = None) -> None:
        folder = weights_dir or WEIGHTS_DIR
        self.cnn, self.cnn_card = load_model(folder / CNN_WEIGHTS)
        self.mlp, self.mlp_card = load_model(folder / MLP_WEIGHTS)
        for card, name in ((self.cnn_card, CNN_WEIGHTS), (self.mlp_card, MLP_WEIGHTS)):
            if card.target != "xy":
                raise VisionError(f"{folder / name}: a {card.target} model, expected one giving table x, y")
        self.detector = detector or ColourDetector()
        torch.set_num_threads(1)  # one image at a time: threads cost more than they give

    @property
    def frame_size_px(self) -> tuple[int, int]:
        width, height = self.mlp_card.frame_size_px
        return int(width), int(height)

    def _check_aspect(self, frame_rgb: UInt8Array) -> None:
        height, width = frame_rgb.shape[:2]
        trained_w, trained_h = self.frame_size_px
        if abs(width / height - trained_w / trained_h) > 0.01:
            raise VisionError(
                f"the picture is {width}x{height}; the models were trained on {trained_w}x{trained_h} eye frames "
                "(take it with `nicol-app sim snapshot --camera left_eye`)"
            )

    def predict_cnn(self, frame_rgb: UInt8Array) -> tuple[float, float]:
        xy = self.cnn.predict(images_to_tensor(downsample(frame_rgb)[None]))[0].numpy()
        return float(xy[0]), float(xy[1])

    def predict_colour(self, detection: Detection) -> tuple[float, float]:
        features = torch.tensor(detection.normalised_features()[None], dtype=torch.float32)
        xy = self.mlp.predict(features)[0].numpy()
        return float(xy[0]), float(xy[1])

    def _inside(self, xy: tuple[float, float], card: ModelCard) -> bool:
        (x_low, x_high), (y_low, y_high) = card.trained_area_m["x"], card.trained_area_m["y"]
        m = AREA_MARGIN_M
        return x_low - m <= xy[0] <= x_high + m and y_low - m <= xy[1] <= y_high + m

    def locate_frame(
        self, frame_rgb: UInt8Array, pipeline: LocatePipeline = "cnn", object_name: str = "grasp_object"
    ) -> Location:
        """The object's table position in a full eye frame taken in the look-at-table pose."""
        check_frame(frame_rgb)
        if pipeline not in LOCATE_PIPELINES:
            raise VisionError(f"unknown pipeline {pipeline!r}; choose {' or '.join(LOCATE_PIPELINES)}")
        if object_name not in KNOWN_OBJECTS:
            raise ObjectNotFoundError(
                f"no model knows an object named {object_name!r} (known: {', '.join(KNOWN_OBJECTS)})"
            )
        self._check_aspect(frame_rgb)
        detection = self.detector.detect(frame_rgb)
        if detection is None:
            raise ObjectNotFoundError(f"{object_name} not found: no red top with a blue bottom in the picture")
        colour_xy = self.predict_colour(detection)
        cnn_xy = self.predict_cnn(frame_rgb)
        chosen = cnn_xy if pipeline == "cnn" else colour_xy
        card = self.cnn_card if pipeline == "cnn" else self.mlp_card
        if not self._inside(chosen, card):
            raise ObjectNotFoundError(
                f"{object_name} seen outside the trained area (x {chosen[0]:.3f} m, y {chosen[1]:.3f} m; "
                f"trained on x {card.trained_area_m['x']}, y {card.trained_area_m['y']})"
            )
        agreement_m = math.dist(cnn_xy, colour_xy)
        confidence = math.exp(-agreement_m / AGREEMENT_SCALE_M)
        return Location(object_name, chosen[0], chosen[1], confidence, pipeline, cnn_xy, colour_xy)


class LocateAction(SkillAction[Location]):
    """Head to the look-at-table pose, then one frame through the locator (in the executor)."""

    def __init__(
        self,
        robot: Robot,
        locator: Locator,
        object_name: str,
        pipeline: LocatePipeline,
        executor: Executor,
        head_rad: tuple[float, float],
    ) -> None:
        super().__init__(f"locate {object_name} ({pipeline})")
        self._robot = robot
        self._locator = locator
        self._object = object_name
        self._pipeline = pipeline
        self._executor = executor
        self._head: CommandHandle[ArmMove] | None = robot.head.move_to(*head_rad)
        self._future: Future[Location] | None = None
        self._step()

    def _step(self) -> None:
        if self._head is not None:
            status = COMMAND_TO_SKILL_STATUS[self._head.status]
            self._set_progress(0.8 * self._head.progress)
            if status is SkillStatus.RUNNING:
                return
            if status is not SkillStatus.SUCCEEDED:
                self._fail(f"head did not reach the look-at-table pose: {self._head.reason or status.value}")
                return
            self._head = None
            camera = self._robot.cameras.get(EYE_CAMERA)
            if camera is None:
                self._fail(f"the robot has no {EYE_CAMERA} camera")
                return
            frame = camera.capture()
            job: Callable[[], Location] = lambda: self._locator.locate_frame(frame, self._pipeline, self._object)  # noqa: E731
            self._future = self._executor.submit(job)
        assert self._future is not None
        if not self._future.done():
            return
        error = self._future.exception()
        if error is None:
            self._succeed(self._future.result())
        elif isinstance(error, VisionError):
            self._fail(str(error))
        else:
            raise error

    def _on_cancel(self) -> None:
        if self._head is not None:
            self._head.cancel(self.reason)
        if self._future is not None:
            self._future.cancel()


def locate(
    robot: Robot,
    object_name: str,
    locator: Locator,
    *,
    pipeline: LocatePipeline = "cnn",
    executor: Executor | None = None,
    head_rad: tuple[float, float] = LOOK_AT_TABLE_HEAD_RAD,
) -> SkillAction[Location]:
    """Start locating `object_name`; the action succeeds with a `Location` or fails saying why it is not found."""
    if object_name not in KNOWN_OBJECTS:
        return FinishedAction(
            f"locate {object_name}",
            failure=f"no model knows an object named {object_name!r} (known: {', '.join(KNOWN_OBJECTS)})",
        )
    if pipeline not in LOCATE_PIPELINES:
        return FinishedAction(f"locate {object_name}", failure=f"unknown pipeline {pipeline!r}")
    return LocateAction(robot, locator, object_name, pipeline, executor or InlineExecutor(), head_rad)
