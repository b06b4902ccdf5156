"""The `nicol-app` entry point: Ctrl-C, from the first instant, ends a command with one line and exit 130.

It imports nothing but the standard library before it takes Ctrl-C over, so a Ctrl-C during the second or two the
command line takes to import (typer, numpy, pybullet, ...) is answered like any other, never with a traceback.
The first Ctrl-C raises KeyboardInterrupt (a run stops, disconnects and writes its summary); the ones after it
are counted and ignored, so pressing it again cannot cut that clean-up in half (a clean-up that hangs still ends
with Ctrl-\\, SIGQUIT). Exit 130 (`EXIT_CTRL_C`) is the shell's own code for a command ended by Ctrl-C.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from nicol.app.run_status import EXIT_CTRL_C
from nicol.config.errors import CTRL_C_REASON


class _CtrlC:
    """How often Ctrl-C was pressed since the policy was taken on (the first one stops, the rest are only counted)."""

    presses = 0


def _first_ctrl_c_stops(number: int, frame: FrameType | None) -> None:
    _CtrlC.presses += 1
    if _CtrlC.presses == 1:
        raise KeyboardInterrupt


def ctrl_c_presses() -> int:
    """The Ctrl-C presses counted since the policy was taken on (0 when there were none)."""
    return _CtrlC.presses


@contextmanager
def first_ctrl_c_stops() -> Iterator[None]:
    """While inside, the first Ctrl-C raises KeyboardInterrupt and later ones are ignored; the handler before comes
    back afterwards (nested, outside the main thread, or with SIGINT ignored or handled by someone else: as it is)."""
    if threading.current_thread() is not threading.main_thread() or not _ctrl_c_is_pythons_own():
        yield
        return
    _CtrlC.presses = 0
    previous = signal.signal(signal.SIGINT, _first_ctrl_c_stops)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)


def _ctrl_c_is_pythons_own() -> bool:
    """Whether SIGINT still has Python's own handler: not ignored (a background job of a script), not taken over."""
    return signal.getsignal(signal.SIGINT) is signal.default_int_handler


def main() -> int:
    """`nicol-app`: the command line, with Ctrl-C answered by one line and exit 130 from before its imports on."""
    if _ctrl_c_is_pythons_own():
        signal.signal(signal.SIGINT, _first_ctrl_c_stops)  # for the rest of the process: it ends after main
    try:
        from nicol.app.pause_points import pause_at

        pause_at("imports")
        from nicol.app.cli import main as cli_main

        return cli_main()
    except KeyboardInterrupt:
        print(CTRL_C_REASON, file=sys.stderr, flush=True)
        return EXIT_CTRL_C
    finally:
        if signal.getsignal(signal.SIGINT) is _first_ctrl_c_stops:  # Python gives SIGINT back to the system as
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # it exits: a press then would kill it instead of 130


if __name__ == "__main__":
    sys.exit(main())
