"""Safety in the hardware layer: every command clamped to joint limits and speed caps, the clamp logged.

Backends call `JointGuard.guard_targets` / `guard_speed` / `guard_trajectory` before anything moves and return
what they sent, so a caller can always see what the robot really received. Every change is logged and told to the
guard's `on_clip` (the backends publish it as a `clipped` event: the part, and what was asked vs sent).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import CommandError

log = logging.getLogger("nicol.safety")
ClipReport = Callable[[str, str], None]  # (part, what was asked vs what was sent)


class SpeedCaps(BaseModel):
    """Speed caps per part; the defaults are conservative, for working beside people."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    arm_speed_rad_s: float = Field(0.6, gt=0, le=6.5, description="fastest any arm joint may turn [rad/s]")
    hand_speed_rad_s: float = Field(3.0, gt=0, le=10.0, description="fastest a finger DoF may move [rad/s]")
    head_speed_rad_s: float = Field(1.2, gt=0, le=6.5, description="fastest the head may turn [rad/s]")


@dataclass(frozen=True)
class GuardedTargets:
    """Targets after the guard: what is really sent, and which joints were clamped."""

    targets_rad: FloatArray
    clamped_joints: tuple[str, ...]


@dataclass(frozen=True)
class JointTrajectory:
    """Waypoints in time: `times_s` strictly increasing from >= 0, `positions_rad` one row per waypoint."""

    times_s: FloatArray
    positions_rad: FloatArray

    def __post_init__(self) -> None:
        times = np.asarray(self.times_s, dtype=float)
        positions = np.atleast_2d(np.asarray(self.positions_rad, dtype=float))
        if times.ndim != 1 or len(times) != len(positions) or len(times) == 0:
            raise CommandError("a trajectory needs one time per waypoint and at least one waypoint")
        if times[0] < 0 or np.any(np.diff(times) <= 0):
            raise CommandError("trajectory times must start at >= 0 s and strictly increase")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "positions_rad", positions)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def sample(self, time_s: float) -> FloatArray:
        """Joint positions at `time_s` by linear interpolation (held at the ends)."""
        columns = [
            np.interp(time_s, self.times_s, self.positions_rad[:, j]) for j in range(self.positions_rad.shape[1])
        ]
        return np.array(columns)


def target_vector(
    part: str, names: Sequence[str], targets: npt.ArrayLike | Mapping[str, float], current_rad: FloatArray
) -> FloatArray:
    """Targets by order, or by name over `current_rad` (a DoF left out stays put); an unknown name is refused."""
    if not isinstance(targets, Mapping):
        return np.asarray(targets, dtype=float)
    unknown = sorted(set(targets) - set(names))
    if unknown:
        raise CommandError(f"{part} has no DoF {', '.join(unknown)}; it has {', '.join(names)}")
    vector = np.array(current_rad, dtype=float)
    for index, name in enumerate(names):
        if name in targets:
            vector[index] = float(targets[name])
    return vector


def close_targets(part: str, amount: float, thumb_share: float, open_rad: float, closed_rad: float) -> FloatArray:
    """A hand's DoF `amount` (0..1) of the way from open to closed; the thumb's abduction only `thumb_share` of it."""
    if not 0.0 <= amount <= 1.0:
        raise CommandError(f"{part}: close amount must be within 0..1, got {amount}")
    goal = np.full(5, open_rad + amount * (closed_rad - open_rad))
    goal[0] = open_rad + amount * thumb_share * (closed_rad - open_rad)
    return goal


class JointGuard:
    """Limits and speed cap of one part (an arm, a hand, the head); `on_clip` hears of every change it makes."""

    def __init__(
        self,
        part: str,
        joint_names: Sequence[str],
        lower_rad: FloatArray,
        upper_rad: FloatArray,
        speed_cap_rad_s: float,
        on_clip: ClipReport | None = None,
    ) -> None:
        if speed_cap_rad_s <= 0:
            raise CommandError(f"{part}: the speed cap must be positive, got {speed_cap_rad_s} rad/s")
        self.part = part
        self.joint_names = list(joint_names)
        self.lower_rad = np.asarray(lower_rad, dtype=float)
        self.upper_rad = np.asarray(upper_rad, dtype=float)
        self.speed_cap_rad_s = speed_cap_rad_s
        self.on_clip = on_clip

    def _as_vector(self, values: npt.ArrayLike) -> FloatArray:
        vector = np.asarray(values, dtype=float).reshape(-1)
        if vector.shape != (len(self.joint_names),):
            raise CommandError(f"{self.part} takes {len(self.joint_names)} values, got {vector.size}")
        if not np.all(np.isfinite(vector)):
            bad = [name for name, value in zip(self.joint_names, vector, strict=True) if not np.isfinite(value)]
            raise CommandError(f"{self.part}: non-finite target for {', '.join(bad)}")
        return vector

    def report(self, detail: str) -> None:
        """Log a change safety made to a command (or a refusal) and tell `on_clip`."""
        log.warning("%s: %s", self.part, detail)
        if self.on_clip is not None:
            self.on_clip(self.part, detail)

    def _clamp(self, requested: FloatArray) -> tuple[FloatArray, list[str]]:
        """Targets clipped into the limits, and what was asked and sent for each joint that changed."""
        sent = np.clip(requested, self.lower_rad, self.upper_rad)
        changes = [
            f"{name} target {asked:.4f} rad outside its limits, sent {got:.4f} rad"
            for name, asked, got in zip(self.joint_names, requested, sent, strict=True)
            if asked != got
        ]
        return sent, changes

    def guard_targets(self, targets_rad: npt.ArrayLike) -> GuardedTargets:
        """Clamp targets into the joint limits; log and report every clamped joint."""
        requested = self._as_vector(targets_rad)
        sent, changes = self._clamp(requested)
        if changes:
            self.report("; ".join(changes))
        clamped = tuple(
            name for name, asked, got in zip(self.joint_names, requested, sent, strict=True) if asked != got
        )
        return GuardedTargets(sent, clamped)

    def guard_speed(self, speed_rad_s: float | None) -> float:
        """The speed to use: the request capped at the part's cap (None means the cap); negative is refused."""
        if speed_rad_s is None:
            return self.speed_cap_rad_s
        if not np.isfinite(speed_rad_s) or speed_rad_s <= 0:
            raise CommandError(f"{self.part}: speed must be a positive number of rad/s, got {speed_rad_s}")
        if speed_rad_s > self.speed_cap_rad_s:
            self.report(f"speed {speed_rad_s:.3f} rad/s above the cap, sent {self.speed_cap_rad_s:.3f} rad/s")
            return self.speed_cap_rad_s
        return float(speed_rad_s)

    def guard_trajectory(self, trajectory: JointTrajectory, start_rad: FloatArray) -> JointTrajectory:
        """Clamp every waypoint and stretch any segment (from `start_rad`) that would exceed the speed cap."""
        rows = [self._clamp(self._as_vector(row)) for row in trajectory.positions_rad]
        positions = np.array([sent for sent, _ in rows])
        clamped = sorted({change.split(" ", 1)[0] for _, changes in rows for change in changes})
        previous_position = np.asarray(start_rad, dtype=float)
        previous_time = 0.0
        new_times = []
        stretched = False
        for time_s, row, original_previous in zip(
            trajectory.times_s, positions, [0.0, *trajectory.times_s[:-1]], strict=True
        ):
            segment_s = time_s - original_previous
            needed_s = float(np.max(np.abs(row - previous_position))) / self.speed_cap_rad_s
            if needed_s > segment_s + 1e-12:
                segment_s = needed_s
                stretched = True
            previous_time += max(segment_s, 1e-9)
            new_times.append(previous_time)
            previous_position = row
        changes = []
        if clamped:
            changes.append(f"waypoints of {', '.join(clamped)} clamped into the joint limits")
        if stretched:
            changes.append(
                f"slowed to respect the {self.speed_cap_rad_s:.3f} rad/s cap "
                f"({trajectory.duration_s:.3f} s asked, {previous_time:.3f} s sent)"
            )
        if changes:
            self.report("trajectory: " + "; ".join(changes))
        return JointTrajectory(np.array(new_times), positions)
