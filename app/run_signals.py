"""SIGTERM and SIGHUP stop a run as Ctrl-C does, at its next safe point."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType
from typing import Protocol

STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


class Stoppable(Protocol):
    def request_stop(self, reason: str) -> None:
        """Ask for a stop at the next safe point; the first reason wins."""


@contextmanager
def stop_on_signals(run: Stoppable, signals: Sequence[int] = STOP_SIGNALS) -> Iterator[None]:
    """While inside, SIGTERM and SIGHUP stop `run` as Ctrl-C does; the old handlers come back afterwards.

    The handler only asks for the stop; the run acts on it at its next safe point (before or after a tree tick),
    so a signal never cuts a bus transfer, a log line or the disconnect in half.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request(number: int, frame: FrameType | None) -> None:
        run.request_stop(f"stopped by {signal.Signals(number).name}")

    previous = {number: signal.signal(number, request) for number in signals}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
