"""Leaves that call NICOL's skills: gaze, face, speech, vision, reach and grasp.

Each leaf's parameters are what a researcher writes; `start` turns them (resolved against the blackboard) into
one skill call and `outputs` writes what the skill produced. Gaze targets are names (`person_face`,
`person_hand`, `person_left_hand`) or points: `[x, y, z]` in the world, or `[x, y]` on the table, looked at
where an object of the paper's size has its middle.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Final, Literal, TypeAlias

import numpy as np
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field, StrictFloat, StrictInt

from nicol.behaviors.leaf import ActionLeaf, ParamsT
from nicol.behaviors.specs import (
    ARM_NAMES,
    POINT,
    ArmOrKey,
    FlagOrKey,
    NodeParams,
    NodeSpec,
    ObjectNameOrKey,
    Param,
    ParamValues,
    TablePointOrKey,
    Text,
    leaf_spec,
    output_key,
    world_object_field,
)
from nicol.config.errors import NicolError
from nicol.face.frame import FaceFrame
from nicol.face.presets import PRESET_NAMES
from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import Robot, Utterance, holds
from nicol.hardware.model.parts import SIDES, Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.safety import JointTrajectory
from nicol.hardware.world import ObjectConfig, grasp_object
from nicol.skills.action import FinishedAction, SkillAction, SkillStatus
from nicol.skills.gaze import GazeSolution, GazeTarget
from nicol.skills.motion import GraspApproach, GraspObject
from nicol.skills.social import ShowExpressionAction
from nicol.skills.toolbox import Skills
from nicol.skills.vision.pipelines import LOCATE_PIPELINES, LocatePipeline

if TYPE_CHECKING:
    from nicol.skills.vision.locate import Location

GRASP_OBJECT_MID_HEIGHT_M = 0.07
PERSON_TARGETS: dict[str, Callable[[Skills], GazeTarget]] = {
    "person_face": lambda skills: skills.social.person_face(),
    "person_hand": lambda skills: skills.social.person_hand("right"),
    "person_left_hand": lambda skills: skills.social.person_hand("left"),
}
Cue = dict[str, str | bool]  # a cue's fields in the study log


class TargetError(NicolError):
    """A gaze or reach target that is neither a known name nor a point."""


def _not_a_point(what: str, value: object) -> TargetError:
    return TargetError(f"{what}: expected a point [x, y, z] or table [x, y], got {value!r}")


def point_from(value: Sequence[float], what: str) -> FloatArray:
    """A world point from `[x, y, z]`, or from table `[x, y]` at an object's mid-height."""
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.size == 2:
        point = np.array([point[0], point[1], TABLE_TOP_Z_M + GRASP_OBJECT_MID_HEIGHT_M])
    if point.size != 3 or not np.all(np.isfinite(point)):
        raise _not_a_point(what, value)
    return point


def table_point(value: tuple[float, float], what: str) -> tuple[float, float]:
    """A table point [x, y] that is a place on the table (a YAML `.inf` is a float too)."""
    if not all(math.isfinite(item) for item in value):
        raise _not_a_point(what, value)
    return value


GazeTargetValue = str | tuple[float, ...]  # a person target's name, or a point


def gaze_target(skills: Skills, value: GazeTargetValue) -> GazeTarget | FloatArray:
    if isinstance(value, str):
        named = PERSON_TARGETS.get(value)
        if named is not None:
            return named(skills)
        raise TargetError(f"target: unknown {value!r}; use {', '.join(PERSON_TARGETS)}, a point or `$key`")
    return point_from(value, "target")


def _target_text(value: GazeTargetValue) -> str:
    return value if isinstance(value, str) else str(np.round(np.asarray(value, dtype=float), 3).tolist())


PERSON_TARGET_NAMES: tuple[str, ...] = tuple(PERSON_TARGETS)
ExpressionOrKey = Annotated[str, Param(str, "an expression", names=PRESET_NAMES, kind="expression")]
PipelineOrKey = Annotated[str, Param(str, "a vision pipeline", names=LOCATE_PIPELINES, kind="vision pipeline")]


GazeTargetParam = Annotated[
    str | tuple[float, ...],
    Param(POINT, "a point [x, y, z] or table [x, y] [m]", names=PERSON_TARGET_NAMES, kind="gaze target"),
]


class SayParams(NodeParams):
    text: Text = Field(min_length=1, description="what NICOL says; `${key}` in it says a blackboard value")


class SayValues(ParamValues):
    text: str


class LookAtParams(NodeParams):
    target: GazeTargetParam = Field(
        description="person_face, person_hand, person_left_hand, [x, y, z] or table [x, y] [m]"
    )


class LookAtValues(ParamValues):
    target: GazeTargetValue


class ShowExpressionParams(NodeParams):
    expression: ExpressionOrKey = Field(description=f"one of {', '.join(PRESET_NAMES)}")
    morph_steps: Annotated[int | str, Param(Annotated[StrictInt, Field(ge=1, le=100)], "a whole number 1..100")] = (
        Field(4, description="ticks the morph from the current face takes")
    )


class ShowExpressionValues(ParamValues):
    expression: str
    morph_steps: int


class SayLeaf(ActionLeaf[SayParams, SayValues]):
    """Say something; succeeds when the speech has finished."""

    def start(self, values: SayValues) -> SkillAction[Utterance]:
        return self.context.skills.social.say(values.text)

    @property
    def said(self) -> str | None:
        """The words its last start said (the text, every `${key}` filled in), or None before it started; its
        label keeps the text as written, so two announcements of one node are told apart by these."""
        return None if self.values is None else self.values.text

    def cue(self, values: SayValues) -> Cue:
        return {"cue": "utterance", "text": values.text}


def words_said(node: Behaviour) -> str | None:
    """What a `say` node said when it last ran (None for any other node, or one that has not run)."""
    return node.said if isinstance(node, SayLeaf) else None


class LookAtLeaf(ActionLeaf[LookAtParams, LookAtValues]):
    """Turn the head so the gaze meets a target (clamped at the head's limits)."""

    def start(self, values: LookAtValues) -> SkillAction[GazeSolution]:
        return self.context.skills.social.look_at(gaze_target(self.context.skills, values.target))

    def cue(self, values: LookAtValues) -> Cue:
        return {"cue": "gaze", "target": _target_text(values.target)}


class FollowLeaf(ActionLeaf[LookAtParams, LookAtValues]):
    """Keep the gaze on a moving target until interrupted (use in a parallel)."""

    def start(self, values: LookAtValues) -> SkillAction[GazeSolution]:
        return self.context.skills.social.follow(gaze_target(self.context.skills, values.target))

    def cue(self, values: LookAtValues) -> Cue:
        return {"cue": "gaze", "target": _target_text(values.target), "follow": True}


class ShowExpressionLeaf(ActionLeaf[ShowExpressionParams, ShowExpressionValues]):
    """Morph the LED face into an expression.

    Where the scenario lists `face` in `optional_parts`, a face that cannot show it does not fail the node: the
    run goes on (a `note` in the log says so; the face's fault is an incident of its own).
    """

    def start(self, values: ShowExpressionValues) -> SkillAction[FaceFrame]:
        return self.context.skills.social.show_expression(values.expression, values.morph_steps)

    def update(self) -> Status:
        status = super().update()
        action = self.action
        face_failed = isinstance(action, ShowExpressionAction) and action.status is SkillStatus.FAILED
        if status is Status.FAILURE and face_failed and "face" in self.optional_parts:
            self.feedback_message = f"went on without the face (optional): {self.feedback_message}"
            self.context.events.record("note", node=self.name, message=self.feedback_message)
            return Status.SUCCESS
        return status

    def cue(self, values: ShowExpressionValues) -> Cue:
        return {"cue": "expression", "expression": values.expression}


AUTO_ARM: Final = "auto"
ArmChoice: TypeAlias = Side | Literal["auto"]  # an arm, or `auto`: the node chooses when it starts
ArmOrAutoOrKey = Annotated[str, Param(str, "right, left or auto", names=(*ARM_NAMES, AUTO_ARM), kind="arm")]


def arm_output_field() -> Any:  # a pydantic Field, typed Any as pydantic types it
    return output_key("arm", "where the arm used (right or left) is written when the node starts")


class ArmChoiceValues(ParamValues):
    """The values of a node that may choose its arm when it starts (`arm: auto`) and writes the one it used."""

    arm: ArmChoice
    arm_output: str


ArmChoiceT = typing.TypeVar("ArmChoiceT", bound=ArmChoiceValues)


class _ArmChoosingLeaf(ActionLeaf[ParamsT, ArmChoiceT]):
    """A leaf whose `arm: auto` it chooses when it starts; the arm it uses is `arm_used` (its cue names it)."""

    arm_used: Side = "right"

    def use_arm(self, values: ArmChoiceT, auto: Callable[[], Side]) -> Side:
        """The arm this activation uses (`auto` chooses it now), kept in `arm_used` and written to `arm_output`."""
        self.arm_used = auto() if values.arm == AUTO_ARM else values.arm
        self.context.blackboard.set(values.arm_output, self.arm_used)
        return self.arm_used


class ObjectParams(NodeParams):
    """An upright object on the table: its name and where it stands; its shape and size are its declaration's.

    `height_m` / `radius_m` need not be written (the declaration's are planned with); written, they must agree
    with it (a check error otherwise), so a file that repeats a size says the one the robot uses.
    """

    arm: ArmOrAutoOrKey = Field(
        "right", description="which hand; auto: the one that can reach the object (the nearer when both can)"
    )
    arm_output: str = arm_output_field()
    object: ObjectNameOrKey = world_object_field("grasp_object", "the object's name (one of `world.objects`)")
    at: TablePointOrKey = Field(
        "$object_position", description="where it stands: table [x, y] [m] or `$key` (what locate wrote)"
    )
    height_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.5)], "a height 0..0.5 m")] | None = (
        Field(None, description="the object's height, if written: its declaration's [m]")
    )
    radius_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.2)], "a radius 0..0.2 m")] | None = (
        Field(None, description="a cylinder's radius, if written: its declaration's (a box has none) [m]")
    )


class ObjectValues(ArmChoiceValues):
    object: str
    at: tuple[float, float]
    height_m: float | None
    radius_m: float | None


class PlaceParams(ObjectParams):
    arm: ArmOrAutoOrKey = Field("right", description="which hand; auto: the one that holds the object")
    to: TablePointOrKey = Field(description="where to stand it: table [x, y] [m] or `$key`")


class PlaceValues(ObjectValues):
    to: tuple[float, float]


class ArmParams(NodeParams):
    arm: ArmOrKey = Field("right", description="which arm")


class ArmValues(ParamValues):
    arm: Side


class LiftParams(ArmParams):
    height_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.4)], "a height 0..0.4 m")] = Field(
        0.10, description="how far up [m]"
    )


class LiftValues(ArmValues):
    height_m: float


class HandoverParams(NodeParams):
    arm: ArmOrAutoOrKey = Field("right", description="which arm; auto: the hand that holds an object (else right)")
    arm_output: str = arm_output_field()
    toward_person: FlagOrKey = Field(True, description="offer toward the person's hand when it is seen")
    output: str = output_key("handover_point", "where the hand ends up [m, world]")


class HandoverValues(ArmChoiceValues):
    toward_person: bool
    output: str


class PointAtParams(NodeParams):
    target: GazeTargetParam = Field(description="person_face, person_hand, [x, y, z] or table [x, y] [m]")
    arm: ArmOrKey | None = Field(None, description="which arm (default: the one on the target's side)")


class PointAtValues(ParamValues):
    target: GazeTargetValue
    arm: Side | None


Eye = Literal["left", "right"]
Region = Literal["table", "left", "right"]
EYE_NAMES: tuple[str, ...] = typing.get_args(Eye)
REGION_NAMES: tuple[str, ...] = typing.get_args(Region)
EyeOrKey = Annotated[str, Param(str, "left or right", names=EYE_NAMES, kind="eye")]
RegionOrKey = Annotated[str, Param(str, "table, left or right", names=REGION_NAMES, kind="region")]


class LocateParams(NodeParams):
    object: ObjectNameOrKey = world_object_field(
        "grasp_object",
        "what to look for: an object of `world.objects` (the learned pipelines: the paper's object)",
        vision=True,
    )
    pipeline: PipelineOrKey | None = Field(
        None, description=f"{' or '.join(LOCATE_PIPELINES)} (default: the scenario's `skills.vision_pipeline`)"
    )
    output: str = output_key("object_position", "the object's table [x, y] [m]")
    min_confidence: Annotated[float | str, Param(Annotated[StrictFloat, Field(ge=0, le=1)], "a number 0..1")] = Field(
        0.0, description="fail when the answer is less sure than this"
    )
    near: TablePointOrKey | None = Field(
        None, description="describe: look here first and take the fitting object closest to it (table [x, y] [m])"
    )
    region: RegionOrKey = Field("table", description="describe: where to scan: table, left or right half")
    eye: EyeOrKey = Field("left", description="describe: which eye camera looks")


class LocateValues(ParamValues):
    object: str
    pipeline: LocatePipeline | None
    output: str
    min_confidence: float
    near: tuple[float, float] | None
    region: Region
    eye: Eye


SIZE_TOLERANCE_M = 1e-6  # a size written on a node agrees with the declaration's within this


def declared_size_problem(
    declared: ObjectConfig, height_m: float | None, radius_m: float | None
) -> tuple[str, str] | None:
    """Where a node's written `height_m` / `radius_m` disagree with the object's declaration: (parameter, why)."""
    if height_m is not None and abs(height_m - declared.object_height_m) > SIZE_TOLERANCE_M:
        return "height_m", (
            f"height_m {height_m} m disagrees with world.objects {declared.name!r} ({declared.object_height_m} m "
            "tall); leave it out: the declared size is used"
        )
    if radius_m is None:
        return None
    if declared.shape == "box":
        return "radius_m", (
            f"radius_m: {declared.name!r} is a box (size_m {list(declared.size_m or ())}); leave it out: the "
            "declared size is used"
        )
    if declared.radius_m is not None and abs(radius_m - declared.radius_m) > SIZE_TOLERANCE_M:
        return "radius_m", (
            f"radius_m {radius_m} m disagrees with world.objects {declared.name!r} (radius {declared.radius_m} m); "
            "leave it out: the declared size is used"
        )
    return None


def _declared(skills: Skills, name: str) -> ObjectConfig:
    """The object's `world.objects` declaration (a name no scenario declares: the paper's object so named)."""
    found = (item for item in skills.objects if isinstance(item, ObjectConfig) and item.name == name)
    return next(found, None) or grasp_object(name=name)


def _grasp_object(skills: Skills, values: ObjectValues) -> GraspObject:
    """The object as the motion skills plan for it, where it stands (`at`): its shape and size its `world.objects`
    declaration's (a box grasped square to its faces, turned by its declared yaw). A `height_m` / `radius_m` the
    node wrote (or a `$key` filled) must agree with it, else TargetError says where they differ."""
    x_m, y_m = table_point(values.at, "at")
    declared = _declared(skills, values.object)
    problem = declared_size_problem(declared, values.height_m, values.radius_m)
    if problem is not None:
        raise TargetError(problem[1])
    return GraspObject.declared(declared, (x_m, y_m))


def planned_object_record(item: GraspObject) -> dict[str, Any]:
    """What a study log records of the object a motion is planned for: its shape, size and the grasp it gets."""
    size: dict[str, Any] = (
        {"size_m": [*item.footprint_m, item.height_m], "yaw_rad": item.yaw_rad}
        if item.shape == "box" and item.footprint_m is not None
        else {"height_m": item.height_m, "radius_m": item.half_width_m}
    )
    return {
        "name": item.name,
        "shape": item.shape,
        **size,
        "at": [round(item.base_m[0], 4), round(item.base_m[1], 4)],
        "grasp": "from above" if item.from_above else "from the side",
    }


def _holding_side(robot: Robot, wanted: str | None = None) -> Side | None:
    """The hand that holds `wanted` (or anything, when None); None when neither does."""
    for side in SIDES:
        held = robot.hands[side].holding()
        if held is not None and (wanted is None or holds(held, wanted)):
            return side
    return None


def _approach_details(skills: Skills, side: Side, before: dict[Side, GraspApproach]) -> dict[str, Any]:
    """The way this activation's plan to an object took, for its `leaf_end` record (none when it planned none)."""
    approach = skills.motion.last_approach.get(side)
    if approach is None or approach is before.get(side):
        return {}
    return {"approach": approach.as_record()}


class _ObjectLeaf(_ArmChoosingLeaf[ObjectParams, ObjectValues]):
    """A leaf about an object on the table: `arm: auto` takes the arm that can reach it.

    Its `leaf_start` record says what the motion is planned for (`planned_for`: shape, size, where, the grasp),
    its `leaf_end` the way the plan took (`approach`)."""

    motion: str | None = None  # the motion its cue names (the study log's `motion: grasp`); None: it makes no cue
    needs_graspable: ClassVar[bool] = True  # the object it names must be one a grasp can hold (checked on load)
    _approaches_before: dict[Side, GraspApproach] = {}  # noqa: RUF012 (replaced, never changed, per activation)

    def _arm(self, values: ObjectValues, item: GraspObject) -> Side:
        return self.use_arm(values, lambda: self.context.skills.motion.arm_for(item))

    def _object(self, values: ObjectValues) -> GraspObject:
        return _grasp_object(self.context.skills, values)

    def start_details(self, values: ObjectValues) -> dict[str, Any]:
        self._approaches_before = dict(self.context.skills.motion.last_approach)
        try:
            return {"planned_for": planned_object_record(self._object(values))}
        except NicolError:  # the start fails with the reason; the record says what was written
            return {}

    def end_details(self) -> dict[str, Any]:
        return _approach_details(self.context.skills, self.arm_used, self._approaches_before)

    def cue(self, values: ObjectValues) -> Cue | None:
        if self.motion is None:
            return None
        return {"cue": "motion", "motion": self.motion, "arm": self.arm_used, "object": values.object}


class GraspLeaf(_ObjectLeaf):
    """Open, reach the object, close until contact, check it is held."""

    motion = "grasp"

    def start(self, values: ObjectValues) -> SkillAction[Any]:
        item = self._object(values)
        return self.context.skills.grasping.grasp(self._arm(values, item), item)


class CanReachLeaf(_ObjectLeaf):
    """Succeed when the hand can reach the object (plans, does not move)."""

    needs_graspable = False  # a question: an object no grasp holds is answered no

    def start(self, values: ObjectValues) -> SkillAction[JointTrajectory]:
        item = self._object(values)
        return self.context.skills.motion.check_reach(self._arm(values, item), item)


class PickUpLeaf(GraspLeaf):
    """Grasp the object, then lift it off the table."""

    motion = "pick_up"  # its own word in the log and the annotation tiers, apart from a grasp that does not lift

    def start(self, values: ObjectValues) -> SkillAction[Any]:
        item = self._object(values)
        return self.context.skills.grasping.pick_up(self._arm(values, item), item)


class ReachLeaf(_ObjectLeaf):
    """Move the hand to grasp position at the object: a pre-grasp pose beside it (or above it), then straight in."""

    motion = "reach"

    def start(self, values: ObjectValues) -> SkillAction[FloatArray]:
        item = self._object(values)
        return self.context.skills.motion.reach(self._arm(values, item), item)


class PlaceLeaf(_ArmChoosingLeaf[PlaceParams, PlaceValues]):
    """Stand the held object on the table at a point, let go, draw back.

    `arm: auto` takes the hand that holds the object (the one that can reach the spot when neither does)."""

    needs_graspable: ClassVar[bool] = True
    _approaches_before: dict[Side, GraspApproach] = {}  # noqa: RUF012 (replaced, never changed, per activation)

    def start_details(self, values: PlaceValues) -> dict[str, Any]:
        self._approaches_before = dict(self.context.skills.motion.last_approach)
        try:
            item = _grasp_object(self.context.skills, values)
            to_x_m, to_y_m = table_point(values.to, "to")
        except NicolError:
            return {}
        return {"planned_for": planned_object_record(dataclasses.replace(item, base_m=(to_x_m, to_y_m, TABLE_TOP_Z_M)))}

    def end_details(self) -> dict[str, Any]:
        return _approach_details(self.context.skills, self.arm_used, self._approaches_before)

    def start(self, values: PlaceValues) -> SkillAction[Any]:
        to_x_m, to_y_m = table_point(values.to, "to")
        base = (to_x_m, to_y_m, TABLE_TOP_Z_M)
        item = _grasp_object(self.context.skills, values)
        there = dataclasses.replace(item, base_m=base)
        side = self.use_arm(
            values, lambda: _holding_side(self.context.robot, item.name) or self.context.skills.motion.arm_for(there)
        )
        return self.context.skills.grasping.place(side, item, base)

    def cue(self, values: PlaceValues) -> Cue:
        return {"cue": "motion", "motion": "place", "arm": self.arm_used, "object": values.object}


class ReleaseLeaf(ActionLeaf[ArmParams, ArmValues]):
    """Open the hand and draw it back."""

    def start(self, values: ArmValues) -> SkillAction[Any]:
        return self.context.skills.grasping.release(values.arm)


class RetractLeaf(ActionLeaf[ArmParams, ArmValues]):
    """Draw the hand straight back along the palm's normal."""

    def start(self, values: ArmValues) -> SkillAction[FloatArray]:
        return self.context.skills.motion.retract(values.arm)


class ParkLeaf(ActionLeaf[ArmParams, ArmValues]):
    """Move the arm back to its park pose, out of the way and out of view."""

    def start(self, values: ArmValues) -> SkillAction[FloatArray]:
        return self.context.skills.motion.park(values.arm)


class LiftLeaf(ActionLeaf[LiftParams, LiftValues]):
    """Raise the hand straight up."""

    def start(self, values: LiftValues) -> SkillAction[FloatArray]:
        return self.context.skills.motion.lift(values.arm, values.height_m)


class HandoverLeaf(_ArmChoosingLeaf[HandoverParams, HandoverValues]):
    """Offer the held object in front of the person (toward the person's hand when it is seen)."""

    def start(self, values: HandoverValues) -> SkillAction[FloatArray]:
        side = self.use_arm(values, lambda: _holding_side(self.context.robot) or "right")
        person_hand = None
        if values.toward_person:
            person_hand = self.context.robot.human_sensor.sense().hand_positions_m.get("right")
        return self.context.skills.motion.move_to_handover_pose(side, person_hand)

    def outputs(self, value: object) -> dict[str, list[float]]:
        side = self.arm_used
        joints = self.context.robot.arms[side].read_positions()
        position, _ = self.context.skills.motion.chains[side].pose(joints)
        return {self.params.output: [round(float(item), 4) for item in position]}

    def cue(self, values: HandoverValues) -> Cue:
        return {"cue": "motion", "motion": "handover", "arm": self.arm_used}


class PointAtLeaf(ActionLeaf[PointAtParams, PointAtValues]):
    """Point the hand at a target."""

    def start(self, values: PointAtValues) -> SkillAction[FloatArray]:
        target = gaze_target(self.context.skills, values.target)
        point = target if isinstance(target, np.ndarray) else target.locate()
        if point is None:
            return FinishedAction("point", failure=f"cannot see {values.target}")
        return self.context.skills.motion.point_at(point, values.arm)

    def cue(self, values: PointAtValues) -> Cue:
        return {"cue": "motion", "motion": "point", "target": _target_text(values.target)}


class LocateLeaf(ActionLeaf[LocateParams, LocateValues]):
    """Find a declared object on the table by how it looks; writes its table [x, y].

    The answer (or why there is none) also goes to the study log as a `perception` event.
    """

    _logged = True

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if (self.params.pipeline or self.context.skills.config.vision_pipeline) in ("cnn", "colour"):
            _ = self.context.skills.locator  # load the models now, not in the middle of the scenario

    def initialise(self) -> None:
        self._logged = False
        super().initialise()

    def start(self, values: LocateValues) -> SkillAction[Location]:
        near_xy_m = None if values.near is None else table_point(values.near, "near")
        return self.context.skills.locate(
            values.object, values.pipeline, eye=values.eye, near_xy_m=near_xy_m, region=values.region
        )

    def update(self) -> Status:
        status = super().update()
        action = self.action
        if action is not None and action.done and not self._logged:
            self._logged = True
            self._record(action)
        return status

    def _record(self, action: SkillAction[Location]) -> None:
        values = self.values  # None when a `$key` refused
        chosen = (values.pipeline if values is not None else None) or self.context.skills.config.vision_pipeline
        value = action.value
        if action.status is SkillStatus.SUCCEEDED and value is not None:
            candidates = [[round(float(x), 4), round(float(y), 4), round(float(c), 3)] for x, y, c in value.candidates]
            self.context.events.record(
                "perception",
                node=self.name,
                object=value.object_name,
                found=True,
                position_m=[round(float(value.x_m), 4), round(float(value.y_m), 4)],
                confidence=round(float(value.confidence), 4),
                pipeline=value.pipeline,
                candidates=candidates,
                refused=self.refusal(value),
            )
        else:
            from nicol.skills.vision.locate import DescribeLocateAction  # imports torch: only once a locate ran

            seen = action.candidates_seen if isinstance(action, DescribeLocateAction) else ()
            candidates = [[round(float(x), 4), round(float(y), 4), round(float(c), 3)] for x, y, c in seen]
            self.context.events.record(
                "perception",
                node=self.name,
                object=values.object if values is not None else "None",  # a refused `$key`: none was read
                found=False,
                position_m=None,
                confidence=0.0,
                pipeline=chosen,
                candidates=candidates,
                reason=action.reason,
            )

    def refusal(self, value: Location) -> str | None:
        values = self.resolved()
        if value.confidence < values.min_confidence:
            return f"only {value.confidence:.2f} sure where {values.object} is"
        return None

    def outputs(self, value: Location) -> dict[str, list[float]]:
        return {self.params.output: [round(float(value.x_m), 4), round(float(value.y_m), 4)]}


_ARMS = frozenset({"arms"})
_HANDS = frozenset({"hands"})
NODE_SPECS: tuple[NodeSpec, ...] = (
    leaf_spec("say", SayLeaf, SayParams, requires=frozenset({"speaker"}), shorthand="text", cue="utterance"),
    leaf_spec("look_at", LookAtLeaf, LookAtParams, requires=frozenset({"head"}), shorthand="target", cue="gaze"),
    leaf_spec("follow", FollowLeaf, LookAtParams, requires=frozenset({"head"}), shorthand="target", cue="gaze"),
    leaf_spec(
        "show_expression",
        ShowExpressionLeaf,
        ShowExpressionParams,
        requires=frozenset({"face"}),
        shorthand="expression",
        cue="expression",
    ),
    leaf_spec("locate", LocateLeaf, LocateParams, requires=frozenset({"head", "cameras"}), shorthand="object"),
    leaf_spec("reach", ReachLeaf, ObjectParams, requires=_ARMS, cue="motion"),
    leaf_spec("can_reach", CanReachLeaf, ObjectParams, requires=_ARMS),
    leaf_spec("grasp", GraspLeaf, ObjectParams, requires=_ARMS | _HANDS, cue="motion"),
    leaf_spec("pick_up", PickUpLeaf, ObjectParams, requires=_ARMS | _HANDS, cue="motion"),
    leaf_spec("place", PlaceLeaf, PlaceParams, requires=_ARMS | _HANDS, cue="motion"),
    leaf_spec("release", ReleaseLeaf, ArmParams, requires=_ARMS | _HANDS, shorthand="arm"),
    leaf_spec("park", ParkLeaf, ArmParams, requires=_ARMS, shorthand="arm"),
    leaf_spec("lift", LiftLeaf, LiftParams, requires=_ARMS, shorthand="arm"),
    leaf_spec("retract", RetractLeaf, ArmParams, requires=_ARMS, shorthand="arm"),
    leaf_spec(
        "move_to_handover_pose",
        HandoverLeaf,
        HandoverParams,
        requires=_ARMS | frozenset({"human_sensor"}),
        shorthand="arm",
        cue="motion",
    ),
    leaf_spec("point_at", PointAtLeaf, PointAtParams, requires=_ARMS, shorthand="target", cue="motion"),
)
