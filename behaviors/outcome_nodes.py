"""Nodes that answer on their first tick without touching the robot: succeed, fail with a reason, note a line."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from nicol.behaviors.leaf import ParamsNode
from nicol.behaviors.specs import NodeParams, NodeSpec, NoValues, ParamValues, Text, leaf_spec


class SucceedParams(NodeParams):
    pass


class FailParams(NodeParams):
    reason: Text = Field("failed on purpose", description="why, for the log and the summary; `${key}` is filled in")


class FailValues(ParamValues):
    reason: str


class NoteParams(NodeParams):
    message: Text = Field(description="a line for the study log; `${key}` in it is filled in")


class NoteValues(ParamValues):
    message: str


class Succeed(ParamsNode[SucceedParams, NoValues]):
    """Succeed at once (an empty branch of a selector or an `if`)."""

    def check(self, values: NoValues) -> tuple[Status, str]:
        return Status.SUCCESS, "done"


class Fail(ParamsNode[FailParams, FailValues]):
    """Fail at once, with a reason (`${key}` in it is filled in), for the log and the summary."""

    def check(self, values: FailValues) -> tuple[Status, str]:
        return Status.FAILURE, " ".join(values.reason.split())


class Note(ParamsNode[NoteParams, NoteValues]):
    """Write a line to the study log (`${key}` in it is filled in), so an analysis can find the moment."""

    def check(self, values: NoteValues) -> tuple[Status, str]:
        self.context.events.record("note", node=self.name, message=values.message)
        return Status.SUCCESS, values.message


NODE_SPECS: tuple[NodeSpec, ...] = (
    leaf_spec("succeed", Succeed, SucceedParams),
    leaf_spec("fail", Fail, FailParams, shorthand="reason"),
    leaf_spec("note", Note, NoteParams, shorthand="message"),
)
