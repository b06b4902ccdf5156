"""What a console or paced run does between ticks: apply operator actions, publish, keep sim time to wall time.

`Pacer` keeps a simulated run at `pace` x real time (1.0: real time, so a person can follow it) by waiting after
a tick until the wall clock catches up; it never hurries to catch up after a pause or a slow tick. The clock and
the sleep are injected, so tests do not wait.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from nicol.app.console.bridge import ConsoleBridge

if TYPE_CHECKING:
    from nicol.app.runner import ScenarioRun

MAX_LAG_S = 0.25  # further behind than this (a slow tick, a pause) and the pacer starts counting afresh
PAUSED_IDLE_S = 0.05  # how long a paused sim run waits for an operator action before looking again


@dataclass
class Pacer:
    pace: float
    wall_clock: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep
    _anchor: tuple[float, float] | None = field(default=None, init=False)  # (wall s, sim s)

    def restart(self) -> None:
        self._anchor = None

    def wait(self, sim_time_s: float) -> None:
        if self.pace <= 0:
            return
        now_s = self.wall_clock()
        if self._anchor is None:
            self._anchor = (now_s, sim_time_s)
            return
        due_s = self._anchor[0] + (sim_time_s - self._anchor[1]) / self.pace
        if now_s - due_s > MAX_LAG_S:
            self._anchor = (now_s, sim_time_s)
        elif due_s > now_s:
            self.sleep(due_s - now_s)


class LiveHook:
    """The run's `on_tick`: the console's bridge, the pacer, then whatever else watches (the tree display)."""

    def __init__(
        self,
        bridge: ConsoleBridge | None = None,
        pacer: Pacer | None = None,
        then: Callable[[ScenarioRun], None] | None = None,
    ) -> None:
        self.bridge = bridge
        self.pacer = pacer
        self.then = then

    def __call__(self, run: ScenarioRun) -> None:
        if self.bridge is not None:
            self.bridge.after_tick(run)
        if self.then is not None:
            self.then(run)
        if run.done or not run.simulated_clock:  # a real robot's clock already runs in real time
            return
        if run.paused:
            if self.pacer is not None:
                self.pacer.restart()
            if self.bridge is not None:
                self.bridge.action_arrived.wait(PAUSED_IDLE_S)  # idle until the operator acts (bounded)
        elif self.pacer is not None:
            self.pacer.wait(run.sim_time_s)
