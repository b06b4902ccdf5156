"""Timing and blackboard nodes: wait on the robot's clock, set and check blackboard values, succeed, fail, note."""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field, model_validator

from nicol.behaviors.context import resolve
from nicol.behaviors.leaf import ContextNode
from nicol.behaviors.registry import KEY_PATTERN, NodeParams, NodeRegistry, NodeSpec


class WaitParams(NodeParams):
    duration_s: float | str = Field(description="how long to wait on the robot's clock [s] (a number or `$key`)")


class SetParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key to write")
    value: Any = Field(description="the value (a `$key` copies another key)")


class AddParams(NodeParams):
    key: str = Field(pattern=KEY_PATTERN, description="blackboard key holding a number")
    amount: float = Field(1, description="added to the key's value (negative to count down)")


Comparison = Literal["==", "!=", "<", "<=", ">", ">="]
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
    op: Comparison = Field("==", description="comparison")
    against: Any = Field(True, description="the other side of the comparison (a value or `$key`)")


class NearParams(NodeParams):
    a: Any = Field(description="a point [x, y] or [x, y, z] [m], usually `$key`")
    b: Any = Field(description="the other point, the same size")
    within_m: float = Field(0.01, gt=0, description="how close counts [m]")


class FailParams(NodeParams):
    reason: str = Field("failed on purpose", description="why, for the log and the summary")


class NoteParams(NodeParams):
    message: str = Field(description="a line for the study log")


class SucceedParams(NodeParams):
    pass


class Wait(ContextNode):
    def __init__(self, label: str, duration_s: float | str) -> None:
        super().__init__(label)
        self.duration_s = duration_s
        self.until_s = 0.0

    def initialise(self) -> None:
        duration = resolve(self.duration_s, self.context.blackboard)
        self.until_s = self.context.now_s() + float(duration)

    def update(self) -> Status:
        left = self.until_s - self.context.now_s()
        self.feedback_message = f"{max(left, 0.0):.2f} s left"
        return Status.SUCCESS if left <= 1e-9 else Status.RUNNING


class Instant(ContextNode):
    """A node that finishes on its first tick with what `act` answers."""

    def __init__(self, label: str, act: Callable[[ContextNode], tuple[Status, str]]) -> None:
        super().__init__(label)
        self._act = act

    def update(self) -> Status:
        status, message = self._act(self)
        self.feedback_message = message
        return status


def _set(label: str, params: SetParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode) -> tuple[Status, str]:
        value = resolve(params.value, node.context.blackboard)
        node.context.blackboard.set(params.key, value)
        return Status.SUCCESS, f"{params.key} = {value!r}"

    return Instant(label, act)


def _add(label: str, params: AddParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode) -> tuple[Status, str]:
        value = node.context.blackboard.get(params.key) + params.amount
        if float(value).is_integer() and float(params.amount).is_integer():
            value = int(value)
        node.context.blackboard.set(params.key, value)
        return Status.SUCCESS, f"{params.key} = {value!r}"

    return Instant(label, act)


def _check(label: str, params: CheckParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode) -> tuple[Status, str]:
        left = resolve(params.value, node.context.blackboard)
        right = resolve(params.against, node.context.blackboard)
        try:
            holds = COMPARE[params.op](left, right)
        except TypeError:
            return Status.FAILURE, f"cannot compare {left!r} {params.op} {right!r}"
        return (Status.SUCCESS if holds else Status.FAILURE), f"{left!r} {params.op} {right!r}: {holds}"

    return Instant(label, act)


def _near(label: str, params: NearParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode) -> tuple[Status, str]:
        try:
            a = np.asarray(resolve(params.a, node.context.blackboard), dtype=float)
            b = np.asarray(resolve(params.b, node.context.blackboard), dtype=float)
            distance_m = float(np.linalg.norm(a - b))
        except (TypeError, ValueError):
            return Status.FAILURE, f"cannot measure between {params.a!r} and {params.b!r}"
        holds = distance_m <= params.within_m
        return (Status.SUCCESS if holds else Status.FAILURE), f"{distance_m * 1000:.1f} mm apart"

    return Instant(label, act)


def _succeed(label: str, params: SucceedParams, children: Sequence[Behaviour]) -> Behaviour:
    return Instant(label, lambda node: (Status.SUCCESS, "done"))


def _fail(label: str, params: FailParams, children: Sequence[Behaviour]) -> Behaviour:
    return Instant(label, lambda node: (Status.FAILURE, params.reason))


def _note(label: str, params: NoteParams, children: Sequence[Behaviour]) -> Behaviour:
    def act(node: ContextNode) -> tuple[Status, str]:
        node.context.events.record("note", node=node.name, message=params.message)
        return Status.SUCCESS, params.message

    return Instant(label, act)


def _wait(label: str, params: WaitParams, children: Sequence[Behaviour]) -> Behaviour:
    return Wait(label, params.duration_s)


class _CheckWait(WaitParams):
    @model_validator(mode="after")
    def _not_negative(self) -> _CheckWait:
        if isinstance(self.duration_s, int | float) and self.duration_s < 0:
            raise ValueError("duration_s must not be negative")
        return self


def register(registry: NodeRegistry) -> None:
    specs = [
        NodeSpec("wait", "leaf", "Wait for a time on the robot's clock.", _CheckWait, _wait,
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
