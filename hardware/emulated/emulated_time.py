"""The emulators' time: it moves only when the owner of the tick loop calls `advance`, so a test steps motion
without waiting."""

from __future__ import annotations

import threading


class EmulatedTime:
    """The emulator's clock: it moves only when `advance` is called (thread-safe)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = start_s
        self._lock = threading.Lock()

    def now_s(self) -> float:
        with self._lock:
            return self._now_s

    def advance(self, period_s: float) -> None:
        if period_s < 0:
            raise ValueError(f"emulated time cannot go back: {period_s} s")
        with self._lock:
            self._now_s += period_s
