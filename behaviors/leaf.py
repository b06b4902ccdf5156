"""The leaf every skill node is: start a skill action in `initialise`, poll it in `update`, cancel in `terminate`.

As in py_trees' action demo: `__init__` keeps only the validated parameters (a tree renders with no robot),
`setup()` receives the scenario context, and `update()` never blocks. Each start and end goes to the run's record
with the node's parameters, so a study log shows what the robot did and why it stopped.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from typing import Any, Generic, TypeVar

import py_trees
from py_trees.common import Status

from nicol.behaviors.context import (
    EventRecord,
    ParameterValueError,
    ScenarioContext,
    ScenarioRuntimeError,
    resolve_params,
)
from nicol.behaviors.specs import NodeParams
from nicol.config.errors import NicolError, joined_lines
from nicol.hardware.arrays import jsonable
from nicol.skills.action import FinishedAction, SkillAction, SkillStatus

ParamsT = TypeVar("ParamsT", bound=NodeParams)

SKILL_TO_TREE_STATUS = {
    SkillStatus.RUNNING: Status.RUNNING,
    SkillStatus.SUCCEEDED: Status.SUCCESS,
    SkillStatus.FAILED: Status.FAILURE,
    SkillStatus.CANCELLED: Status.FAILURE,
}


# --- forcing: the operator's succeed, fail and skip ---------------------------------------------------------------
class Forcible(py_trees.behaviour.Behaviour):
    """A node the operator may force (every leaf is one, through `ContextNode`): its next tick answers the forced
    status in place of its own `update`, which answers again from the tick after; nothing of the node is replaced."""

    _forced: tuple[Status, str] | None = None

    def force(self, status: Status, message: str) -> None:
        """Answer `status` (SUCCESS or FAILURE) at the next tick, with `message` as the feedback."""
        self._forced = (status, message)

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """py_trees' tick, but for the one tick after `force`: the forced status takes the place of `update`."""
        forced = self._forced
        if forced is None:
            yield from super().tick()
            return
        self._forced = None
        if self.status != Status.RUNNING:
            self.initialise()
        status, self.feedback_message = forced
        self.stop(status)
        yield self


# --- the leaves' bases ----------------------------------------------------------------------------------------------
class ContextNode(Forcible):
    """A node that needs the scenario context; `setup(context=...)` hands it over.

    A node built with its parameters reads them with `resolve_parameters()` when it starts: `values` then holds
    them with every `$key` and `${key}` filled in, or `refused` says in one line why a blackboard value does not do.
    """

    _context: ScenarioContext | None = None
    params: NodeParams | None = None
    values: dict[str, Any]
    refused: str | None = None

    def resolve_parameters(self) -> bool:
        """Fill in the parameters from the blackboard; False (the reason in `refused` and the feedback) if one fails."""
        self.refused = None
        self.values = {}
        if self.params is None:
            return True
        context = self.context
        try:
            self.values = resolve_params(self.params, context.blackboard, self.name, context.world_objects)
        except ScenarioRuntimeError as error:  # a value it cannot take, or a key a skipped branch never wrote
            self.refused = str(error) if isinstance(error, ParameterValueError) else f"{self.name}: {error}"
            self.feedback_message = self.refused
            return False
        return True

    def setup(self, **kwargs: Any) -> None:
        context = kwargs.get("context")
        if not isinstance(context, ScenarioContext):
            raise TypeError(f"{self.name}: setup() needs context=ScenarioContext")
        self._context = context

    @property
    def context(self) -> ScenarioContext:
        if self._context is None:
            raise RuntimeError(f"{self.name}: the tree was ticked before setup(context=...)")
        return self._context


class ParamsNode(ContextNode):
    """A node that reads its parameters when it starts and answers each tick from them (`check`); a parameter it
    cannot read (a `$key` holding the wrong value) fails it with that one-line reason instead."""

    def __init__(self, label: str, params: NodeParams) -> None:
        super().__init__(label)
        self.params = params

    def initialise(self) -> None:
        self.resolve_parameters()

    def update(self) -> Status:
        if self.refused is not None:
            self.feedback_message = self.refused
            return Status.FAILURE
        status, self.feedback_message = self.check(self.values)
        return status

    def check(self, values: dict[str, Any]) -> tuple[Status, str]:
        """The status and its reason, from the resolved parameters."""
        raise NotImplementedError


class ActionLeaf(ContextNode, Generic[ParamsT], abc.ABC):
    """Runs one skill call per activation. Subclasses say how to start it and what its result writes."""

    node_type = "leaf"
    params: ParamsT

    def __init__(self, label: str, params: ParamsT) -> None:
        super().__init__(label)
        self.params = params
        self.action: SkillAction[Any] | None = None
        self._cue: CueTiming | None = None  # the cue this activation emitted, until its end is recorded

    @abc.abstractmethod
    def start(self, params: dict[str, Any]) -> SkillAction[Any]:
        """Begin the skill with the parameters resolved against the blackboard."""

    def outputs(self, value: Any) -> dict[str, Any]:
        """Blackboard keys to write from the action's value on success."""
        return {}

    def refusal(self, value: Any) -> str | None:
        """Why a successful action's value is not good enough (nothing is written then), or None to accept it."""
        return None

    def cue(self, params: dict[str, Any]) -> dict[str, Any] | None:
        """A social or motion cue the start emits (for the study log), if the node makes one."""
        return None

    def initialise(self) -> None:
        context = self.context
        if not self.resolve_parameters():
            raw = {key: value for key, value in self.params.model_dump().items() if key != "name"}
            context.events.record("leaf_start", node=self.name, node_type=self.node_type, params=jsonable(raw))
            self.action = FinishedAction(self.name, failure=self.refused or "")
            return
        resolved = self.values
        context.events.record("leaf_start", node=self.name, node_type=self.node_type, params=jsonable(resolved))
        try:
            self.action = self.start(resolved)
        except NicolError as error:  # a refused command (out of reach, bad target) is a failure, not a crash
            self.action = FinishedAction(self.name, failure=joined_lines(str(error)))
        cue = self.cue(resolved)
        self._cue = None
        if cue is not None and self.action.status is not SkillStatus.FAILED:
            self._cue = CueTiming.record(context.events, self.name, jsonable(cue), self.action, source="tree")

    def update(self) -> Status:
        assert self.action is not None
        status = self.action.poll()
        self._record_cue_timing()
        if status is SkillStatus.SUCCEEDED:
            refused = self.refusal(self.action.value)
            if refused is not None:
                self.feedback_message = refused
                return Status.FAILURE
            for key, value in self.outputs(self.action.value).items():
                self.context.blackboard.set(key, value)
        self.feedback_message = joined_lines(self.action.reason) if self.action.reason else status.value
        return SKILL_TO_TREE_STATUS[status]

    def terminate(self, new_status: Status) -> None:
        action = self.action
        if action is None:
            return
        if new_status is Status.INVALID and not action.done:
            action.cancel("interrupted by the tree")
        self._record_cue_timing(ending=True)
        self.context.events.record(
            "leaf_end", node=self.name, node_type=self.node_type, status=action.status.value, reason=action.reason
        )
        self.action = None

    def _record_cue_timing(self, *, ending: bool = False) -> None:
        if self._cue is not None and self._cue.update(ending=ending):
            self._cue = None

    def force(self, status: Status, message: str) -> None:
        """Cancel what the leaf drives (so nothing it would write is written), then answer `status` at the next tick."""
        if self.action is not None and not self.action.done:
            self.action.cancel(message)
        super().force(status, message)


class CueTiming:
    """One cue's record and its timing: `cue_started` when the robot reports it began the cue, `cue_ended` when it
    reports the cue reached (the audio's end, the head on target, the last face frame shown, the motion's end) or
    the action ended; each written at the tick it is seen, so a cue's times are the robot clock's, to one tick.

    Leaves and the operator's cues (`ScenarioRun.operator`) both time their cues through it.
    """

    def __init__(self, events: EventRecord, node: str, cue_id: int, action: SkillAction[Any]) -> None:
        self.events, self.node, self.cue_id, self.action = events, node, cue_id, action
        self.started = False

    @classmethod
    def record(
        cls, events: EventRecord, node: str, cue: dict[str, Any], action: SkillAction[Any], *, source: str
    ) -> CueTiming:
        """Write the `cue` record (its id: the record's number in the run's record, unique) and time it."""
        cue_id = len(events.events) + 1
        events.record("cue", node=node, cue_id=cue_id, **cue, source=source)
        timing = cls(events, node, cue_id, action)
        timing.update()
        return timing

    def update(self, *, ending: bool = False) -> bool:
        """Record what the robot reports now; True once the cue's end is recorded."""
        action = self.action
        if not self.started and action.started:
            self.started = True
            self.events.record("cue_started", node=self.node, cue_id=self.cue_id)
        if action.arrived or action.done or ending:
            outcome = "reached" if action.arrived else action.status.value
            self.events.record(
                "cue_ended", node=self.node, cue_id=self.cue_id, outcome=outcome, reason=joined_lines(action.reason)
            )
            return True
        return False
