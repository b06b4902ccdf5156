"""Safety beyond joint limits: a workspace fence for the hands, and an e-stop that any part of the program can pull.

The fence is checked on commanded joint values through the arm's forward kinematics (`ChainFK`), before they are
sent: a hand frame below the table top plus a margin, or behind the robot's frame, is refused. A pose that is
already outside (an arm hanging down at power-on) may still move back in: only entering the forbidden region is
refused. The e-stop is a latch: `trigger()` from any thread (a physical button's callback), or an input polled
every tick; the control loop stops every motion on the tick it sees it, and refuses new motion until `reset()`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from nicol.hardware.errors import CommandError
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.parts import Side, arm_tool_frame, side_prefix

FloatArray = npt.NDArray[np.float64]

log = logging.getLogger("nicol.safety")


@dataclass(frozen=True)
class FenceViolation:
    """Which frame would leave the workspace, where it would be [m, world], and the rule it breaks."""

    frame: str
    position_m: tuple[float, float, float]
    rule: str

    def __str__(self) -> str:
        x, y, z = self.position_m
        return f"workspace fence: {self.frame} would be at ({x:.3f}, {y:.3f}, {z:.3f}) m, {self.rule}"


class WorkspaceFence:
    """The hand's frames (tool and palm) stay above `table_top_z_m + margin_m` and in front of `frame_x_min_m`."""

    def __init__(self, side: Side, *, table_top_z_m: float, margin_m: float, frame_x_min_m: float) -> None:
        self.side = side
        self.floor_z_m = table_top_z_m + margin_m
        self.frame_x_min_m = frame_x_min_m
        self._chains = [ChainFK(arm_tool_frame(side)), ChainFK(f"{side_prefix(side)}palm")]

    def violation(self, joints_rad: npt.ArrayLike) -> FenceViolation | None:
        """The first rule a joint vector breaks, or None."""
        for chain in self._chains:
            x, y, z = (float(value) for value in chain.positions(joints_rad)[0])
            if z < self.floor_z_m:
                return FenceViolation(
                    chain.tip_link, (x, y, z), f"below the table top + margin ({self.floor_z_m:.3f} m)"
                )
            if x < self.frame_x_min_m:
                return FenceViolation(
                    chain.tip_link, (x, y, z), f"behind the robot's frame (x < {self.frame_x_min_m} m)"
                )
        return None

    def entering(self, from_rad: npt.ArrayLike, to_rad: npt.ArrayLike) -> FenceViolation | None:
        """The violation of `to_rad` when `from_rad` is inside the fence (moving back in from outside is allowed)."""
        found = self.violation(to_rad)
        if found is None:
            return None
        return found if self.violation(from_rad) is None else None


ButtonPoll = Callable[[], bool]


class EStop:
    """A latching emergency stop: software `trigger()` (thread-safe) and polled inputs such as a physical button."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reason: str | None = None
        self._inputs: list[tuple[str, ButtonPoll]] = []
        self.triggers = 0

    @property
    def engaged(self) -> bool:
        with self._lock:
            return self._reason is not None

    @property
    def reason(self) -> str | None:
        with self._lock:
            return self._reason

    def trigger(self, reason: str = "software e-stop") -> None:
        """Latch the stop; the control loop acts on it at its next tick."""
        with self._lock:
            if self._reason is None:
                self._reason = reason
                self.triggers += 1
                log.warning("e-stop: %s", reason)

    def add_input(self, name: str, pressed: ButtonPoll) -> None:
        """A physical input, read every tick: `pressed()` True latches the stop (e.g. a GPIO mushroom button)."""
        with self._lock:
            self._inputs.append((name, pressed))

    def poll(self) -> str | None:
        """Read the inputs and return the reason the stop is engaged (None when it is not)."""
        with self._lock:
            inputs = list(self._inputs)
        for name, pressed in inputs:
            if pressed():
                self.trigger(f"e-stop button {name!r} pressed")
        return self.reason

    def reset(self) -> None:
        """Release the latch; refused while a button is still pressed."""
        with self._lock:
            inputs = list(self._inputs)
        still = [name for name, pressed in inputs if pressed()]
        if still:
            raise CommandError(f"cannot reset the e-stop: {', '.join(still)} still pressed")
        with self._lock:
            self._reason = None
