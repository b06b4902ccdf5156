"""Blackboard nodes: write a value, count, and the conditions that compare values or measure between points."""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Annotated, Any

import numpy as np
from py_trees.common import Status
from pydantic import Field

from nicol.behaviors.context import format_value
from nicol.behaviors.leaf import ParamsNode
from nicol.behaviors.specs import (
    KEY_PATTERN,
    NodeParams,
    NodeSpec,
    NumberOrKey,
    Param,
    ParamValues,
    PointOrKey,
    PositiveNumberOrKey,
    blackboard_reads,
    leaf_spec,
)


class SetParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key to write")
    value: Any = Field(description="the value (a `$key` copies another key)")


class SetValues(ParamValues):
    key: str
    value: Any  # whatever the file or the key holds


class AddParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key holding a number")
    amount: NumberOrKey = Field(1, description="added to the key's value (negative to count down)")


class AddValues(ParamValues):
    key: str
    amount: float


COMPARE: dict[str, Callable[[Any, Any], bool]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


class CheckParams(NodeParams):
    value: Any = Field(description="what to test, usually `$key`")
    op: Annotated[str, Param(str, "a comparison", names=tuple(COMPARE), kind="comparison")] = Field(
        "==", description="comparison: " + ", ".join(COMPARE)
    )
    against: Any = Field(True, description="the other side of the comparison (a value or `$key`)")


class CheckValues(ParamValues):
    value: Any  # compared as they are: a comparison that does not apply fails with the two values shown
    op: str
    against: Any


class NearParams(NodeParams):
    a: PointOrKey = Field(description="a point [x, y] or [x, y, z] [m], usually `$key`")
    b: PointOrKey = Field(description="the other point, the same size")
    within_m: PositiveNumberOrKey = Field(0.01, description="how close counts [m]")


class NearValues(ParamValues):
    a: tuple[float, ...]
    b: tuple[float, ...]
    within_m: float


class SetValue(ParamsNode[SetParams, SetValues]):
    """Write a value to the blackboard (a `$key` value copies another key)."""

    def check(self, values: SetValues) -> tuple[Status, str]:
        self.context.blackboard.set(values.key, values.value)
        return Status.SUCCESS, f"{values.key} = {format_value(values.value)}"


class AddToValue(ParamsNode[AddParams, AddValues]):
    """Add a number to a blackboard value (count rounds); fails when the key holds no number."""

    def check(self, values: AddValues) -> tuple[Status, str]:
        key = values.key
        current = self.context.blackboard.get(key)
        amount = values.amount
        if isinstance(current, bool) or not isinstance(current, int | float):
            return Status.FAILURE, f"{self.name}: cannot add to {key}, which holds {format_value(current)!r}"
        value: float = current + amount
        if float(value).is_integer() and amount.is_integer():
            value = int(value)
        self.context.blackboard.set(key, value)
        return Status.SUCCESS, f"{key} = {format_value(value)}"


class CheckValue(ParamsNode[CheckParams, CheckValues]):
    """Succeed when a comparison holds, fail otherwise (a condition).

    Values that cannot be compared (a number with a text) fail with the two values shown, rather than crash.
    """

    def check(self, values: CheckValues) -> tuple[Status, str]:
        left, right, op = values.value, values.against, values.op
        shown = f"{format_value(left)} {op} {format_value(right)}"
        try:
            holds = bool(COMPARE[op](left, right))
        except TypeError:
            return Status.FAILURE, f"cannot compare {shown}"
        return (Status.SUCCESS if holds else Status.FAILURE), f"{shown}: {format_value(holds)}"


class Near(ParamsNode[NearParams, NearValues]):
    """Succeed when two points are within a distance (a condition); the feedback says how far apart they are."""

    def check(self, values: NearValues) -> tuple[Status, str]:
        a = np.asarray(values.a)
        b = np.asarray(values.b)
        if a.shape != b.shape:
            return Status.FAILURE, f"cannot measure between {format_value(a)} and {format_value(b)}: sizes differ"
        distance_m = float(np.linalg.norm(a - b))
        holds = distance_m <= values.within_m
        return (Status.SUCCESS if holds else Status.FAILURE), f"{distance_m * 1000:.1f} mm apart"


def _literal(params: SetParams) -> dict[str, tuple[str, Any]]:
    """What a `set` writes, when the file holds it (not a copy of another key): checked against later reads."""
    return {} if any(blackboard_reads(params.value)) else {params.key: ("value", params.value)}


NODE_SPECS: tuple[NodeSpec, ...] = (
    leaf_spec("set", SetValue, SetParams, extra_writes=lambda params: [params.key], known_writes=_literal),
    leaf_spec(
        "add", AddToValue, AddParams, extra_writes=lambda params: [params.key], extra_reads=lambda params: [params.key]
    ),
    leaf_spec("check", CheckValue, CheckParams),
    leaf_spec("near", Near, NearParams),
)
