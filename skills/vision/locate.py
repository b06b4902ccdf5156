"""`locate(object)`: where an object stands on the table, from eye-camera pictures.

Three pipelines. `describe` (the default of `Skills`) finds any declared object by its declaration (shape, size,
colours; `nicol.skills.vision.describe`): the head takes the looks of a scan (at a hint first, then the table or
one half), every frame is searched, and the candidates decide: one is the answer, several are "ambiguous" unless a
hint picks the nearest, none is "not found". Its confidence is the seen share of the object's expected outline.

The paper's learned pipelines, the CNN (picture -> table x, y) and the colour detector + MLP, know only the
paper's object: the skill turns the head to the look-at-table pose the models were trained in and takes one
left-eye frame. "Not found" is a failure, never a guess: the colour detector must see the object's red top and
blue bottom, only one such pair ("ambiguous" otherwise), and the answer must lie inside the area the models were
trained on. Their confidence is the agreement
of the two, exp(-d / 10 mm) for a distance d between their answers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from functools import cache, partial
from pathlib import Path
from typing import Generic, Literal, TypeVar

import numpy as np
import torch

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove, Robot
from nicol.hardware.model.camera import CameraView
from nicol.hardware.model.parts import LOOK_AT_TABLE_HEAD_RAD
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.skills.action import (
    COMMAND_TO_SKILL_STATUS,
    FinishedAction,
    InlineExecutor,
    SkillAction,
    SkillStatus,
    WorkerAction,
)
from nicol.skills.gaze import GazeSolver
from nicol.skills.vision.describe import Candidate, DescribedLocator, merge_candidates
from nicol.skills.vision.detector import ColourDetector, Detection, VisionError, check_frame, downsample
from nicol.skills.vision.looks import ObjectLooks
from nicol.skills.vision.models import ModelCard, images_to_tensor, load_model
from nicol.skills.vision.pipelines import DESCRIBE_PIPELINE, LEARNED_PIPELINES, LOCATE_PIPELINES, LocatePipeline

ValueT = TypeVar("ValueT")
WorkT = TypeVar("WorkT")
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CNN_WEIGHTS = "cnn_xy.pt"
MLP_WEIGHTS = "mlp_xy.pt"
EYE_CAMERA = "left_eye"
KNOWN_OBJECTS = ("grasp_object",)  # what the colour detector and the models were trained on
AGREEMENT_SCALE_M = 0.010
AREA_MARGIN_M = 0.02  # answers this far outside the trained area still count as inside (model error)
# The pose the shipped models were trained in (the simulator's standard look-at-table pose, yaw and pitch).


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
    cnn_xy_m: tuple[float, float] | None = None
    colour_xy_m: tuple[float, float] | None = None
    candidates: tuple[tuple[float, float, float], ...] = ()  # describe: every fitting candidate's x, y, confidence

    def as_json(self) -> dict[str, object]:
        found: dict[str, object] = {
            "found": True,
            "object": self.object_name,
            "x_m": round(self.x_m, 5),
            "y_m": round(self.y_m, 5),
            "confidence": round(self.confidence, 4),
            "pipeline": self.pipeline,
        }
        if self.cnn_xy_m is not None and self.colour_xy_m is not None:
            found["cnn_xy_m"] = [round(v, 5) for v in self.cnn_xy_m]
            found["colour_xy_m"] = [round(v, 5) for v in self.colour_xy_m]
        if self.pipeline == DESCRIBE_PIPELINE:
            found["candidates"] = [[round(x, 4), round(y, 4), round(c, 3)] for x, y, c in self.candidates]
        return found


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
        if pipeline not in LEARNED_PIPELINES:
            raise VisionError(f"unknown learned pipeline {pipeline!r}; choose {' or '.join(LEARNED_PIPELINES)}")
        if object_name not in KNOWN_OBJECTS:
            raise ObjectNotFoundError(
                f"no model knows an object named {object_name!r} (known: {', '.join(KNOWN_OBJECTS)})"
            )
        self._check_aspect(frame_rgb)
        detections = self.detector.detect_all(frame_rgb)
        if not detections:
            raise ObjectNotFoundError(f"{object_name} not found: no red top with a blue bottom in the picture")
        if len(detections) > 1:  # the models answer for one object: never pick one of several alike
            places = ", ".join(f"({x:.3f}, {y:.3f})" for x, y in map(self.predict_colour, detections))
            raise ObjectNotFoundError(
                f"{object_name} is ambiguous: {len(detections)} red tops over blue bottoms in the picture, at about "
                f"{places} m; use `pipeline: describe` with `near:` to choose"
            )
        detection = detections[0]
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


class _LookingAction(SkillAction[ValueT], Generic[ValueT, WorkT]):
    """An action that turns the head, takes a frame once it is there and hands the frame's work to a `WorkerAction`."""

    def __init__(self, description: str) -> None:
        super().__init__(description)
        self._head: CommandHandle[ArmMove] | None = None
        self._work: WorkerAction[WorkT] | None = None

    def _head_arrived(self, head: CommandHandle[ArmMove], failure: str) -> bool:
        """True once the head is there; a head that failed fails this action with `failure` and its reason."""
        status = COMMAND_TO_SKILL_STATUS[head.status]
        if status is SkillStatus.RUNNING:
            return False
        if status is not SkillStatus.SUCCEEDED:
            self._fail(f"{failure}: {head.reason or status.value}")
            return False
        return True

    def _work_result(self, work: WorkerAction[WorkT]) -> WorkT | None:
        """The work's result once it has one; work that failed fails this action with its reason."""
        if work.poll() is SkillStatus.RUNNING:
            return None
        if work.status is not SkillStatus.SUCCEEDED:
            self._fail(work.reason)
        return work.value

    def _on_cancel(self) -> None:
        if self._head is not None:
            self._head.cancel(self.reason)
        if self._work is not None:
            self._work.cancel(self.reason)


class LocateAction(_LookingAction[Location, Location]):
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
        self._head = robot.head.move_to(*head_rad)
        self._step()

    def _step(self) -> None:
        if self._head is not None:
            self._set_progress(0.8 * self._head.progress)
            if not self._head_arrived(self._head, "head did not reach the look-at-table pose"):
                return
            self._head = None
            camera = self._robot.cameras.get(EYE_CAMERA)
            if camera is None:
                self._fail(f"the robot has no {EYE_CAMERA} camera")
                return
            frame = camera.capture()
            job = partial(self._locator.locate_frame, frame, self._pipeline, self._object)
            self._work = WorkerAction(self.description, self._executor, job)
        assert self._work is not None
        location = self._work_result(self._work)
        if location is not None:
            self._succeed(location)


Region = Literal["table", "left", "right"]
# Head yaw and pitch [rad] of the looks a scan takes: straight down the table first (the eyes' wide field sees most
# of it), then each half (positive yaw looks to the left, positive y).
SCAN_HEAD_POSES_RAD: dict[Region, tuple[tuple[float, float], ...]] = {
    "table": ((0.0, 0.9), (0.55, 0.95), (-0.55, 0.95)),
    "left": ((0.45, 0.95),),
    "right": ((-0.45, 0.95),),
}


@dataclass(frozen=True)
class DescribeRequest:
    """What `describe` looks for and where: the declared object, the eye, a hint, a part of the table."""

    looks: ObjectLooks
    others: tuple[ObjectLooks, ...] = ()  # the other declared objects (a blob that is part of one is not this one)
    eye: Literal["left", "right"] = "left"
    near_xy_m: tuple[float, float] | None = None
    region: Region = "table"


def scan_head_poses(request: DescribeRequest, solver: GazeSolver) -> list[tuple[float, float]]:
    """Head yaw and pitch for each look: at the hint first (when given), then the region's scan poses."""
    poses: list[tuple[float, float]] = []
    if request.near_xy_m is not None:
        x, y = request.near_xy_m
        solution = solver.solve(np.array([x, y, TABLE_TOP_Z_M + request.looks.height_m / 2.0]))
        poses.append((solution.yaw_rad, solution.pitch_rad))
    poses.extend(SCAN_HEAD_POSES_RAD[request.region])
    return poses


class DescribeLocateAction(_LookingAction[Location, list[Candidate]]):
    """Turn the head to each scan pose, take a frame, find the described object; decide when the looks are done.

    With a hint (`near_xy_m`), the first look is at it and the closest fitting candidate answers as soon as one is
    seen; without one, every look of the region is taken and more than one candidate is "ambiguous".
    """

    def __init__(self, robot: Robot, request: DescribeRequest, executor: Executor) -> None:
        super().__init__(f"locate {request.looks.name} (describe)")
        self._robot = robot
        self._request = request
        self._executor = executor
        self._locator = _described_locator()
        self._poses = scan_head_poses(request, _gaze_solver())
        self._camera_name = f"{request.eye}_eye"
        self._found: list[Candidate] = []
        self._blobs = 0
        self._look = 0
        if self._camera_name not in robot.cameras:
            self._fail(f"the robot has no {self._camera_name} camera")
            return
        self._turn()
        self._step()

    def _turn(self) -> None:
        yaw, pitch = self._poses[self._look]
        self._head = self._robot.head.move_to(yaw, pitch)

    def _step(self) -> None:
        while True:
            if self._head is not None:
                self._set_progress((self._look + 0.8 * self._head.progress) / len(self._poses))
                if not self._head_arrived(self._head, "the head did not turn to look"):
                    return
                self._head = None
                camera = self._robot.cameras[self._camera_name]
                frame = camera.capture()
                height, width = frame.shape[:2]
                view = self._locator.eye_model.camera_view(
                    self._camera_name, camera, self._robot.head.read(), width, height
                )
                job = partial(self._search, frame, view, self._request.looks)
                self._work = WorkerAction(self.description, self._executor, job)
            assert self._work is not None
            seen = self._work_result(self._work)
            if seen is None:
                return
            self._found = merge_candidates([*self._found, *seen], self._request.looks.footprint_radius_m)
            self._work = None
            hinted = self._request.near_xy_m is not None
            if (hinted and self._found) or self._look + 1 >= len(self._poses):
                self._decide()
                return
            self._look += 1
            self._turn()

    @property
    def candidates_seen(self) -> tuple[tuple[float, float, float], ...]:
        """Every fitting candidate the looks found so far, [x, y] [m] and confidence: what an answer or a failure
        ("ambiguous") was decided from, for the study log."""
        return tuple((c.x_m, c.y_m, c.confidence) for c in self._found)

    def _search(self, frame: UInt8Array, view: CameraView, looks: ObjectLooks) -> list[Candidate]:
        search = self._locator.search(frame, view, looks, self._request.others)
        self._blobs += search.blobs_judged
        return search.candidates

    def _decide(self) -> None:
        try:
            self._succeed(decide(self._request, self._found))
        except ObjectNotFoundError as error:
            self._fail(str(error))


def decide(request: DescribeRequest, found: Sequence[Candidate]) -> Location:
    """The answer from the candidates every look gave (merged): the only one, or the one nearest the hint.

    None is "not found" and several without a hint are "ambiguous", naming each one's position (ObjectNotFoundError).
    """
    name = request.looks.name
    if not found:
        where = "on the table" if request.region == "table" else f"on the {request.region} half of the table"
        raise ObjectNotFoundError(f"{name} not found {where}: nothing {_describe(request.looks)} in view")
    near = request.near_xy_m
    if near is not None:
        chosen = min(found, key=lambda c: math.hypot(c.x_m - near[0], c.y_m - near[1]))
    elif len(found) > 1:
        places = ", ".join(f"({c.x_m:.3f}, {c.y_m:.3f})" for c in found)
        raise ObjectNotFoundError(
            f"{name} is ambiguous: {len(found)} objects fit its description, at {places} m; give `near:` to choose"
        )
    else:
        chosen = found[0]
    candidates = tuple((c.x_m, c.y_m, c.confidence) for c in found)
    return Location(name, chosen.x_m, chosen.y_m, chosen.confidence, DESCRIBE_PIPELINE, candidates=candidates)


def _describe(looks: ObjectLooks) -> str:
    colours = " over ".join(str([round(c, 2) for c in colour]) for colour, _, _ in reversed(looks.parts()))
    return f"like a {colours} {looks.shape}"


@cache
def _described_locator() -> DescribedLocator:
    """One locator for every describe-locate: building one reads the kinematics table."""
    return DescribedLocator()


@cache
def _gaze_solver() -> GazeSolver:
    """One gaze solver for every describe-locate: building one reads the kinematics table."""
    return GazeSolver()


def locate(
    robot: Robot,
    object_name: str,
    locator: Locator | None,
    *,
    pipeline: LocatePipeline = "cnn",
    executor: Executor | None = None,
    head_rad: tuple[float, float] = LOOK_AT_TABLE_HEAD_RAD,
    request: DescribeRequest | None = None,
) -> SkillAction[Location]:
    """Start locating `object_name`; the action succeeds with a `Location` or fails saying why it is not found.

    `describe` needs the `request` (the object's declared looks and where to look); the learned pipelines need the
    shipped models (`locator`) and know only the paper's object.
    """
    if pipeline not in LOCATE_PIPELINES:
        return FinishedAction(f"locate {object_name}", failure=f"unknown pipeline {pipeline!r}")
    if pipeline == DESCRIBE_PIPELINE:
        if request is None:
            return FinishedAction(f"locate {object_name}", failure=f"no object named {object_name!r} is declared")
        if request.region not in SCAN_HEAD_POSES_RAD:
            known = ", ".join(SCAN_HEAD_POSES_RAD)
            return FinishedAction(f"locate {object_name}", failure=f"region: unknown {request.region!r} ({known})")
        if request.eye not in ("left", "right"):
            return FinishedAction(f"locate {object_name}", failure=f"eye: unknown {request.eye!r} (left, right)")
        return DescribeLocateAction(robot, request, executor or InlineExecutor())
    if object_name not in KNOWN_OBJECTS:
        return FinishedAction(
            f"locate {object_name}",
            failure=f"no model knows an object named {object_name!r} (known: {', '.join(KNOWN_OBJECTS)})",
        )
    assert locator is not None
    return LocateAction(robot, locator, object_name, pipeline, executor or InlineExecutor(), head_rad)
