"""Nodes about the person and the held object: has the person taken it, is the hand still holding, is anyone there.

They read only the hardware interfaces (Hand.holding / Hand.pulled, HumanSensor), so the same scenario waits for
a sim person's pull or for the real hand's current change.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field

from nicol.behaviors.context import resolve
from nicol.behaviors.leaf import ContextNode
from nicol.behaviors.registry import NodeParams, NodeRegistry, NodeSpec
from nicol.hardware.interfaces import holds

ArmName = Literal["right", "left"]


class WaitForTakeParams(NodeParams):
    arm: ArmName = Field("right", description="the hand holding the object")


class HoldingParams(NodeParams):
    arm: ArmName = Field("right", description="which hand")
    object: str | None = Field(None, description="the object it must hold (any object when left out)")


class PersonHandNearParams(NodeParams):
    point_m: tuple[float, float, float] | str = Field(
        "$handover_point", description="where the hand should be [m, world] (a point or `$key`)"
    )
    radius_m: float = Field(0.15, gt=0, description="how near counts [m]")


class PersonSeenParams(NodeParams):
    pass


class WaitForTake(ContextNode):
    """Running until the person pulls the held object; fails at once when nothing is held any more."""

    def __init__(self, label: str, arm: ArmName) -> None:
        super().__init__(label)
        self.arm = arm

    def update(self) -> Status:
        hand = self.context.robot.hands[self.arm]
        if hand.pulled:
            self.feedback_message = "the person has taken hold"
            return Status.SUCCESS
        if hand.holding() is None:
            self.feedback_message = f"the {self.arm} hand holds nothing"
            return Status.FAILURE
        self.feedback_message = "waiting for the person to take it"
        return Status.RUNNING


class Holding(ContextNode):
    def __init__(self, label: str, arm: ArmName, object_name: str | None) -> None:
        super().__init__(label)
        self.arm = arm
        self.object_name = object_name

    def update(self) -> Status:
        held = self.context.robot.hands[self.arm].holding()
        self.feedback_message = f"holding {held}" if held else "holding nothing"
        return Status.SUCCESS if holds(held, self.object_name) else Status.FAILURE


class PersonHandNear(ContextNode):
    def __init__(self, label: str, point_m: tuple[float, float, float] | str, radius_m: float) -> None:
        super().__init__(label)
        self.point_m = point_m
        self.radius_m = radius_m

    def update(self) -> Status:
        point = np.asarray(resolve(self.point_m, self.context.blackboard), dtype=float)
        state = self.context.robot.human_sensor.sense()
        distances = [float(np.linalg.norm(hand - point)) for hand in state.hand_positions_m.values()]
        if not distances:
            self.feedback_message = "no hand in view"
            return Status.FAILURE
        nearest = min(distances)
        self.feedback_message = f"nearest hand {nearest:.2f} m away"
        return Status.SUCCESS if nearest <= self.radius_m else Status.FAILURE


class PersonSeen(ContextNode):
    def update(self) -> Status:
        seen = self.context.robot.human_sensor.sense().face_position_m is not None
        self.feedback_message = "a face is in view" if seen else "nobody in view"
        return Status.SUCCESS if seen else Status.FAILURE


def _wait_for_take(label: str, params: WaitForTakeParams, children: Sequence[Behaviour]) -> Behaviour:
    return WaitForTake(label, params.arm)


def _holding(label: str, params: HoldingParams, children: Sequence[Behaviour]) -> Behaviour:
    return Holding(label, params.arm, params.object)


def _person_hand_near(label: str, params: PersonHandNearParams, children: Sequence[Behaviour]) -> Behaviour:
    return PersonHandNear(label, params.point_m, params.radius_m)


def _person_seen(label: str, params: PersonSeenParams, children: Sequence[Behaviour]) -> Behaviour:
    return PersonSeen(label)


def register(registry: NodeRegistry) -> None:
    hands = frozenset({"hands"})
    sensing = frozenset({"human_sensor"})
    specs = [
        NodeSpec("wait_for_take", "leaf", "Wait until the person pulls the held object (contact and pull).",
                 WaitForTakeParams, _wait_for_take, requires=hands, shorthand="arm"),
        NodeSpec("holding", "leaf", "Succeed while the hand holds the object (a condition).", HoldingParams,
                 _holding, requires=hands, shorthand="arm"),
        NodeSpec("person_hand_near", "leaf", "Succeed when one of the person's hands is near a point.",
                 PersonHandNearParams, _person_hand_near, requires=sensing),
        NodeSpec("person_seen", "leaf", "Succeed when the person's face is in view.", PersonSeenParams,
                 _person_seen, requires=sensing),
    ]  # fmt: skip
    for spec in specs:
        registry.register(spec)
