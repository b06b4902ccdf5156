"""One process at a time runs a participant's sessions: an OS lock on `<out>/<study>/<participant>/session.lock`.

Two `study run` for the same participant would each read the other's live trial as an interrupted one, set it
aside and run it again into the same folder. The kernel's lock (`flock`), not the file, says who may run: it goes
with the process that holds it however that process ends, so a lock file left behind by a crash blocks nothing.
The file only names the holder (pid, host, start time) for the one-line refusal a second process gets.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from nicol.config.errors import ConfigError

LOCK_NAME = "session.lock"
MAX_HOLDER_BYTES = 4096


@contextmanager
def participant_lock(folder: Path) -> Iterator[None]:
    """Hold the lock of the participant's `folder` (made if need be) while the block runs, or refuse at once."""
    path = folder / LOCK_NAME
    try:
        folder.mkdir(parents=True, exist_ok=True)
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)  # not inherited by the programs a trial starts
    except OSError as error:
        raise ConfigError(f"cannot open the participant's lock: {error.strerror or error}", source=str(path)) from None
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(
                f"{folder.name} is in a session already, run by {_holder(descriptor)}: "
                "one study run per participant at a time",
                source=str(path),
            ) from None
        except OSError as error:
            raise ConfigError(f"cannot lock: {error.strerror or error}", source=str(path)) from None
        mine = json.dumps(
            {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            }
        ).encode()
        os.pwrite(descriptor, mine, 0)
        os.ftruncate(descriptor, len(mine))
        try:
            yield
        finally:
            os.ftruncate(descriptor, 0)  # an empty file: no holder to name once the lock is let go
    finally:
        os.close(descriptor)  # lets the lock go


def _holder(descriptor: int) -> str:
    """`pid 1234 on host lab-pc since 2025-01-31T10:00:00+00:00`, as the holder wrote it."""
    try:
        written = json.loads(os.pread(descriptor, MAX_HOLDER_BYTES, 0).decode("utf-8", "replace"))
        return f"pid {int(written['pid'])} on host {written['host']} since {written['started_utc']}"
    except (OSError, ValueError, TypeError, KeyError):
        return "another process (that has not written its pid yet)"
