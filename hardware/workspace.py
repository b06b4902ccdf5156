"""Safety beyond joint limits: a workspace fence for the hands, and an e-stop that any part of the program can pull.

The fence is checked on commanded joint values through the arm's forward kinematics (`ChainFK`), before they are
sent, by every backend alike: a hand frame below the table top plus a margin, or behind the robot's frame, is
refused. A pose that is already outside (an arm hanging down at power-on) may still move back in: only entering the
forbidden region is refused, at the goal or anywhere on the straight joint-space path to it.

The e-stop is a latch: `trigger()` from any thread (a physical button's callback, `Robot.stop_all()`), or an input
polled every tick; the robot stops every motion and speech on the tick it sees it (`Robot.stop_all()` at once),
publishes one `estop` event, and refuses every new motion and utterance until the robot is disconnected (or an
operator calls `reset()`).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.errors import CommandError
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.parts import Side, arm_tool_frame, side_prefix
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M

log = logging.getLogger("nicol.safety")

FENCE_PATH_STEP_RAD = 0.02  # a path is checked at least every this much of its largest joint's travel


class WorkspaceConfig(BaseModel):
    """The fence a commanded hand pose must stay inside (world frame, the table top flush with the robot's base)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    table_top_z_m: float = Field(TABLE_TOP_Z_M, description="height of the table surface [m]")
    table_margin_m: float = Field(0.03, ge=0, le=0.5, description="the hand stays this far above the table [m]")
    frame_x_min_m: float = Field(0.05, description="the hand stays in front of this x, the robot's frame [m]")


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

    @classmethod
    def from_config(cls, side: Side, config: WorkspaceConfig) -> WorkspaceFence:
        return cls(
            side, table_top_z_m=config.table_top_z_m, margin_m=config.table_margin_m, frame_x_min_m=config.frame_x_min_m
        )

    def _violations(self, joints_rad: npt.ArrayLike) -> list[FenceViolation | None]:
        """The first rule each row of joint values breaks (None where it breaks none), in one batch per frame."""
        rows = np.atleast_2d(np.asarray(joints_rad, dtype=float))
        found: list[FenceViolation | None] = [None] * len(rows)
        for chain in self._chains:
            positions = chain.positions(rows)
            for index, (x, y, z) in enumerate(positions.tolist()):
                if found[index] is not None:
                    continue
                if z < self.floor_z_m:
                    rule = f"below the table top + margin ({self.floor_z_m:.3f} m)"
                elif x < self.frame_x_min_m:
                    rule = f"behind the robot's frame (x < {self.frame_x_min_m} m)"
                else:
                    continue
                found[index] = FenceViolation(chain.tip_link, (x, y, z), rule)
        return found

    def violation(self, joints_rad: npt.ArrayLike) -> FenceViolation | None:
        """The first rule a joint vector breaks, or None."""
        return self._violations(joints_rad)[0]

    def entering(self, from_rad: npt.ArrayLike, to_rad: npt.ArrayLike) -> FenceViolation | None:
        """The violation of `to_rad` when `from_rad` is inside the fence (moving back in from outside is allowed)."""
        start, end = self._violations(np.array([from_rad, to_rad], dtype=float))
        return end if start is None else None

    def path_entering(self, start_rad: npt.ArrayLike, waypoints_rad: Sequence[npt.ArrayLike]) -> FenceViolation | None:
        """The first violation on the straight joint-space path from `start_rad` through the waypoints, once the
        path is inside (checked every `FENCE_PATH_STEP_RAD`); None when the whole path keeps to the fence."""
        start = np.asarray(start_rad, dtype=float)
        samples = [start]
        previous = start
        for waypoint in waypoints_rad:
            target = np.asarray(waypoint, dtype=float)
            steps = max(1, math.ceil(float(np.max(np.abs(target - previous), initial=0.0)) / FENCE_PATH_STEP_RAD))
            fractions = np.arange(1, steps + 1)[:, None] / steps
            samples.extend(previous + fractions * (target - previous))
            previous = target
        inside = False
        for found in self._violations(np.array(samples)):
            if found is None:
                inside = True
            elif inside:
                return found
        return None

    def path_refusal(self, start_rad: npt.ArrayLike, waypoints_rad: Sequence[npt.ArrayLike]) -> str | None:
        """Why a command along this path is refused (`<side> arm: workspace fence: ...`), or None."""
        found = self.path_entering(start_rad, waypoints_rad)
        return None if found is None else f"{self.side} arm: {found}"

    def step_refusal(self, from_rad: npt.ArrayLike, to_rad: npt.ArrayLike) -> str | None:
        """Why a control step from `from_rad` to `to_rad` is stopped (the same words as `path_refusal`), or None."""
        found = self.entering(from_rad, to_rad)
        return None if found is None else f"{self.side} arm: {found}"


ButtonPoll = Callable[[], bool]


class EStop:
    """A latching emergency stop: software `trigger()` (thread-safe) and polled inputs such as a physical button.

    `announce()` answers the reason once per engagement, so whoever acts on the stop publishes it exactly once.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reason: str | None = None
        self._announced = False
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

    def refusal(self) -> str | None:
        """Why a new command is refused now (`e-stop: <reason>`), or None while the stop is released."""
        reason = self.reason
        return None if reason is None else f"e-stop: {reason}"

    def trigger(self, reason: str = "software e-stop") -> bool:
        """Latch the stop (True when this call latched it); the control loop acts on it at its next tick."""
        with self._lock:
            if self._reason is not None:
                return False
            self._reason = reason
            self.triggers += 1
        log.warning("e-stop: %s", reason)
        return True

    def announce(self) -> str | None:
        """The reason, the first time it is asked after the stop latched; None after that and while released."""
        with self._lock:
            if self._reason is None or self._announced:
                return None
            self._announced = True
            return self._reason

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
        """Release the latch (an operator's decision); refused while a button is still pressed."""
        with self._lock:
            inputs = list(self._inputs)
        still = [name for name, pressed in inputs if pressed()]
        if still:
            raise CommandError(f"cannot reset the e-stop: {', '.join(still)} still pressed")
        self.release()

    def release(self) -> None:
        """Release the latch without reading the inputs: a new session starts (connect); a pressed button latches
        it again at the next poll."""
        with self._lock:
            self._reason = None
            self._announced = False
