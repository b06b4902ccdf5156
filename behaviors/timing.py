"""Timing nodes: wait on the robot's clock, so a scenario's pauses last the same ticks on every run.

A wait is logged (`wait` records: started with its duration, ended with its outcome), so a timeline shows the
robot waiting rather than a gap; a `timeout` logs itself the same way (`composites.ClockTimeout`).
"""

from __future__ import annotations

from typing import Annotated

from py_trees.common import Status
from pydantic import Field, StrictFloat

from nicol.behaviors.leaf import ContextNode
from nicol.behaviors.specs import NodeParams, NodeSpec, Param, ParamValues, leaf_spec


class WaitParams(NodeParams):
    duration_s: Annotated[float | str, Param(Annotated[StrictFloat, Field(ge=0)], "a number >= 0 [s]")] = Field(
        description="how long to wait on the robot's clock [s] (a number or `$key`)"
    )


class WaitValues(ParamValues):
    duration_s: float


class Wait(ContextNode[WaitParams, WaitValues]):
    """Wait for a time on the robot's clock.

    The robot's clock is the physics clock in the simulator, so a wait never depends on how fast the CPU is.
    """

    def __init__(self, label: str, params: WaitParams) -> None:
        super().__init__(label)
        self.params = params
        self.until_s = 0.0
        self.waiting = False

    def initialise(self) -> None:
        values = self.resolve_parameters()
        if values is not None:
            self.until_s = self.context.now_s() + values.duration_s
            self.waiting = True
            self.context.events.record(
                "wait", node=self.name, state="started", duration_s=values.duration_s, waits_for="time"
            )

    def update(self) -> Status:
        if self.refused is not None:
            self.feedback_message = self.refused
            return Status.FAILURE
        left = self.until_s - self.context.now_s()
        self.feedback_message = f"{max(left, 0.0):.2f} s left"
        return Status.SUCCESS if left <= 1e-9 else Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.waiting:  # (a finished wait reset by its parent is no news)
            self.waiting = False
            outcome = "elapsed" if new_status is Status.SUCCESS else "interrupted"
            self.context.events.record("wait", node=self.name, state="ended", outcome=outcome)


NODE_SPECS: tuple[NodeSpec, ...] = (leaf_spec("wait", Wait, WaitParams, shorthand="duration_s"),)
