"""Composites and decorators: py_trees' own where they fit; clock-aware ones where py_trees reads the wall clock.

py_trees' `Timeout` uses `time.monotonic()`, which would make a sim run depend on the CPU; the timeout here reads
the robot's clock, so a scenario times out at the same tick on every run. `timeout`, `retry` and `repeat` may
take their number from the blackboard when they start (`times: $rounds`); a key holding something else fails the
decorator with one line saying so.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator, Sequence
from typing import Annotated, Any, Literal

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import ParallelPolicy, Status
from pydantic import AfterValidator, Field, StrictInt

from nicol.behaviors.failures import failure_chain
from nicol.behaviors.leaf import ContextNode, ParamsT, ValuesT
from nicol.behaviors.specs import CountOrKey, NodeParams, NodeSpec, Param, ParamValues, PositiveNumberOrKey


class SequenceParams(NodeParams):
    memory: bool = Field(True, description="resume at the running child (true) or restart from the first (false)")


class SelectorParams(NodeParams):
    memory: bool = Field(
        True, description="resume at the running child (true) or re-check earlier ones every tick (false: reactive)"
    )


class ParallelParams(NodeParams):
    policy: Literal["all", "one"] = Field("all", description="succeed when all children or one child succeeded")
    synchronise: bool = Field(True, description="stop ticking children that already succeeded")


def _repeat_count(times: int) -> int:
    if times == 0 or times < -1:
        raise ValueError("times is a whole number >= 1, or -1 to repeat until failure")
    return times


REPEAT_COUNT = Annotated[StrictInt, AfterValidator(_repeat_count)]


class TimeoutParams(NodeParams):
    duration_s: PositiveNumberOrKey = Field(
        description="fail the child if it runs longer than this, on the robot's clock [s] (a number or `$key`)"
    )


class TimeoutValues(ParamValues):
    duration_s: float


class RetryParams(NodeParams):
    attempts: CountOrKey = Field(
        2, description="how many times the child may run before the retry fails (a number or `$key`)"
    )


class RetryValues(ParamValues):
    attempts: int


class RepeatParams(NodeParams):
    times: Annotated[int | str, Param(REPEAT_COUNT, "a whole number >= 1, or -1 (until failure)")] = Field(
        description="successes needed (a number or `$key`); -1 repeats until failure"
    )


class RepeatValues(ParamValues):
    times: int


class PlainDecoratorParams(NodeParams):
    pass


class GuardParams(NodeParams):
    pass


class ParamsDecorator(ContextNode[ParamsT, ValuesT], py_trees.decorators.Decorator):
    """A decorator whose parameters may be `$key`: read when it starts; one that does not do fails it at once."""

    def __init__(self, name: str, child: Behaviour, params: ParamsT) -> None:
        super().__init__(name=name, child=child)
        self.params = params

    def tick(self) -> Iterator[Behaviour]:
        if self.status is not Status.RUNNING and self.resolve_parameters() is None:
            self.stop(Status.FAILURE)
            self.feedback_message = self.refused or ""
            yield self
            return
        yield from super().tick()


class SequenceNode(py_trees.composites.Sequence):
    """Run children in order; fail at the first that fails."""


class SelectorNode(py_trees.composites.Selector):
    """Try children in order; succeed at the first that succeeds."""

    def __init__(self, name: str, memory: bool, children: Sequence[Behaviour]) -> None:
        super().__init__(name, memory=memory, children=list(children))
        # the chain of causes of each child this activation fell back from, taken as it failed: py_trees marks a
        # memory selector's earlier children interrupted on the next tick, and the run's blame needs them
        self.failed_branches: list[list[Behaviour]] = []

    def tick(self) -> Iterator[Behaviour]:
        if self.status is not Status.RUNNING or not self.memory:  # a reactive selector tries them all each tick
            self.failed_branches = []
        for node in super().tick():
            if node.status is Status.FAILURE and any(node is child for child in self.children):
                self.failed_branches.append(failure_chain(node))
            yield node


class ParallelNode(py_trees.composites.Parallel):
    """Tick all children together."""


class InverterNode(py_trees.decorators.Inverter):
    """Swap the child's success and failure."""


class SucceedAnyway(py_trees.decorators.FailureIsSuccess):
    """Report success even when the child fails."""


class Until(py_trees.decorators.FailureIsRunning):
    """Keep running until the child (a condition) succeeds."""


class ClockTimeout(ParamsDecorator[TimeoutParams, TimeoutValues]):
    """Fail the child when it runs too long (robot clock).

    The deadline is read off the robot's clock, not the wall clock, so a run times out at the same tick every time.
    Logged as a `wait` for its child (started with its duration; ended timed out, or as the child ended), so a
    timeline shows the window the robot gave.
    """

    def __init__(self, name: str, child: Behaviour, params: TimeoutParams) -> None:
        super().__init__(name, child, params)
        self.duration_s = 0.0
        self.deadline_s = 0.0
        self.waiting = False
        self.timed_out = False

    def initialise(self) -> None:
        self.duration_s = self.resolved().duration_s
        self.deadline_s = self.context.now_s() + self.duration_s
        self.feedback_message = ""
        self.waiting, self.timed_out = True, False
        self.context.events.record(
            "wait", node=self.name, state="started", duration_s=self.duration_s, waits_for=self.decorated.name
        )

    def update(self) -> Status:
        if self.decorated.status is Status.RUNNING and self.context.now_s() >= self.deadline_s - 1e-9:
            self.feedback_message = f"timed out after {self.duration_s:g} s"
            self.timed_out = True
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        return self.decorated.status

    def terminate(self, new_status: Status) -> None:
        if self.waiting:
            self.waiting = False
            outcome = {Status.SUCCESS: "succeeded", Status.FAILURE: "failed"}.get(new_status, "interrupted")
            self.context.events.record(
                "wait", node=self.name, state="ended", outcome="timed out" if self.timed_out else outcome
            )


class _CountingDecorator(ParamsDecorator[ParamsT, ValuesT], abc.ABC):
    """A decorator that counts its child's outcomes up to a limit read when it starts (`limit_of` its values)."""

    def __init__(self, name: str, child: Behaviour, params: ParamsT) -> None:
        super().__init__(name, child, params)
        self.limit = 0
        self.count = 0

    @abc.abstractmethod
    def limit_of(self, values: ValuesT) -> int:
        """The limit, from the parameters read when the decorator starts."""

    def initialise(self) -> None:
        self.limit = self.limit_of(self.resolved())
        self.count = 0


class BlackboardRepeat(_CountingDecorator[RepeatParams, RepeatValues]):
    """Run the child until it has succeeded `times` times.

    py_trees' `Repeat` with its count read when it starts (`times: $rounds`): the child's nth success is the repeat's.
    """

    def limit_of(self, values: RepeatValues) -> int:
        return values.times

    def update(self) -> Status:
        status = self.decorated.status
        if status is Status.SUCCESS:
            self.count += 1
            status = Status.SUCCESS if self.count == self.limit else Status.RUNNING
        self.feedback_message = (
            f"{self.count} of {self._total()} done"
            if status is not Status.FAILURE
            else _because(f"failed after {self.count} of {self._total()}", self.decorated)
        )
        return status

    def _total(self) -> str:
        return "unlimited" if self.limit < 0 else str(self.limit)


class BlackboardRetry(_CountingDecorator[RetryParams, RetryValues]):
    """Run the child again after a failure, up to `attempts` runs.

    py_trees' `Retry` with its attempts read when it starts: a failure runs the child again until they are used.
    """

    def limit_of(self, values: RetryValues) -> int:
        return values.attempts

    def update(self) -> Status:
        status = self.decorated.status
        if status is Status.FAILURE:
            self.count += 1
            if self.count < self.limit:
                self.feedback_message = f"attempt {self.count} of {self.limit} failed"
                return Status.RUNNING
            self.feedback_message = _because(f"all {self.limit} attempts failed", self.decorated)
            return Status.FAILURE
        self.feedback_message = f"attempt {self.count + 1} of {self.limit}"
        return status


class Guard(py_trees.decorators.Decorator):
    """Run the child while `condition` (a condition node) succeeds.

    The condition is checked first on every tick; when it stops holding, the running child is stopped.
    """

    def __init__(self, name: str, condition: Behaviour, child: Behaviour) -> None:
        super().__init__(name=name, child=child)
        self.condition = condition

    def tick(self) -> Any:
        for _ in self.condition.tick():
            pass
        if self.condition.status is not Status.SUCCESS:
            self.feedback_message = f"condition {self.condition.name!r} no longer holds"
            if self.decorated.status is Status.RUNNING:
                self.decorated.stop(Status.INVALID)
            self.stop(Status.FAILURE)
            yield self
            return
        yield from super().tick()

    def update(self) -> Status:
        return self.decorated.status

    def setup(self, **kwargs: Any) -> None:
        self.condition.setup(**kwargs)

    def stop(self, new_status: Status) -> None:
        if self.condition.status is Status.RUNNING:
            self.condition.stop(Status.INVALID)
        super().stop(new_status)


class IfThenElse(py_trees.composites.Composite):
    """Run `then` when `condition` succeeds, else `else` (no fall-through).

    `condition` runs to its end first; the node answers the chosen branch's result. Unlike a selector of
    sequences, a failing `then` does not fall through to `else`. Without `else`, a failed
    condition is success (nothing to do).
    """

    def __init__(self, name: str, condition: Behaviour, then: Behaviour, otherwise: Behaviour | None) -> None:
        super().__init__(name, children=[condition, then] + ([otherwise] if otherwise is not None else []))
        self.condition = condition
        self.then = then
        self.otherwise = otherwise
        self.branch: Behaviour | None = None
        self._decided = False

    def tick(self) -> Any:
        if self.status is not Status.RUNNING:
            self.branch = None
            self._decided = False
            self.initialise()
        if not self._decided:
            self.current_child = self.condition
            yield from self.condition.tick()
            if self.condition.status is Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            self._decided = True
            self.branch = self.then if self.condition.status is Status.SUCCESS else self.otherwise
            if self.branch is None:
                self.feedback_message = "condition failed: nothing to do"
                self.stop(Status.SUCCESS)
                yield self
                return
        assert self.branch is not None
        self.current_child = self.branch
        yield from self.branch.tick()
        new_status = self.branch.status
        if new_status is Status.RUNNING:
            self.status = Status.RUNNING
        else:
            self.stop(new_status)
        yield self

    def stop(self, new_status: Status = Status.INVALID) -> None:
        for child in self.children:
            if child.status is Status.RUNNING:
                child.stop(Status.INVALID)
        super().stop(new_status)


class IfParams(NodeParams):
    pass


def _if(label: str, params: IfParams, children: Sequence[Behaviour]) -> Behaviour:
    condition, then, *rest = children
    return IfThenElse(label, condition, then, rest[0] if rest else None)


def _sequence(label: str, params: SequenceParams, children: Sequence[Behaviour]) -> Behaviour:
    return SequenceNode(label, memory=params.memory, children=list(children))


def _selector(label: str, params: SelectorParams, children: Sequence[Behaviour]) -> Behaviour:
    return SelectorNode(label, params.memory, children)


def _parallel(label: str, params: ParallelParams, children: Sequence[Behaviour]) -> Behaviour:
    policy: ParallelPolicy.Base
    if params.policy == "all":
        policy = ParallelPolicy.SuccessOnAll(synchronise=params.synchronise)
    else:
        policy = ParallelPolicy.SuccessOnOne()
    return ParallelNode(label, policy=policy, children=list(children))


def _timeout(label: str, params: TimeoutParams, children: Sequence[Behaviour]) -> Behaviour:
    return ClockTimeout(label, children[0], params)


def _retry(label: str, params: RetryParams, children: Sequence[Behaviour]) -> Behaviour:
    return BlackboardRetry(label, children[0], params)


def _repeat(label: str, params: RepeatParams, children: Sequence[Behaviour]) -> Behaviour:
    return BlackboardRepeat(label, children[0], params)


def _inverter(label: str, params: PlainDecoratorParams, children: Sequence[Behaviour]) -> Behaviour:
    return InverterNode(label, children[0])


def _succeed_anyway(label: str, params: PlainDecoratorParams, children: Sequence[Behaviour]) -> Behaviour:
    return SucceedAnyway(label, children[0])


def _until(label: str, params: PlainDecoratorParams, children: Sequence[Behaviour]) -> Behaviour:
    return Until(label, children[0])


def _if_capable(label: str, params: PlainDecoratorParams, children: Sequence[Behaviour]) -> Behaviour:
    """Run `child` where the backend can (cameras, a simulated person), else `otherwise`; chosen when the run starts.

    It is no behaviour of its own: `build_tree` builds the branch the backend can run in its place.
    """
    return children[0]


def _guard(label: str, params: GuardParams, children: Sequence[Behaviour]) -> Behaviour:
    condition, child = children
    return Guard(label, condition, child)


_MANY = ("children",)
_ONE = ("child",)
NODE_SPECS: tuple[NodeSpec, ...] = (
    NodeSpec("sequence", "composite", SequenceNode, SequenceParams, _sequence, child_fields=_MANY),
    NodeSpec("selector", "composite", SelectorNode, SelectorParams, _selector, child_fields=_MANY),
    NodeSpec("parallel", "composite", ParallelNode, ParallelParams, _parallel, child_fields=_MANY),
    NodeSpec(
        "if",
        "composite",
        IfThenElse,
        IfParams,
        _if,
        child_fields=("condition", "then", "else"),
        optional_children=("else",),
    ),
    NodeSpec("timeout", "decorator", ClockTimeout, TimeoutParams, _timeout, child_fields=_ONE),
    NodeSpec("retry", "decorator", BlackboardRetry, RetryParams, _retry, child_fields=_ONE),
    NodeSpec("repeat", "decorator", BlackboardRepeat, RepeatParams, _repeat, child_fields=_ONE),
    NodeSpec("inverter", "decorator", InverterNode, PlainDecoratorParams, _inverter, child_fields=_ONE),
    NodeSpec("succeed_anyway", "decorator", SucceedAnyway, PlainDecoratorParams, _succeed_anyway, child_fields=_ONE),
    NodeSpec("until", "decorator", Until, PlainDecoratorParams, _until, child_fields=_ONE),
    NodeSpec(
        "if_capable", "decorator", _if_capable, PlainDecoratorParams, _if_capable, child_fields=("child", "otherwise")
    ),
    NodeSpec("guard", "decorator", Guard, GuardParams, _guard, child_fields=("condition", "child")),
)


def _because(what: str, child: py_trees.behaviour.Behaviour) -> str:
    """A decorator's failure with the reason its child gave, so a log line says why without a second look."""
    reason = child.feedback_message.strip()
    return f"{what}: {reason}" if reason else what
