"""One process at a time runs a participant's sessions: an OS lock on `<out>/<study>/<participant>/session.lock`.

Two `study run` for the same participant would each read the other's live trial as an interrupted one, set it
aside and run it again into the same folder. The kernel's lock (`flock`), not the file, says who may run: it goes
with the process that holds it however that process ends, so a lock file left behind by a crash blocks nothing.
The file only names the holder (pid, host, start time) for the one-line refusal a second process gets, and for
`study status`, which reads it (never locks) to tell a trial running now from one cut off (`session_holder`).
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Holder:
    """The process a lock file names: what it wrote when it took the lock."""

    pid: int
    host: str
    started_utc: datetime

    def __str__(self) -> str:
        """`pid 1234 on host lab-pc since 2025-01-31T10:00:00+00:00`."""
        return f"pid {self.pid} on host {self.host} since {self.started_utc.isoformat()}"

    @property
    def here(self) -> bool:
        """Whether it ran on this machine (only then can it be asked whether it is alive)."""
        return self.host == socket.gethostname()

    def alive(self) -> bool | None:
        """Whether the process still runs: None for another host's, which cannot be asked from here."""
        if not self.here:
            return None
        try:
            os.kill(self.pid, 0)  # signal 0: only asks whether the process exists
        except ProcessLookupError:
            return False
        except PermissionError:  # another user's process: it exists
            return True
        except OSError:
            return False
        return True


def _parse_holder(written: bytes) -> Holder | None:
    try:
        fields = json.loads(written.decode("utf-8", "replace"))
        holder = Holder(int(fields["pid"]), str(fields["host"]), datetime.fromisoformat(str(fields["started_utc"])))
    except (ValueError, TypeError, KeyError):
        return None
    return holder if holder.pid > 0 else None


def session_holder(folder: Path) -> Holder | None:
    """The process whose session of the participant's `folder` runs now, as its lock file names it, or None (no
    lock file, an empty one: let go, or one left by a crash naming a process gone). Reads the file, never locks;
    another host's holder (a shared folder) is returned as written, since it cannot be asked from here."""
    try:
        with (folder / LOCK_NAME).open("rb") as handle:
            holder = _parse_holder(handle.read(MAX_HOLDER_BYTES))
    except OSError:
        return None
    if holder is None or holder.alive() is False:
        return None
    return holder


def _holder(descriptor: int) -> str:
    """`pid 1234 on host lab-pc since 2025-01-31T10:00:00+00:00`, as the holder wrote it."""
    try:
        holder = _parse_holder(os.pread(descriptor, MAX_HOLDER_BYTES, 0))
    except OSError:
        holder = None
    return "another process (that has not written its pid yet)" if holder is None else str(holder)
