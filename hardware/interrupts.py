"""A step that Ctrl-C cannot split: SIGINT held while it runs, delivered as soon as it is done.

Ctrl-C raises KeyboardInterrupt between any two bytecodes, so a step made of several (create a file and write its
header, construct a native client and keep its id, redirect file descriptors and put them back) can be cut in
half and leave something half-made behind: a log without its header, an object whose `__del__` fails, a stdout
still pointing at /dev/null. Inside `interrupts_deferred()` a SIGINT is only noted; on the way out the handler in
place before (Python's KeyboardInterrupt, or the command line's own) gets it, once, so the stop still happens, just
after the step. Keep such steps short: a deferred Ctrl-C waits for them.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


@contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT until the block is done, then deliver it once to the handler that was in place (nestable; a
    no-op outside the main thread, which is the only one signals reach)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(number: int, frame: FrameType | None) -> None:
        held.append(number)

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)  # None: set outside Python
        if held:
            signal.raise_signal(signal.SIGINT)  # the restored handler runs now, before this returns
