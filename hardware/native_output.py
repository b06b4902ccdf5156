"""Silence what native libraries (placo, pybullet) print straight to the process's stdout / stderr.

A Ctrl-C inside waits until the native call is done and the descriptors are back (`interrupts_deferred`): it
would otherwise leave stdout on /dev/null, or a native object half-made (pybullet's BulletClient without its
client id, whose `__del__` then fails).
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import sys
import types
from collections.abc import Iterator

from nicol.hardware.interrupts import interrupts_deferred


def _flush_c_stdio() -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_native_output(fds: tuple[int, ...] = (1, 2)) -> Iterator[None]:
    """Redirect the given file descriptors to /dev/null while native code runs (Python's own output included);
    Ctrl-C is held until they are back."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved: list[tuple[int, int]] = []
    with interrupts_deferred():
        try:
            with open(os.devnull, "wb") as devnull:
                for fd in fds:
                    try:
                        saved.append((fd, os.dup(fd)))
                    except OSError:
                        continue
                    os.dup2(devnull.fileno(), fd)
                yield
        finally:
            _flush_c_stdio()
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)


def import_quietly(name: str) -> types.ModuleType:
    """Import a native module that prints as it loads (pybullet announces its build time), whoever imports it first."""
    with quiet_native_output((1, 2)):
        return importlib.import_module(name)
