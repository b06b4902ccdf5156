"""Nodes about the person and the held object: has the person taken it, is the hand still holding, is anyone there.

They read only the hardware interfaces (Hand.holding / Hand.pulled, HumanSensor), so the same scenario waits for
a sim person's pull or for the real hand's current change.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from nicol.behaviors.leaf import ParamsNode, ParamsT, ValuesT
from nicol.behaviors.specs import (
    ArmOrKey,
    NodeParams,
    NodeSpec,
    NoValues,
    ObjectNameOrKey,
    ParamValues,
    PositiveNumberOrKey,
    WorldPointOrKey,
    leaf_spec,
    world_object_field,
)
from nicol.hardware.interfaces import holds
from nicol.hardware.model.parts import Side


class WaitForTakeParams(NodeParams):
    arm: ArmOrKey = Field("right", description="the hand holding the object")


class WaitForTakeValues(ParamValues):
    arm: Side


class HoldingParams(NodeParams):
    arm: ArmOrKey = Field("right", description="which hand")
    object: ObjectNameOrKey | None = world_object_field(None, "the object it must hold (any object when left out)")


class HoldingValues(ParamValues):
    arm: Side
    object: str | None


class PersonHandNearParams(NodeParams):
    point_m: WorldPointOrKey = Field(
        "$handover_point", description="where the hand should be [m, world] (a point or `$key`)"
    )
    radius_m: PositiveNumberOrKey = Field(0.15, description="how near counts [m]")


class PersonHandNearValues(ParamValues):
    point_m: tuple[float, float, float]
    radius_m: float


class PersonSeenParams(NodeParams):
    pass


class HumanNode(ParamsNode[ParamsT, ValuesT]):
    """A condition or wait on the person: its parameters are read when it starts; `check` answers each tick."""


class WaitForTake(HumanNode[WaitForTakeParams, WaitForTakeValues]):
    """Wait until the person pulls the held object (contact and pull).

    Running while the hand holds the object and nobody pulls; fails at once when nothing is held any more.
    """

    def check(self, values: WaitForTakeValues) -> tuple[Status, str]:
        arm = values.arm
        hand = self.context.robot.hands[arm]
        if hand.pulled:
            return Status.SUCCESS, "the person has taken hold"
        if hand.holding() is None:
            return Status.FAILURE, f"the {arm} hand holds nothing"
        return Status.RUNNING, "waiting for the person to take it"


class Holding(HumanNode[HoldingParams, HoldingValues]):
    """Succeed while the hand holds the object (a condition); with no object named, any object counts."""

    def check(self, values: HoldingValues) -> tuple[Status, str]:
        held = self.context.robot.hands[values.arm].holding()
        message = f"holding {held}" if held else "holding nothing"
        return (Status.SUCCESS if holds(held, values.object) else Status.FAILURE), message


class PersonHandNear(HumanNode[PersonHandNearParams, PersonHandNearValues]):
    """Succeed when one of the person's hands is near a point; the feedback says how far the nearest one is."""

    def check(self, values: PersonHandNearValues) -> tuple[Status, str]:
        point = np.asarray(values.point_m)
        state = self.context.robot.human_sensor.sense()
        distances = [float(np.linalg.norm(hand - point)) for hand in state.hand_positions_m.values()]
        if not distances:
            return Status.FAILURE, "no hand in view"
        nearest = min(distances)
        return (Status.SUCCESS if nearest <= values.radius_m else Status.FAILURE), (
            f"nearest hand {nearest:.2f} m away"
        )


class PersonSeen(HumanNode[PersonSeenParams, NoValues]):
    """Succeed when the person's face is in view (a condition)."""

    def check(self, values: NoValues) -> tuple[Status, str]:
        seen = self.context.robot.human_sensor.sense().face_position_m is not None
        return (Status.SUCCESS if seen else Status.FAILURE), ("a face is in view" if seen else "nobody in view")


_HANDS = frozenset({"hands"})
_SENSING = frozenset({"human_sensor"})
NODE_SPECS: tuple[NodeSpec, ...] = (
    leaf_spec("wait_for_take", WaitForTake, WaitForTakeParams, requires=_HANDS, shorthand="arm"),
    leaf_spec("holding", Holding, HoldingParams, requires=_HANDS, shorthand="arm"),
    leaf_spec("person_hand_near", PersonHandNear, PersonHandNearParams, requires=_SENSING),
    leaf_spec("person_seen", PersonSeen, PersonSeenParams, requires=_SENSING),
)
