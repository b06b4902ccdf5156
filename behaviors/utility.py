"""Timing and blackboard nodes: wait on the robot's clock, set and check blackboard values, succeed, fail, note."""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from typing import Annotated, Any

import numpy as np
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field, StrictFloat

from nicol.behaviors.context import format_value
from nicol.behaviors.leaf import ContextNode, ParamsNode
from nicol.behaviors.registry import (
    KEY_PATTERN,
    NodeParams,
    NodeRegistry,
    NodeSpec,
    NumberOrKey,
    Param,
    PointOrKey,
    PositiveNumberOrKey,
    Text,
)


class WaitParams(NodeParams):
    duration_s: Annotated[float | str, Param(Annotated[StrictFloat, Field(ge=0)], "a number >= 0 [s]")] = Field(
        description="how long to wait on the robot's clock [s] (a number or `$key`)"
    )


class SetParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key to write")
    value: Any = Field(description="the value (a `$key` copies another key)")


class AddParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key holding a number")
    amount: NumberOrKey = Field(1, description="added to the key's value (negative to count down)")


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


class NearParams(NodeParams):
    a: PointOrKey = Field(description="a point [x, y] or [x, y, z] [m], usually `$key`")
    b: PointOrKey = Field(description="the other point, the same size")
    within_m: PositiveNumberOrKey = Field(0.01, description="how close counts [m]")


class FailParams(NodeParams):
    reason: Text = Field("failed on purpose", description="why, for the log and the summary; `${key}` is filled in")


class NoteParams(NodeParams):
    message: Text = Field(description="a line for the study log; `${key}` in it is filled in")


class SucceedParams(NodeParams):
    pass


class Wait(ContextNode):
    def __init__(self, label: str, params: WaitParams) -> None:
        super().__init__(label)
        self.params = params
        self.until_s = 0.0

    def initialise(self) -> None:
        if self.resolve_parameters():
            self.until_s = self.context.now_s() + float(self.values["duration_s"])

    def update(self) -> Status:
        if self.refused is not None:
            self.feedback_message = self.refused
            return Status.FAILURE
        left = self.until_s - self.context.now_s()
        self.feedback_message = f"{max(left, 0.0):.2f} s left"
        return Status.SUCCESS if left <= 1e-9 else Status.RUNNING


class Instant(ParamsNode):
    """A node that finishes on its first tick with what `act` answers, given its resolved parameters."""

    def __init__(
        self, label: str, params: NodeParams, act: Callable[[ContextNode, dict[str, Any]], tuple[Status, str]]
    ) -> None:
        super().__init__(label, params)
        self._act = act

    def check(self, values: dict[str, Any]) -> tuple[Status, str]:
        return self._act(self, values)


def _set(label: str, params: SetParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode, values: dict[str, Any]) -> tuple[Status, str]:
        node.context.blackboard.set(params.key, values["value"])
        return Status.SUCCESS, f"{params.key} = {format_value(values['value'])}"

    return Instant(label, params, act)


def _add(label: str, params: AddParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode, values: dict[str, Any]) -> tuple[Status, str]:
        current = node.context.blackboard.get(params.key)
        amount = float(values["amount"])
        if isinstance(current, bool) or not isinstance(current, int | float):
            return Status.FAILURE, f"{node.name}: cannot add to {params.key}, which holds {format_value(current)!r}"
        value: float = current + amount
        if float(value).is_integer() and amount.is_integer():
            value = int(value)
        node.context.blackboard.set(params.key, value)
        return Status.SUCCESS, f"{params.key} = {format_value(value)}"

    return Instant(label, params, act)


def _check(label: str, params: CheckParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode, values: dict[str, Any]) -> tuple[Status, str]:
        left, right, op = values["value"], values["against"], values["op"]
        shown = f"{format_value(left)} {op} {format_value(right)}"
        try:
            holds = bool(COMPARE[op](left, right))
        except TypeError:
            return Status.FAILURE, f"cannot compare {shown}"
        return (Status.SUCCESS if holds else Status.FAILURE), f"{shown}: {format_value(holds)}"

    return Instant(label, params, act)


def _near(label: str, params: NearParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode, values: dict[str, Any]) -> tuple[Status, str]:
        a = np.asarray(values["a"], dtype=float)
        b = np.asarray(values["b"], dtype=float)
        if a.shape != b.shape:
            return Status.FAILURE, f"cannot measure between {format_value(a)} and {format_value(b)}: sizes differ"
        distance_m = float(np.linalg.norm(a - b))
        holds = distance_m <= float(values["within_m"])
        return (Status.SUCCESS if holds else Status.FAILURE), f"{distance_m * 1000:.1f} mm apart"

    return Instant(label, params, act)


def _succeed(label: str, params: SucceedParams, children: Sequence[Behaviour]) -> Behaviour:
    return Instant(label, params, lambda node, values: (Status.SUCCESS, "done"))


def _fail(label: str, params: FailParams, children: Sequence[Behaviour]) -> Behaviour:
    return Instant(label, params, lambda node, values: (Status.FAILURE, " ".join(values["reason"].split())))


def _note(label: str, params: NoteParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode, values: dict[str, Any]) -> tuple[Status, str]:
        node.context.events.record("note", node=node.name, message=values["message"])
        return Status.SUCCESS, values["message"]

    return Instant(label, params, act)


def _wait(label: str, params: WaitParams, children: Sequence[Behaviour]) -> Behaviour:
    return Wait(label, params)


def register(registry: NodeRegistry) -> None:
    specs = [
        NodeSpec("wait", "leaf", "Wait for a time on the robot's clock.", WaitParams, _wait,
                 shorthand="duration_s"),
        NodeSpec("set", "leaf", "Write a value to the blackboard.", SetParams, _set,
                 extra_writes=lambda params: [params.key]),
        NodeSpec("add", "leaf", "Add a number to a blackboard value (count rounds).", AddParams, _add,
                 extra_writes=lambda params: [params.key], extra_reads=lambda params: [params.key]),
        NodeSpec("check", "leaf", "Succeed when a comparison holds, fail otherwise (a condition).", CheckParams,
                 _check),
        NodeSpec("near", "leaf", "Succeed when two points are within a distance (a condition).", NearParams, _near),
        NodeSpec("succeed", "leaf", "Succeed at once.", SucceedParams, _succeed),
        NodeSpec("fail", "leaf", "Fail at once, with a reason.", FailParams, _fail, shorthand="reason"),
        NodeSpec("note", "leaf", "Write a line to the study log.", NoteParams, _note, shorthand="message"),
    ]  # fmt: skip
    for spec in specs:
        registry.register(spec)
