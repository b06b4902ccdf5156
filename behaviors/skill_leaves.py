"""Leaves that call NICOL's skills: gaze, face, speech, vision, reach and grasp.

Each leaf's parameters are what a researcher writes; `start` turns them (resolved against the blackboard) into
one skill call and `outputs` writes what the skill produced. Gaze targets are names (`person_face`,
`person_hand`, `person_left_hand`) or points: `[x, y, z]` in the world, or `[x, y]` on the table, looked at
where an object of the paper's size has its middle.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from py_trees.behaviour import Behaviour
from pydantic import Field

from nicol.behaviors.leaf import ActionLeaf
from nicol.behaviors.registry import NodeParams, NodeRegistry, NodeSpec
from nicol.face.presets import PRESET_NAMES
from nicol.hardware.errors import NicolError
from nicol.hardware.sim.config import TABLE_TOP_Z_M
from nicol.skills.action import SkillAction
from nicol.skills.gaze import GazeTarget
from nicol.skills.toolbox import Skills

GRASP_OBJECT_MID_HEIGHT_M = 0.07
PERSON_TARGETS = ("person_face", "person_hand", "person_left_hand")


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
        if value == "person_face":
            return skills.social.person_face()
        if value == "person_hand":
            return skills.social.person_hand("right")
        if value == "person_left_hand":
            return skills.social.person_hand("left")
        raise TargetError(f"target: unknown {value!r}; use {', '.join(PERSON_TARGETS)}, a point or `$key`")
    return point_from(value, "target")


def _target_text(value: Any) -> str:
    return value if isinstance(value, str) else str(np.round(np.asarray(value, dtype=float), 3).tolist())


GazeTargetParam = str | tuple[float, float, float] | tuple[float, float]


class SayParams(NodeParams):
    text: str = Field(min_length=1, description="what NICOL says (a `$key` says a blackboard value)")


class LookAtParams(NodeParams):
    target: GazeTargetParam = Field(description="person_face, person_hand, person_left_hand, [x, y, z] or table [x, y] [m]")


class ShowExpressionParams(NodeParams):
    expression: str = Field(description=f"one of {', '.join(PRESET_NAMES)}")
    morph_steps: int = Field(4, ge=1, le=100, description="ticks the morph from the current face takes")


class SayLeaf(ActionLeaf[SayParams]):
    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.say(str(params["text"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "utterance", "text": str(params["text"])}


class LookAtLeaf(ActionLeaf[LookAtParams]):
    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.look_at(gaze_target(self.context.skills, params["target"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "gaze", "target": _target_text(params["target"])}


class FollowLeaf(ActionLeaf[LookAtParams]):
    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.follow(gaze_target(self.context.skills, params["target"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "gaze", "target": _target_text(params["target"]), "follow": True}


class ShowExpressionLeaf(ActionLeaf[ShowExpressionParams]):
    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        return self.context.skills.social.show_expression(str(params["expression"]), int(params["morph_steps"]))

    def cue(self, params: dict[str, Any]) -> dict[str, Any]:
        return {"cue": "expression", "expression": str(params["expression"])}


def _leaf(leaf: type[ActionLeaf[Any]]) -> Any:
    def build(label: str, params: NodeParams, children: Sequence[Behaviour]) -> Behaviour:
        return leaf(label, params)

    return build


def register(registry: NodeRegistry) -> None:
    specs = [
        NodeSpec("say", "leaf", "Say something; succeeds when the speech has finished.", SayParams, _leaf(SayLeaf),
                 requires=frozenset({"speaker"}), shorthand="text", cue="utterance"),
        NodeSpec("look_at", "leaf", "Turn the head so the gaze meets a target (clamped at the head's limits).",
                 LookAtParams, _leaf(LookAtLeaf), requires=frozenset({"head"}), shorthand="target", cue="gaze"),
        NodeSpec("follow", "leaf", "Keep the gaze on a moving target until interrupted (use in a parallel).",
                 LookAtParams, _leaf(FollowLeaf), requires=frozenset({"head"}), shorthand="target", cue="gaze"),
        NodeSpec("show_expression", "leaf", "Morph the LED face into an expression.", ShowExpressionParams,
                 _leaf(ShowExpressionLeaf), requires=frozenset({"face"}), shorthand="expression", cue="expression"),
    ]  # fmt: skip
    for spec in specs:
        registry.register(spec)
