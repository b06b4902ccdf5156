"""Gaze: turn the head so that its gaze ray (head_tool0 -> head_tool1) passes through a world point.

The solver works on the head chain of the kinematics table (`ChainFK`), so the ray's origin moving with the yaw and
pitch joints is part of the model rather than an approximation. An aim guess from the geometry is refined by
Newton's method on the target's two angles in the gaze frame (horizontal and vertical off-axis angle), which are
zero exactly when the ray passes through the point. A point the head cannot face is aimed at as closely as the
joint limits allow (projected Gauss-Newton) and the solution says so, with how far off the gaze remains.

`look_at` turns once and finishes; `follow` re-aims every tick at a moving target until cancelled, with a small
dead band so a target that only jitters does not make the head jitter too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field
from scipy import optimize

from nicol.config.errors import NicolError
from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle, CommandStatus
from nicol.hardware.interfaces import ArmMove, Head, HumanSensor, RobotClock
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.parts import GAZE_FRAMES, HEAD_JOINTS
from nicol.hardware.model.table import KinematicsTable, load_table
from nicol.skills.action import SkillAction

NEWTON_ITERATIONS = 30
NEWTON_TOLERANCE_RAD = 1e-10
FINITE_STEP_RAD = 1e-7
CLAMP_TOLERANCE_RAD = 1e-9
ON_TARGET_RAD = 1e-8  # off-axis angle that counts as on target: 30 nm at 3 m


ON_TARGET_DEG = 2.0  # a followed target counts as reached (for the study log's cue timing) this close [deg]


class GazeError(NicolError):
    """A gaze request that cannot be used (a target that is not a finite 3-D point)."""


class GazeConfig(BaseModel):
    """How the head moves when it looks at things."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    speed_rad_s: float | None = Field(None, gt=0, description="head speed [rad/s]; None: the head's speed cap")
    dead_band_deg: float = Field(0.5, ge=0, le=10, description="follow re-aims only when the aim moves this much")
    lost_timeout_s: float = Field(2.0, gt=0, description="follow fails when its target is unseen this long [s]")


@dataclass(frozen=True)
class GazeSolution:
    """Head angles for a point, and how well the gaze meets it.

    `clamped` names the joints held at a limit (empty when the point is within reach); `error_deg` is the angle
    between the gaze ray and the direction to the point, `miss_m` the point's distance from the ray.
    """

    yaw_rad: float
    pitch_rad: float
    clamped: tuple[str, ...]
    error_deg: float
    miss_m: float
    target_m: tuple[float, float, float]

    @property
    def reachable(self) -> bool:
        return not self.clamped


class GazeSolver:
    """Yaw and pitch that aim the gaze ray through a world point, within the head's joint limits."""

    def __init__(self, table: KinematicsTable | None = None) -> None:
        table = table or load_table()
        self._origin_chain = ChainFK(GAZE_FRAMES[0], table)
        self._through_chain = ChainFK(GAZE_FRAMES[1], table)
        if tuple(self._origin_chain.joint_names) != HEAD_JOINTS:
            raise NicolError(f"the gaze frames should hang on {HEAD_JOINTS}, not {self._origin_chain.joint_names}")
        self.lower_rad, self.upper_rad = self._origin_chain.lower, self._origin_chain.upper
        yaw_pivot = table.joint_by_name[HEAD_JOINTS[0]]
        parent_pose = ChainFK(yaw_pivot.child, table).forward(np.zeros(1))
        self._yaw_pivot_m = parent_pose[:3, 3]

    def ray(self, yaw_rad: float, pitch_rad: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The gaze ray at these angles: origin [m], unit direction, and the gaze frame's rotation (x along the ray)."""
        joints = np.array([yaw_rad, pitch_rad])
        origin_pose = self._origin_chain.forward(joints)
        through = self._through_chain.forward(joints)[:3, 3]
        origin = origin_pose[:3, 3]
        direction = through - origin
        return origin, direction / np.linalg.norm(direction), origin_pose[:3, :3]

    def off_axis(self, yaw_rad: float, pitch_rad: float, target_m: FloatArray) -> FloatArray:
        """The target's horizontal and vertical angle off the gaze ray [rad], seen in the gaze frame."""
        origin, direction, rotation = self.ray(yaw_rad, pitch_rad)
        side, up = _side_axes(direction, rotation)
        offset = target_m - origin
        ahead = float(offset @ direction)
        return np.array([math.atan2(float(offset @ side), ahead), math.atan2(float(offset @ up), ahead)])

    def miss(self, yaw_rad: float, pitch_rad: float, target_m: npt.ArrayLike) -> tuple[float, float]:
        """How far the gaze ray at these angles is from the point: angle [deg] and distance from the ray [m]."""
        point = _as_point(target_m)
        origin, direction, _ = self.ray(yaw_rad, pitch_rad)
        offset = point - origin
        distance = float(np.linalg.norm(offset))
        if distance == 0.0:
            return 0.0, 0.0
        along = float(offset @ direction)
        angle = math.degrees(math.acos(max(-1.0, min(1.0, along / distance))))
        across = offset - along * direction
        miss_m = float(np.linalg.norm(across)) if along >= 0.0 else distance  # behind: the ray never gets closer
        return angle, miss_m

    def solve(self, target_m: npt.ArrayLike) -> GazeSolution:
        point = _as_point(target_m)
        angles = self._newton(self._guess(point), point)
        inside = bool(np.all(angles >= self.lower_rad) and np.all(angles <= self.upper_rad))
        if not inside or float(np.max(np.abs(self.off_axis(angles[0], angles[1], point)))) > ON_TARGET_RAD:
            angles = self._closest_within_limits(point, angles)
        clamped = tuple(
            name
            for name, value, low, high in zip(HEAD_JOINTS, angles, self.lower_rad, self.upper_rad, strict=True)
            if value <= low + CLAMP_TOLERANCE_RAD or value >= high - CLAMP_TOLERANCE_RAD
        )
        error_deg, miss_m = self.miss(angles[0], angles[1], point)
        if clamped and math.radians(error_deg) < 10 * ON_TARGET_RAD:
            clamped = ()  # exactly at a limit and still on target: nothing was given up
        x, y, z = (float(value) for value in point)
        return GazeSolution(float(angles[0]), float(angles[1]), clamped, error_deg, miss_m, (x, y, z))

    def _newton(self, start: FloatArray, point: FloatArray) -> FloatArray:
        """Newton's method on the two off-axis angles, ignoring the limits (the caller checks them)."""
        angles = start.copy()
        for _ in range(NEWTON_ITERATIONS):
            residual = self.off_axis(angles[0], angles[1], point)
            step = -np.linalg.lstsq(self._jacobian(angles, point, residual), residual, rcond=None)[0]
            angles = angles + np.clip(step, -0.5, 0.5)  # a bounded step keeps a far guess from overshooting
            if float(np.max(np.abs(step))) < NEWTON_TOLERANCE_RAD:
                break
        return angles

    def _closest_within_limits(self, point: FloatArray, newton: FloatArray) -> FloatArray:
        """The angles within the limits whose gaze ray makes the smallest angle with the direction to the point."""

        def cost(angles: FloatArray) -> float:
            origin, direction, _ = self.ray(float(angles[0]), float(angles[1]))
            offset = point - origin
            return 1.0 - float(offset @ direction) / max(float(np.linalg.norm(offset)), 1e-12)

        bounds = list(zip(self.lower_rad.tolist(), self.upper_rad.tolist(), strict=True))
        starts = [
            np.clip(newton, self.lower_rad, self.upper_rad),
            np.clip(self._guess(point), self.lower_rad, self.upper_rad),
        ]
        best: FloatArray | None = None
        best_cost = math.inf
        for start in starts:
            found = optimize.minimize(
                cost, start, method="L-BFGS-B", bounds=bounds, options={"ftol": 1e-15, "gtol": 1e-12}
            )
            angles = np.clip(np.asarray(found.x, dtype=float), self.lower_rad, self.upper_rad)
            if cost(angles) < best_cost:
                best, best_cost = angles, cost(angles)
        assert best is not None
        return best

    def _guess(self, point: FloatArray) -> FloatArray:
        """Yaw from the yaw pivot, pitch from the ray origin at that yaw: close enough for Newton to converge."""
        offset = point - self._yaw_pivot_m
        yaw = math.atan2(float(offset[1]), float(offset[0]))
        origin, _, _ = self.ray(float(np.clip(yaw, self.lower_rad[0], self.upper_rad[0])), 0.0)
        seen = point - origin
        pitch = -math.atan2(float(seen[2]), math.hypot(float(seen[0]), float(seen[1])))
        return np.array([yaw, pitch])

    def _jacobian(self, angles: FloatArray, point: FloatArray, residual: FloatArray) -> FloatArray:
        columns = []
        for index in range(2):
            nudged = angles.copy()
            nudged[index] += FINITE_STEP_RAD
            columns.append((self.off_axis(nudged[0], nudged[1], point) - residual) / FINITE_STEP_RAD)
        return np.column_stack(columns)


def _side_axes(direction: FloatArray, rotation: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit axes across the ray, taken from the gaze frame (its y to the left, its z up)."""
    side = rotation[:, 1] - (rotation[:, 1] @ direction) * direction
    side /= np.linalg.norm(side)
    up: FloatArray = np.cross(direction, side).astype(float)
    return side, up


def _as_point(target_m: npt.ArrayLike) -> FloatArray:
    try:
        point = np.asarray(target_m, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        point = np.full(1, np.nan)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise GazeError(f"a gaze target must be a finite x, y, z point in metres, got {target_m!r}")
    return point


# --- what to look at -----------------------------------------------------------------------------------------------
class GazeTarget(Protocol):
    """Something to look at: where it is now [m, world], or None while it is not seen."""

    name: str

    def locate(self) -> FloatArray | None: ...


class PointTarget:
    """A fixed point: an object, the handover spot."""

    def __init__(self, position_m: npt.ArrayLike, name: str = "point") -> None:
        self.position_m = _as_point(position_m)
        self.name = name

    def locate(self) -> FloatArray | None:
        return self.position_m.copy()


class PersonFaceTarget:
    """The person's face, as the human sensor sees it."""

    name = "the person's face"

    def __init__(self, sensor: HumanSensor) -> None:
        self.sensor = sensor

    def locate(self) -> FloatArray | None:
        face = self.sensor.sense().face_position_m
        return None if face is None else np.asarray(face, dtype=float)


class PersonHandTarget:
    """One of the person's hands, as the human sensor sees it."""

    def __init__(self, sensor: HumanSensor, hand: str = "right") -> None:
        self.sensor = sensor
        self.hand = hand
        self.name = f"the person's {hand} hand"

    def locate(self) -> FloatArray | None:
        found = self.sensor.sense().hand_positions_m.get(self.hand)
        return None if found is None else np.asarray(found, dtype=float)


def as_target(target: GazeTarget | npt.ArrayLike) -> GazeTarget:
    """A target as given, or a fixed point from x, y, z."""
    if hasattr(target, "locate"):
        return cast(GazeTarget, target)
    return PointTarget(target)


# --- the skills ----------------------------------------------------------------------------------------------------
class LookAtAction(SkillAction[GazeSolution]):
    """Turn the head once toward a target; succeeds when the head arrives, with the solution as its value.

    `achieved_error_deg` is how far the measured gaze is off the target on arrival (the servo stops within its
    arrival tolerance); the solution's own `error_deg` is the best the joint limits allow.
    """

    def __init__(self, head: Head, target: GazeTarget, solver: GazeSolver, config: GazeConfig) -> None:
        super().__init__(f"look at {target.name}")
        self.head = head
        self.solver = solver
        self.solution: GazeSolution | None = None
        self.achieved_error_deg = math.nan
        self._handle: CommandHandle[ArmMove] | None = None
        point = target.locate()
        if point is None:
            self._fail(f"cannot see {target.name}")
            return
        solution = solver.solve(point)
        self.solution = solution
        self._handle = head.move_to(solution.yaw_rad, solution.pitch_rad, config.speed_rad_s)
        self._step()

    def _step(self) -> None:
        handle = self._handle
        if handle is None:
            return
        self._set_progress(handle.progress)
        if handle.succeeded:
            solution = self.solution
            assert solution is not None
            yaw, pitch = (float(value) for value in self.head.read())
            self.achieved_error_deg = self.solver.miss(yaw, pitch, solution.target_m)[0]
            self._succeed(solution)
        elif handle.done:
            self._fail(f"the head did not get there: {handle.reason}")

    def _on_cancel(self) -> None:
        if self._handle is not None:
            self._handle.cancel(self._reason)


class FollowAction(SkillAction[GazeSolution]):
    """Keep the gaze on a moving target, re-aiming every tick, until cancelled (or the target is lost too long).

    `error_deg` is how far the head's measured gaze is off the target at the last tick.
    """

    def __init__(
        self, head: Head, target: GazeTarget, solver: GazeSolver, config: GazeConfig, clock: RobotClock
    ) -> None:
        super().__init__(f"follow {target.name}")
        self.head = head
        self.target = target
        self.solver = solver
        self.config = config
        self.clock = clock
        self.solution: GazeSolution | None = None
        self.error_deg = math.nan
        self.on_target = False  # the measured gaze came within ON_TARGET_DEG of the target at least once
        self.re_aims = 0
        self._aim: tuple[float, float] | None = None
        self._last_seen_s = clock.now_s()
        self._handle: CommandHandle[ArmMove] | None = None
        self._step()

    def _step(self) -> None:
        point = self.target.locate()
        now_s = self.clock.now_s()
        if point is None:
            if now_s - self._last_seen_s > self.config.lost_timeout_s:
                self.head.stop()
                self._fail(f"lost sight of {self.target.name} for more than {self.config.lost_timeout_s} s")
            return
        self._last_seen_s = now_s
        solution = self.solver.solve(point)
        self.solution = solution
        dead_band_rad = math.radians(self.config.dead_band_deg)
        aim = (solution.yaw_rad, solution.pitch_rad)
        if self._aim is None or max(abs(aim[0] - self._aim[0]), abs(aim[1] - self._aim[1])) > dead_band_rad:
            self._handle = self.head.move_to(aim[0], aim[1], self.config.speed_rad_s)
            self._aim = aim
            self.re_aims += 1
        yaw, pitch = (float(value) for value in self.head.read())
        self.error_deg = self.solver.miss(yaw, pitch, point)[0]
        if self.error_deg <= max(ON_TARGET_DEG, solution.error_deg + ON_TARGET_DEG):
            self.on_target = True
        if self._handle is not None and self._handle.status is CommandStatus.FAILED:
            self._fail(f"the head could not follow: {self._handle.reason}")

    @property
    def started(self) -> bool:
        return self.on_target or (self._handle is not None and (self._handle.progress > 0 or self._handle.succeeded))

    @property
    def arrived(self) -> bool:
        return self.on_target

    def _on_cancel(self) -> None:
        self.head.stop()


def look_at(
    head: Head,
    target: GazeTarget | npt.ArrayLike,
    solver: GazeSolver | None = None,
    config: GazeConfig | None = None,
) -> SkillAction[GazeSolution]:
    """Turn the head toward a target (a point or a `GazeTarget`); the value says if a limit stopped it short."""
    return LookAtAction(head, as_target(target), solver or GazeSolver(), config or GazeConfig())


def follow(
    head: Head,
    target: GazeTarget | npt.ArrayLike,
    clock: RobotClock,
    solver: GazeSolver | None = None,
    config: GazeConfig | None = None,
) -> SkillAction[GazeSolution]:
    """Keep looking at a target as it moves, tick by tick, until cancelled."""
    return FollowAction(head, as_target(target), solver or GazeSolver(), config or GazeConfig(), clock)
