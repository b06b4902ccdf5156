"""`nicol-app vision locate`: where an object stands, from eye pictures (the runtime's `locate`).

The learned pipelines (`cnn`, `colour`) know only the paper's object and take one left-eye picture in the
look-at-table pose. `describe` finds any object a scenario declares in `world.objects`, by its shape, size and
colours, as the `locate` node does: the pictures stand in for the looks of a table scan, each with the eye and the
head pose (yaw, pitch) it was taken from, which place the camera in the world.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
import typer

from nicol.config.errors import ConfigError
from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove, Camera, Head, Robot
from nicol.hardware.model.parts import LOOK_AT_TABLE_HEAD_RAD
from nicol.hardware.safety import GuardedTargets
from nicol.skills.vision.pipelines import DESCRIBE_PIPELINE, LEARNED_PIPELINES, LOCATE_PIPELINES, LocatePipeline

if TYPE_CHECKING:
    from nicol.skills.vision.locate import Location, ObjectNotFoundError

EYES = ("left", "right")


def vision_locate(
    pictures: Annotated[
        list[Path] | None, typer.Argument(help="eye pictures (PNG); describe: up to one per look of a table scan")
    ] = None,
    image: Annotated[
        Path | None, typer.Option("--image", help="a left-eye picture in the look-at-table pose (PNG)")
    ] = None,
    scenario: Annotated[
        Path | None, typer.Option("--scenario", help="the scenario whose world.objects declare the object")
    ] = None,
    object_name: Annotated[
        str | None, typer.Option("--object", help="the object to find (default: the paper's grasp_object)")
    ] = None,
    pipeline: Annotated[
        str | None,
        typer.Option(
            "--pipeline",
            help=f"{', '.join(LOCATE_PIPELINES)} (default: the scenario's skills.vision_pipeline, without one cnn)",
        ),
    ] = None,
    eye: Annotated[str, typer.Option("--eye", help="describe: the eye the pictures were taken with")] = "left",
    head: Annotated[
        list[str] | None,
        typer.Option(
            "--head",
            help="describe: head YAW,PITCH [rad] a picture was taken from, one for all or one per picture in order "
            "(default: the look-at-table pose)",
        ),
    ] = None,
    weights: Annotated[Path | None, typer.Option("--weights", help="folder with cnn_xy.pt and mlp_xy.pt")] = None,
) -> None:
    """Where the object stands on the table, as JSON (exit 1 with found false when it is not seen)."""
    from nicol.skills.vision.locate import KNOWN_OBJECTS, ObjectNotFoundError
    from nicol.skills.vision.pictures import read_picture

    files = [*(pictures or []), *([image] if image is not None else [])]
    chosen = _pipeline(pipeline, scenario)
    name = object_name or KNOWN_OBJECTS[0]
    if chosen == DESCRIBE_PIPELINE:
        if scenario is None:
            raise ConfigError("the describe pipeline finds an object a scenario declares: give --scenario FILE")
        if eye not in EYES:
            raise ConfigError(f"unknown eye {eye!r}; choose {' or '.join(EYES)}", field="--eye")
        poses = _head_poses(head or [], len(files))
        frames = [read_picture(path) for path in files]  # bounded: regular files, at most the largest camera frame
        location = _locate_described(scenario, name, [Picture(f, p) for f, p in zip(frames, poses, strict=True)], eye)
    else:
        if name not in KNOWN_OBJECTS:
            raise ConfigError(
                f"the {chosen} pipeline knows only {', '.join(KNOWN_OBJECTS)} (the paper's object); "
                f"find {name!r} with --pipeline {DESCRIBE_PIPELINE} --scenario FILE",
                field="--object",
            )
        if len(files) != 1 or head or eye != "left":
            raise ConfigError(
                f"the {chosen} pipeline takes one left-eye picture in the look-at-table pose, got {len(files)} "
                f"picture(s){' and --head' if head else ''}{' and --eye' if eye != 'left' else ''}"
            )
        location = _locate_learned(read_picture(files[0]), chosen, weights)
    if isinstance(location, ObjectNotFoundError):
        typer.echo(json.dumps({"found": False, "reason": str(location)}))
        raise typer.Exit(1)
    typer.echo(json.dumps(location.as_json()))


def _pipeline(given: str | None, scenario: Path | None) -> LocatePipeline:
    """The pipeline asked for, else the scenario's `skills.vision_pipeline`, else `cnn`."""
    if given is None:
        if scenario is None:
            return LEARNED_PIPELINES[0]
        from nicol.behaviors.scenario import load_scenario

        return load_scenario(scenario).header.skills.vision_pipeline
    for known in LOCATE_PIPELINES:
        if given == known:
            return known
    raise ConfigError(f"unknown pipeline {given!r}; choose {', '.join(LOCATE_PIPELINES)}", field="--pipeline")


def _head_poses(given: Sequence[str], pictures: int) -> list[tuple[float, float]]:
    """One head pose per picture: each given (`YAW,PITCH`), one for all, or the look-at-table pose."""
    from nicol.skills.vision.locate import SCAN_HEAD_POSES_RAD

    looks = len(SCAN_HEAD_POSES_RAD["table"])
    if not 1 <= pictures <= looks:
        raise ConfigError(f"give 1 to {looks} pictures (the looks of a table scan), got {pictures}")
    if len(given) not in (0, 1, pictures):
        raise ConfigError(f"give one head pose for all pictures or one per picture ({pictures}), got {len(given)}")
    poses = [_yaw_pitch(text) for text in given] or [LOOK_AT_TABLE_HEAD_RAD]
    return poses * pictures if len(poses) == 1 else poses


def _yaw_pitch(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        yaw, pitch = (float(part) for part in parts)
    except ValueError:
        raise ConfigError(f"expected YAW,PITCH in rad (e.g. 0.0,0.9), got {text!r}", field="--head") from None
    return yaw, pitch


def _locate_learned(
    frame: UInt8Array, pipeline: LocatePipeline, weights: Path | None
) -> Location | ObjectNotFoundError:
    from nicol.skills.vision.locate import Locator, ObjectNotFoundError

    try:
        return Locator(weights).locate_frame(frame, pipeline)
    except ObjectNotFoundError as missing:
        return missing


def _locate_described(scenario: Path, name: str, pictures: list[Picture], eye: str) -> Location | ObjectNotFoundError:
    """`locate` by description over the pictures, the object's looks and the others' from the scenario."""
    from nicol.behaviors.scenario import load_scenario
    from nicol.behaviors.specs import suggestion
    from nicol.skills.action import SkillStatus
    from nicol.skills.vision.locate import DescribeRequest, ObjectNotFoundError, locate
    from nicol.skills.vision.looks import ObjectLooks

    declared = {item.name: item for item in load_scenario(scenario).header.world.table_objects()}
    if name not in declared:
        raise ConfigError(
            f"no object {name!r} in world.objects{suggestion(name, list(declared))} "
            f"(declared: {', '.join(declared) or 'none'})",
            source=str(scenario),
            field="--object",
        )
    others = tuple(ObjectLooks.from_declaration(item) for other, item in declared.items() if other != name)
    side: Literal["left", "right"] = "right" if eye == "right" else "left"
    request = DescribeRequest(ObjectLooks.from_declaration(declared[name]), others, eye=side)
    action = locate(PicturesRobot(pictures, side), name, None, pipeline=DESCRIBE_PIPELINE, request=request)
    # The pictures are all there and the work runs inline: the scan has ended before `locate` returns.
    assert action.poll() is not SkillStatus.RUNNING, "a look of the pictures did not end"
    if action.status is SkillStatus.SUCCEEDED and action.value is not None:
        return action.value
    return ObjectNotFoundError(action.reason)


@dataclass(frozen=True)
class Picture:
    """An eye picture and the head pose (yaw, pitch) [rad] it was taken from."""

    frame: UInt8Array
    head_rad: tuple[float, float]


class PicturesRobot(Robot):
    """A robot that has only the pictures: each look the head turns for shows the next one, from the head pose it
    was taken from (the view `describe` computes). Past the last picture the head stays and sees it again, which
    the looks merge as the same objects seen twice."""

    backend = "pictures"

    def __init__(self, pictures: Sequence[Picture], eye: Literal["left", "right"]) -> None:
        self.head = _PicturesHead(pictures)
        self.cameras = {f"{eye}_eye": _PicturesCamera(f"{eye}_eye", self.head)}
        self.arms = {}
        self.hands = {}

    def connect(self) -> None:
        """Nothing to open."""

    def disconnect(self) -> None:
        """Nothing to close."""


class _PicturesHead(Head):
    joint_names = ("joint_head_z", "joint_head_y")

    def __init__(self, pictures: Sequence[Picture]) -> None:
        self.pictures = list(pictures)
        self.shown = -1

    @property
    def picture(self) -> Picture:
        return self.pictures[max(self.shown, 0)]

    def read(self) -> FloatArray:
        return np.array(self.picture.head_rad, dtype=float)

    def move_to(self, yaw_rad: float, pitch_rad: float, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        self.shown = min(self.shown + 1, len(self.pictures) - 1)
        sent = ArmMove(GuardedTargets(self.read(), ()), 0.0)
        return CommandHandle.completed("head move to the next picture", sent)

    def stop(self) -> None:
        """The head does not move."""


class _PicturesCamera(Camera):
    def __init__(self, name: str, head: _PicturesHead) -> None:
        self.name = name
        self._head = head
        self.height_px, self.width_px = head.picture.frame.shape[:2]

    def capture(self) -> UInt8Array:
        return self._head.picture.frame
