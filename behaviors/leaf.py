"""The leaf every skill node is: start a skill action in `initialise`, poll it in `update`, cancel in `terminate`.

As in py_trees' action demo: `__init__` keeps only the validated parameters (a tree renders with no robot),
`setup()` receives the scenario context, and `update()` never blocks. Each start and end goes to the run's record
with the node's parameters, so a study log shows what the robot did and why it stopped.
"""

from __future__ import annotations

import abc
import typing
from collections.abc import Iterator
from typing import Any, ClassVar, Generic, TypeVar, cast

import py_trees
from py_trees.common import Status

from nicol.behaviors.context import (
    EventRecord,
    ParameterValueError,
    ScenarioContext,
    ScenarioRuntimeError,
    resolve_params,
)
from nicol.behaviors.specs import NodeParams, ParamValues, values_model_problem
from nicol.config.errors import NicolError, joined_lines
from nicol.hardware.arrays import jsonable
from nicol.skills.action import FinishedAction, SkillAction, SkillStatus

ParamsT = TypeVar("ParamsT", bound=NodeParams)
ValuesT = TypeVar("ValuesT", bound=ParamValues)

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
class ContextNode(Forcible, Generic[ParamsT, ValuesT]):
    """A node that needs the scenario context; `setup(context=...)` hands it over.

    A node built with its parameters (`ContextNode[SomeParams, SomeValues]`: the parameter model as written and its
    values model) reads them with `resolve_parameters()` when it starts: `values` then holds them typed, with every
    `$key` and `${key}` filled in, or it is None and `refused` says in one line why a blackboard value does not do.
    """

    _context: ScenarioContext | None = None
    _values_model: ClassVar[type[ParamValues] | None] = None  # the class's values model, from its type arguments
    params: ParamsT
    values: ValuesT | None = None
    refused: str | None = None
    optional_parts: frozenset[str] = frozenset()  # the parts the scenario goes on without (`optional_parts:`)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for base in cls.__dict__.get("__orig_bases__", ()):
            arguments = [item for item in typing.get_args(base) if isinstance(item, type)]
            params = next((item for item in arguments if issubclass(item, NodeParams)), None)
            values = next((item for item in arguments if issubclass(item, ParamValues)), None)
            if params is not None and values is not None:
                problem = values_model_problem(params, values)
                if problem is not None:
                    raise TypeError(f"{cls.__name__}: {problem}")
                cls._values_model = values

    def resolve_parameters(self) -> ValuesT | None:
        """The parameters read from the blackboard, also kept in `values`; None (the reason in `refused` and the
        feedback) when one does not do."""
        self.refused = None
        self.values = None
        if self._values_model is None:
            raise TypeError(f"{type(self).__name__} names no values model: subclass ContextNode[Params, Values]")
        values_model = cast("type[ValuesT]", self._values_model)  # the type argument, found when the class was made
        context = self.context
        try:
            self.values = resolve_params(
                self.params, values_model, context.blackboard, self.name, context.world_objects
            )
        except ScenarioRuntimeError as error:  # a value it cannot take, or a key a skipped branch never wrote
            self.refused = str(error) if isinstance(error, ParameterValueError) else f"{self.name}: {error}"
            self.feedback_message = self.refused
        return self.values

    def resolved(self) -> ValuesT:
        """The values this activation read (once they were read and did)."""
        if self.values is None:
            raise RuntimeError(f"{self.name}: its parameters were used before they were read")
        return self.values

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


class ParamsNode(ContextNode[ParamsT, ValuesT]):
    """A node that reads its parameters when it starts and answers each tick from them (`check`); a parameter it
    cannot read (a `$key` holding the wrong value) fails it with that one-line reason instead."""

    def __init__(self, label: str, params: ParamsT) -> None:
        super().__init__(label)
        self.params = params

    def initialise(self) -> None:
        self.resolve_parameters()

    def update(self) -> Status:
        if self.values is None:
            self.feedback_message = self.refused or ""
            return Status.FAILURE
        status, self.feedback_message = self.check(self.values)
        return status

    def check(self, values: ValuesT) -> tuple[Status, str]:
        """The status and its reason, from the resolved parameters."""
        raise NotImplementedError


class ActionLeaf(ContextNode[ParamsT, ValuesT], abc.ABC):
    """Runs one skill call per activation. Subclasses say how to start it and what its result writes."""

    node_type = "leaf"

    def __init__(self, label: str, params: ParamsT) -> None:
        super().__init__(label)
        self.params = params
        self.action: SkillAction[Any] | None = None
        self._cue: CueTiming | None = None  # the cue this activation emitted, until its end is recorded

    @abc.abstractmethod
    def start(self, values: ValuesT) -> SkillAction[Any]:
        """Begin the skill with the parameters resolved against the blackboard."""

    def outputs(self, value: Any) -> dict[str, Any]:
        """Blackboard keys to write from the action's value on success."""
        return {}

    def refusal(self, value: Any) -> str | None:
        """Why a successful action's value is not good enough (nothing is written then), or None to accept it."""
        return None

    def cue(self, values: ValuesT) -> dict[str, Any] | None:
        """A social or motion cue the start emits (for the study log), if the node makes one."""
        return None

    def start_details(self, values: ValuesT) -> dict[str, Any]:
        """Fields the `leaf_start` record adds to the parameters: what the skill is really started with."""
        return {}

    def end_details(self) -> dict[str, Any]:
        """Fields the `leaf_end` record adds: what the skill did (the way a motion's plan took)."""
        return {}

    def initialise(self) -> None:
        context = self.context
        values = self.resolve_parameters()
        if values is None:
            raw = {key: value for key, value in self.params.model_dump().items() if key != "name"}
            context.events.record("leaf_start", node=self.name, node_type=self.node_type, params=jsonable(raw))
            self.action = FinishedAction(self.name, failure=self.refused or "")
            return
        details = jsonable(self.start_details(values))
        context.events.record(
            "leaf_start", node=self.name, node_type=self.node_type, params=jsonable(dict(values)), **details
        )
        try:
            self.action = self.start(values)
        except NicolError as error:  # a refused command (out of reach, bad target) is a failure, not a crash
            self.action = FinishedAction(self.name, failure=joined_lines(str(error)))
        self._cue = None
        cue = None if self.action.status is SkillStatus.FAILED else self.cue(values)  # a cue of what started
        if cue is not None:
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
            "leaf_end",
            node=self.name,
            node_type=self.node_type,
            status=action.status.value,
            reason=action.reason,
            **jsonable(self.end_details()),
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
