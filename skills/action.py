"""The skill contract: a skill call returns a running `SkillAction` at once; the caller polls it once per tick.

A behaviour-tree leaf starts an action in `initialise()`, calls `poll()` in `update()` and `cancel()` in
`terminate()`. `poll()` never blocks: it advances the action by what the hardware did since the last tick and
answers the status. Slow work (a genetic IK solve, speech synthesis) goes to an injected `Executor`: an
`InlineExecutor` (the default, and what the simulator uses) runs it at once so a run stays deterministic tick for
tick; a thread pool keeps a real robot's tick short.
"""

from __future__ import annotations

import abc
import enum
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from nicol.hardware.commands import CommandHandle, CommandStatus

ValueT = TypeVar("ValueT")
ResultT = TypeVar("ResultT")


class SkillStatus(enum.Enum):
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


COMMAND_TO_SKILL_STATUS = {
    CommandStatus.RUNNING: SkillStatus.RUNNING,
    CommandStatus.SUCCEEDED: SkillStatus.SUCCEEDED,
    CommandStatus.FAILED: SkillStatus.FAILED,
    CommandStatus.CANCELLED: SkillStatus.CANCELLED,
}


@dataclass(frozen=True)
class SkillResult(Generic[ValueT]):
    """How an action ended: the status, why (for failures and cancels), and what it produced."""

    status: SkillStatus
    reason: str = ""
    value: ValueT | None = None


class SkillAction(abc.ABC, Generic[ValueT]):
    """One running skill call. Subclasses implement `_step()` and, where hardware moves, `_on_cancel()`."""

    def __init__(self, description: str) -> None:
        self.description = description
        self._status = SkillStatus.RUNNING
        self._reason = ""
        self._value: ValueT | None = None
        self._progress = 0.0

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.description}: {self._status.value}>"

    @property
    def status(self) -> SkillStatus:
        return self._status

    @property
    def done(self) -> bool:
        return self._status is not SkillStatus.RUNNING

    @property
    def reason(self) -> str:
        return self._reason

    @property
    def value(self) -> ValueT | None:
        """What the action produced (an object's position, a joint solution); None until it succeeds."""
        return self._value

    @property
    def progress(self) -> float:
        return self._progress

    @property
    def started(self) -> bool:
        """Whether the robot has begun what was asked (audio playing, a joint moving, a frame shown), as the
        hardware reports it; the study log's cue timing reads this once per tick."""
        return self._progress > 0.0 or self._status is SkillStatus.SUCCEEDED

    @property
    def arrived(self) -> bool:
        """Whether what was asked has been reached (an utterance ended, the head on target); `follow` arrives on
        target while it keeps running."""
        return self._status is SkillStatus.SUCCEEDED

    @property
    def result(self) -> SkillResult[ValueT]:
        return SkillResult(self._status, self._reason, self._value)

    def poll(self) -> SkillStatus:
        """Advance by one tick's worth of hardware state and answer the status; a finished action stays finished."""
        if not self.done:
            self._step()
        return self._status

    def cancel(self, reason: str = "cancelled") -> None:
        """Stop what the action commanded; no effect once it has finished."""
        if self.done:
            return
        self._status = SkillStatus.CANCELLED
        self._reason = reason
        self._on_cancel()

    @abc.abstractmethod
    def _step(self) -> None:
        """Look at the hardware, move the action on, and finish it with `_succeed` or `_fail` when it ends."""

    def _on_cancel(self) -> None:
        """Stop the hardware this action drives; the default has nothing to stop."""

    def _succeed(self, value: ValueT | None = None) -> None:
        if not self.done:
            self._value = value
            self._progress = 1.0
            self._status = SkillStatus.SUCCEEDED

    def _fail(self, reason: str) -> None:
        if not self.done:
            self._status = SkillStatus.FAILED
            self._reason = reason

    def _set_progress(self, fraction: float) -> None:
        self._progress = min(1.0, max(0.0, fraction))


class FinishedAction(SkillAction[ValueT]):
    """An instant skill (a face frame shown) or one refused before it started: already finished."""

    def __init__(self, description: str, *, value: ValueT | None = None, failure: str | None = None) -> None:
        super().__init__(description)
        if failure is None:
            self._succeed(value)
        else:
            self._fail(failure)

    def _step(self) -> None:  # pragma: no cover - a finished action is never stepped
        pass


class CommandAction(SkillAction[ValueT]):
    """Follows one hardware `CommandHandle`; cancelling the action cancels the command."""

    def __init__(self, description: str, handle: CommandHandle[Any], value: ValueT | None = None) -> None:
        super().__init__(description)
        self.handle = handle
        self._value_on_success = value
        self._step()

    @property
    def started(self) -> bool:
        return self.handle.progress > 0.0 or self.handle.succeeded

    def _step(self) -> None:
        self._set_progress(self.handle.progress)
        status = COMMAND_TO_SKILL_STATUS[self.handle.status]
        if status is SkillStatus.SUCCEEDED:
            self._succeed(self._value_on_success)
        elif status is SkillStatus.FAILED:
            self._fail(self.handle.reason)
        elif status is SkillStatus.CANCELLED:
            self._status = SkillStatus.CANCELLED
            self._reason = self.handle.reason

    def _on_cancel(self) -> None:
        self.handle.cancel(self._reason)


class InlineExecutor(Executor):
    """Runs each job at submit time on the caller's thread: the deterministic choice for the simulator and tests."""

    def submit(self, fn: Callable[..., ResultT], /, *args: Any, **kwargs: Any) -> Future[ResultT]:
        future: Future[ResultT] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # handed to the caller through the future, as a pool would
            future.set_exception(error)
        return future


class WorkerAction(SkillAction[ResultT]):
    """Slow work in an executor; succeeds with the job's result, or fails with the job's error as the reason.

    A cancelled job's result is dropped when it arrives (a running thread cannot be interrupted safely).
    """

    def __init__(self, description: str, executor: Executor, job: Callable[[], ResultT]) -> None:
        super().__init__(description)
        self._future = executor.submit(job)
        self._step()

    def _step(self) -> None:
        if not self._future.done():
            return
        error = self._future.exception()
        if error is not None:
            self._fail(str(error) or type(error).__name__)
        else:
            self._succeed(self._future.result())

    def _on_cancel(self) -> None:
        self._future.cancel()
