"""Command handles: a running command, returned at once so a behaviour-tree tick never waits.

The backend that started the command advances it (`_progress`, `_succeed`, `_fail`); callers only read it and may
`cancel()`. Instant commands come back already succeeded.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import Generic, TypeVar

SentT = TypeVar("SentT")


class CommandStatus(enum.Enum):
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


class CommandHandle(Generic[SentT]):
    """The state of one command; `sent` is what the hardware really received after safety clipping."""

    def __init__(self, description: str, sent: SentT, on_cancel: Callable[[], None] | None = None) -> None:
        self.description = description
        self.sent = sent
        self._status = CommandStatus.RUNNING
        self._progress = 0.0
        self._reason = ""
        self._on_cancel = on_cancel

    def __repr__(self) -> str:
        return f"<CommandHandle {self.description}: {self._status.value} {self._progress:.0%}>"

    @property
    def status(self) -> CommandStatus:
        return self._status

    @property
    def progress(self) -> float:
        """0 at start, 1 when done."""
        return self._progress

    @property
    def reason(self) -> str:
        """Why the command failed or was cancelled (empty while running or after success)."""
        return self._reason

    @property
    def done(self) -> bool:
        return self._status is not CommandStatus.RUNNING

    @property
    def succeeded(self) -> bool:
        return self._status is CommandStatus.SUCCEEDED

    def cancel(self, reason: str = "cancelled") -> None:
        """Stop the command where it is; no effect once it is done."""
        if self.done:
            return
        self._status = CommandStatus.CANCELLED
        self._reason = reason
        if self._on_cancel is not None:
            self._on_cancel()

    # Backends advance the handle with these.
    def set_progress(self, fraction: float) -> None:
        if not self.done:
            self._progress = min(1.0, max(0.0, fraction))

    def succeed(self) -> None:
        if not self.done:
            self._progress = 1.0
            self._status = CommandStatus.SUCCEEDED

    def fail(self, reason: str) -> None:
        if not self.done:
            self._status = CommandStatus.FAILED
            self._reason = reason

    def end(self, reason: str, *, cancel: bool = False) -> None:
        """End a running command early (a halt): cancelled when asked for, else failed; no effect once done."""
        if cancel:
            self.cancel(reason)
        else:
            self.fail(reason)

    @classmethod
    def completed(cls, description: str, sent: SentT) -> CommandHandle[SentT]:
        """An instant command (a face frame shown): already succeeded."""
        handle = cls(description, sent)
        handle.succeed()
        return handle

    @classmethod
    def refused(cls, description: str, sent: SentT, reason: str) -> CommandHandle[SentT]:
        """A command that never started (the e-stop, a faulted bus, the workspace fence): already failed."""
        handle = cls(description, sent)
        handle.fail(reason)
        return handle
