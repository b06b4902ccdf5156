"""Leaves that call NICOL's skills: gaze, face, speech, vision, reach and grasp.

Each leaf's parameters are what a researcher writes; `start` turns them (resolved against the blackboard) into
one skill call and `outputs` writes what the skill produced. Gaze targets are names (`person_face`,
`person_hand`, `person_left_hand`) or points: `[x, y, z]` in the world, or `[x, y]` on the table, looked at
where an object of the paper's size has its middle.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Annotated, Any

import numpy as np
from py_trees.common import Status
from pydantic import Field, StrictFloat, StrictInt

from nicol.behaviors.leaf import ActionLeaf
from nicol.behaviors.specs import (
    ARM_NAMES,
    POINT,
    ArmOrKey,
    FlagOrKey,
    NodeParams,
    NodeSpec,
    ObjectNameOrKey,
    Param,
    TablePointOrKey,
    Text,
    leaf_spec,
    output_key,
    world_object_field,
)
from nicol.config.errors import NicolError
from nicol.face.presets import PRESET_NAMES
from nicol.hardware.interfaces import holds
from nicol.hardware.model.parts import SIDES, Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.skills.action import FinishedAction, SkillAction, SkillStatus
from nicol.skills.gaze import GazeTarget
from nicol.skills.motion import GraspObject
from nicol.skills.social import ShowExpressionAction
from nicol.skills.toolbox import Skills
from nicol.skills.vision.pipelines import LOCATE_PIPELINES

GRASP_OBJECT_MID_HEIGHT_M = 0.07
PERSON_TARGETS: dict[str, Callable[[Skills], GazeTarget]] = {
    "person_face": lambda skills: skills.social.person_face(),
    "person_hand": lambda skills: skills.social.person_hand("right"),
    "person_left_hand": lambda skills: skills.social.person_hand("left"),
}


class TargetError(NicolError):
    """A gaze or reach target that is neither a known name nor a point."""


def point_from(value: Any, what: str) -> np.ndarray:
    """A world point from `[x, y, z]`, or from table `[x, y]` at an object's mid-height."""
    try:
        point = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TargetError(f"{what}: expected a point [x, y, z] or table [x, y], got {value!r}") from None
    if point.size == 2:
        point = np.array([point[0], point[1], TABLE_TOP_Z_M + GRASP_OBJECT_MID_HEIGHT_M])
    if point.size != 3 or not np.all(np.isfinite(point)):
        raise TargetError(f"{what}: expected a point [x, y, z] or table [x, y], got {value!r}")
    return point


def gaze_target(skills: Skills, value: Any) -> GazeTarget | np.ndarray:
    if isinstance(value, str):
        named = PERSON_TARGETS.get(value)
        if named is not None:
            return named(skills)
        raise TargetError(f"target: unknown {value!r}; use {', '.join(PERSON_TARGETS)}, a point or `$key`")
    return point_from(value, "target")


def _target_text(value: Any) -> str:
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


class LookAtParams(NodeParams):
    target: GazeTargetParam = Field(
        description="person_face, person_hand, person_left_hand, [x, y, z] or table [x, y] [m]"
    )


class ShowExpressionParams(NodeParams):
    expression: ExpressionOrKey = Field(description=f"one of {', '.join(PRESET_NAMES)}")
    morph_steps: Annotated[int | str, Param(Annotated[StrictInt, Field(ge=1, le=100)], "a whole number 1..100")] = (
        Field(4, description="ticks the morph from the current face takes")
    )


class SayLeaf(ActionLeaf[SayParams]):
    """Say something; succeeds when the speech has finished."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.say(params["text"])

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "utterance", "text": params["text"]}


class LookAtLeaf(ActionLeaf[LookAtParams]):
    """Turn the head so the gaze meets a target (clamped at the head's limits)."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.look_at(gaze_target(self.context.skills, params["target"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "gaze", "target": _target_text(params["target"])}


class FollowLeaf(ActionLeaf[LookAtParams]):
    """Keep the gaze on a moving target until interrupted (use in a parallel)."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.follow(gaze_target(self.context.skills, params["target"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "gaze", "target": _target_text(params["target"]), "follow": True}


class ShowExpressionLeaf(ActionLeaf[ShowExpressionParams]):
    """Morph the LED face into an expression.

    Where the scenario lists `face` in `optional_parts`, a face that cannot show it does not fail the node: the
    run goes on (a `note` in the log says so; the face's fault is an incident of its own).
    """

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.show_expression(params["expression"], int(params["morph_steps"]))

    def update(self) -> Status:
        status = super().update()
        action = self.action
        face_failed = isinstance(action, ShowExpressionAction) and action.status is SkillStatus.FAILED
        if status is Status.FAILURE and face_failed and "face" in self.optional_parts:
            self.feedback_message = f"went on without the face (optional): {self.feedback_message}"
            self.context.events.record("note", node=self.name, message=self.feedback_message)
            return Status.SUCCESS
        return status

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "expression", "expression": str(params["expression"])}


AUTO_ARM = "auto"
ArmOrAutoOrKey = Annotated[str, Param(str, "right, left or auto", names=(*ARM_NAMES, AUTO_ARM), kind="arm")]


def arm_output_field() -> Any:
    return output_key("arm", "where the arm used (right or left) is written when the node starts")


class ObjectParams(NodeParams):
    """An upright object on the table: its name, where it stands, and its size (default: the paper's object)."""

    arm: ArmOrAutoOrKey = Field(
        "right", description="which hand; auto: the one that can reach the object (the nearer when both can)"
    )
    arm_output: str = arm_output_field()
    object: ObjectNameOrKey = world_object_field("grasp_object", "the object's name (one of `world.objects`)")
    at: TablePointOrKey = Field(
        "$object_position", description="where it stands: table [x, y] [m] or `$key` (what locate wrote)"
    )
    height_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.5)], "a height 0..0.5 m")] = Field(
        0.14, description="the object's height [m]"
    )
    radius_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.2)], "a radius 0..0.2 m")] = Field(
        0.03, description="half its width [m]"
    )


class PlaceParams(ObjectParams):
    arm: ArmOrAutoOrKey = Field("right", description="which hand; auto: the one that holds the object")
    to: TablePointOrKey = Field(description="where to stand it: table [x, y] [m] or `$key`")


class ArmParams(NodeParams):
    arm: ArmOrKey = Field("right", description="which arm")


class LiftParams(ArmParams):
    height_m: Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0, le=0.4)], "a height 0..0.4 m")] = Field(
        0.10, description="how far up [m]"
    )


class HandoverParams(NodeParams):
    arm: ArmOrAutoOrKey = Field("right", description="which arm; auto: the hand that holds an object (else right)")
    arm_output: str = arm_output_field()
    toward_person: FlagOrKey = Field(True, description="offer toward the person's hand when it is seen")
    output: str = output_key("handover_point", "where the hand ends up [m, world]")


class PointAtParams(NodeParams):
    target: GazeTargetParam = Field(description="person_face, person_hand, [x, y, z] or table [x, y] [m]")
    arm: ArmOrKey | None = Field(None, description="which arm (default: the one on the target's side)")


EYE_NAMES: tuple[str, ...] = ("left", "right")
REGION_NAMES: tuple[str, ...] = ("table", "left", "right")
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


def _grasp_object(leaf: ActionLeaf[Any], params: dict[str, Any], where: str = "at") -> GraspObject:
    """The object as the motion skills plan for it, at the point `where` gives: its size and shape from the node's
    `height_m` / `radius_m` when given, else from its `world.objects` declaration (a box grasped square to its faces,
    turned by its declared yaw), else the paper's object."""
    xy = point_from(params[where], where)
    name = str(params["object"])
    base = (float(xy[0]), float(xy[1]), TABLE_TOP_Z_M)
    given = leaf.params.model_fields_set
    height_m, radius_m = float(params["height_m"]), float(params["radius_m"])
    declared = next((item for item in leaf.context.skills.objects if item.name == name), None)
    if declared is not None and declared.shape == "box" and declared.size_m is not None:
        width_m, depth_m, box_height_m = declared.size_m
        height_m = height_m if "height_m" in given else box_height_m
        if "radius_m" not in given:
            return GraspObject(
                name, base, height_m, min(width_m, depth_m) / 2.0, "box", (width_m, depth_m), declared.yaw_rad
            )
    elif declared is not None:
        height_m = height_m if "height_m" in given or declared.height_m is None else declared.height_m
        radius_m = radius_m if "radius_m" in given or declared.radius_m is None else declared.radius_m
    return GraspObject(name, base, height_m, radius_m)


def _side(params: dict[str, Any]) -> Side:
    return "left" if params["arm"] == "left" else "right"


def _holding_side(leaf: ActionLeaf[Any], wanted: str | None = None) -> Side | None:
    """The hand that holds `wanted` (or anything, when None); None when neither does."""
    for side in SIDES:
        held = leaf.context.robot.hands[side].holding()
        if held is not None and (wanted is None or holds(held, wanted)):
            return side
    return None


def _use_arm(leaf: ActionLeaf[Any], params: dict[str, Any], auto: Callable[[], Side]) -> Side:
    """The arm the node uses (`auto` chooses it now), written to the params and to the node's `arm_output` key."""
    side = auto() if params["arm"] == AUTO_ARM else _side(params)
    params["arm"] = side
    leaf.context.blackboard.set(params["arm_output"], side)
    return side


class _ObjectLeaf(ActionLeaf[ObjectParams]):
    """A leaf about an object on the table: `arm: auto` takes the arm that can reach it."""

    motion: str | None = None  # the motion its cue names (the study log's `motion: grasp`); None: it makes no cue

    def _arm(self, params: dict[str, Any], item: GraspObject) -> Side:
        return _use_arm(self, params, lambda: self.context.skills.motion.arm_for(item))

    def cue(self, params: dict[str, Any]) -> dict[str, Any] | None:
        if self.motion is None:
            return None
        return {"cue": "motion", "motion": self.motion, "arm": params["arm"], "object": params["object"]}


class GraspLeaf(_ObjectLeaf):
    """Open, reach the object, close until contact, check it is held."""

    motion = "grasp"

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        item = _grasp_object(self, params)
        return self.context.skills.grasping.grasp(self._arm(params, item), item)


class CanReachLeaf(_ObjectLeaf):
    """Succeed when the hand can reach the object (plans, does not move)."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        item = _grasp_object(self, params)
        return self.context.skills.motion.check_reach(self._arm(params, item), item)


class PickUpLeaf(GraspLeaf):
    """Grasp the object, then lift it off the table."""

    motion = "pick_up"  # its own word in the log and the annotation tiers, apart from a grasp that does not lift

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        item = _grasp_object(self, params)
        return self.context.skills.grasping.pick_up(self._arm(params, item), item)


class ReachLeaf(_ObjectLeaf):
    """Move the hand to grasp position at the object: a pre-grasp pose beside it (or above it), then straight in."""

    motion = "reach"

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        item = _grasp_object(self, params)
        return self.context.skills.motion.reach(self._arm(params, item), item)


class PlaceLeaf(ActionLeaf[PlaceParams]):
    """Stand the held object on the table at a point, let go, draw back.

    `arm: auto` takes the hand that holds the object (the one that can reach the spot when neither does)."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        to = point_from(params["to"], "to")
        base = (float(to[0]), float(to[1]), TABLE_TOP_Z_M)
        item = _grasp_object(self, params)
        there = dataclasses.replace(item, base_m=base)
        side = _use_arm(
            self,
            params,
            lambda: _holding_side(self, item.name) or self.context.skills.motion.arm_for(there),
        )
        return self.context.skills.grasping.place(side, item, base)

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "motion", "motion": "place", "arm": params["arm"], "object": params["object"]}


class ReleaseLeaf(ActionLeaf[ArmParams]):
    """Open the hand and draw it back."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.grasping.release(_side(params))


class RetractLeaf(ActionLeaf[ArmParams]):
    """Draw the hand straight back along the palm's normal."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.motion.retract(_side(params))


class ParkLeaf(ActionLeaf[ArmParams]):
    """Move the arm back to its park pose, out of the way and out of view."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.motion.park(_side(params))


class LiftLeaf(ActionLeaf[LiftParams]):
    """Raise the hand straight up."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.motion.lift(_side(params), float(params["height_m"]))


class HandoverLeaf(ActionLeaf[HandoverParams]):
    """Offer the held object in front of the person (toward the person's hand when it is seen)."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        side = _use_arm(self, params, lambda: _holding_side(self) or "right")
        person_hand = None
        if params["toward_person"]:
            person_hand = self.context.robot.human_sensor.sense().hand_positions_m.get("right")
        return self.context.skills.motion.move_to_handover_pose(side, person_hand)

    def outputs(self, value: Any) -> dict[str, Any]:
        side = _side(self.values)
        joints = self.context.robot.arms[side].read_positions()
        position, _ = self.context.skills.motion.chains[side].pose(joints)
        return {self.params.output: [round(float(item), 4) for item in position]}

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "motion", "motion": "handover", "arm": params["arm"]}


class PointAtLeaf(ActionLeaf[PointAtParams]):
    """Point the hand at a target."""

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        target = gaze_target(self.context.skills, params["target"])
        point = target if isinstance(target, np.ndarray) else target.locate()
        if point is None:
            return FinishedAction("point", failure=f"cannot see {params['target']}")
        return self.context.skills.motion.point_at(point, params["arm"])

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "motion", "motion": "point", "target": _target_text(params["target"])}


class LocateLeaf(ActionLeaf[LocateParams]):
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

    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        near = params.get("near")
        near_point = None if near is None else point_from(near, "near")
        near_xy = None if near_point is None else (float(near_point[0]), float(near_point[1]))
        return self.context.skills.locate(
            str(params["object"]), params["pipeline"], eye=params["eye"], near_xy_m=near_xy, region=params["region"]
        )

    def update(self) -> Status:
        status = super().update()
        action = self.action
        if action is not None and action.done and not self._logged:
            self._logged = True
            self._record(action)
        return status

    def _record(self, action: SkillAction[Any]) -> None:
        chosen = self.values.get("pipeline") or self.context.skills.config.vision_pipeline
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
                object=str(self.values.get("object")),
                found=False,
                position_m=None,
                confidence=0.0,
                pipeline=str(chosen),
                candidates=candidates,
                reason=action.reason,
            )

    def refusal(self, value: Any) -> str | None:
        if value.confidence < float(self.values["min_confidence"]):
            return f"only {value.confidence:.2f} sure where {self.values['object']} is"
        return None

    def outputs(self, value: Any) -> dict[str, Any]:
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
