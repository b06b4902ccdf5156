"""A device emulated on a pseudo-terminal: the lifecycle the bus and face-board emulators share.

The driver under test opens `port` (the pty's slave) like any serial port; a background thread serves the master.
A wake-up pipe lets `stop()` and `unplug()` end the thread's `select` at once instead of on its idle poll, and
`unplug()` closes the pty so the driver sees what a pulled cable does: its next read or write fails.
"""

from __future__ import annotations

import abc
import contextlib
import os
import select
import threading
import tty
from types import TracebackType
from typing import Self

IDLE_POLL_S = 0.2  # only bounds how long `stop()` may wait when the wake-up pipe is lost
READ_CHUNK_BYTES = 4096


class PtyServer(abc.ABC):
    """Serves one pty from a thread; subclasses say what to do with the bytes in `_serve`."""

    def __init__(self, label: str) -> None:
        self._label = label  # names the device in errors and the server thread
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self._wake_read_fd: int | None = None
        self._wake_write_fd: int | None = None
        self._port: str | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._unplugging = threading.Event()

    @property
    def port(self) -> str:
        """The device path the driver opens (the pty's slave)."""
        if self._port is None:
            raise RuntimeError(f"the {self._label} is not started: call start() first")
        return self._port

    @property
    def is_running(self) -> bool:
        return self._thread is not None and self._thread.is_alive() and self._master_fd is not None

    def start(self) -> Self:
        """Open the pty and serve it until `stop()` or `unplug()`."""
        if self._thread is not None:
            raise RuntimeError(f"the {self._label} was started already")
        master_fd, slave_fd = os.openpty()
        tty.setraw(slave_fd)  # no echo, no CR/LF translation: the bytes on the wire are the bytes sent
        self._master_fd, self._slave_fd = master_fd, slave_fd
        self._port = os.ttyname(slave_fd)
        self._wake_read_fd, self._wake_write_fd = os.pipe()
        name = f"{self._label.replace(' ', '-')}-{self._port}"
        self._thread = threading.Thread(target=self._serve_pty, name=name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty; safe to call twice."""
        self._stopping.set()
        self._join_server()
        self._close_pty()
        for fd in (self._wake_read_fd, self._wake_write_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._wake_read_fd = self._wake_write_fd = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.stop()

    def unplug(self) -> None:
        """The cable is pulled: the pty closes, so the driver's next read or write fails."""
        self._unplugging.set()
        self._join_server()
        self._close_pty()

    # --- for the server thread -------------------------------------------------------------------------------------
    @property
    def _serving(self) -> bool:
        return not (self._stopping.is_set() or self._unplugging.is_set())

    def _wait_readable(self, master_fd: int, wake_fd: int, timeout_s: float) -> tuple[bool, bytes | None]:
        """Wait up to `timeout_s` for the driver's bytes: (woken to stop, the bytes read or None when none came).

        A read that fails (nobody has the slave open right now) gives b"".
        """
        readable, _, _ = select.select([master_fd, wake_fd], [], [], timeout_s)
        if wake_fd in readable:
            return True, None
        if master_fd not in readable:
            return False, None
        try:
            return False, os.read(master_fd, READ_CHUNK_BYTES)
        except OSError:
            return False, b""

    def _serve_pty(self) -> None:
        master_fd, wake_fd = self._master_fd, self._wake_read_fd
        assert master_fd is not None and wake_fd is not None
        self._serve(master_fd, wake_fd)

    @abc.abstractmethod
    def _serve(self, master_fd: int, wake_fd: int) -> None:
        """The server thread's loop: run while `_serving`, return when woken through `wake_fd`."""

    # --- lifecycle helpers -----------------------------------------------------------------------------------------
    def _join_server(self) -> None:
        if self._wake_write_fd is not None:
            with contextlib.suppress(OSError):  # a full or closed pipe: the server wakes on its idle poll anyway
                os.write(self._wake_write_fd, b"!")
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5 * IDLE_POLL_S)

    def _close_pty(self) -> None:
        for fd in (self._master_fd, self._slave_fd):
            if fd is not None:
                with contextlib.suppress(OSError):  # closed already
                    os.close(fd)
        self._master_fd = self._slave_fd = None
