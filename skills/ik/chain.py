"""One arm's chain for the solvers: fast single-pose FK with analytic Jacobians, pose errors and target checks.

Solvers call forward kinematics thousands of times per solve; placo's full-robot update costs far more than the
eight joints of one arm need. `ArmChain` composes the arm's fixed transforms once from the kinematics table (the
same table placo and `ChainFK` use), so one pose with its 6 x 8 Jacobian is a few dozen small numpy products.
"""

from __future__ import annotations

import abc
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, NamedTuple, TypeVar

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.batch_fk import ChainFK, origin_transform
from nicol.hardware.model.parts import Side, arm_joint_names, arm_tool_frame
from nicol.hardware.model.table import load_table
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M as TABLE_TOP_Z_M  # a tool-frame target below it is refused
from nicol.skills.ik.base import STRICT, IKError, IKResult, IKSolver, IKTarget, IKTolerance, result_from_errors
from nicol.skills.ik.reach import ReachBound, reach_bound

ConfigT = TypeVar("ConfigT")

MAX_TARGET_DISTANCE_M = 10.0  # per coordinate


class TargetRefusedError(IKError):
    """A target no arm may be sent to (under the table, not finite, a bad quaternion); the message says why."""


def _skew(vector: FloatArray) -> FloatArray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class ArmChain:
    """Joints 1..8 of one arm from the world frame to its tool frame, with the table's hard joint limits.

    With `active_joints` < 8 only the first joints move and the rest are held at 0 (the paper's 6- and 7-joint
    experiments): their limits become [0, 0].
    """

    def __init__(self, side: Side, active_joints: int = 8) -> None:
        table = load_table()
        self.side: Side = side
        self.tool_frame = arm_tool_frame(side)
        self.batch = ChainFK(self.tool_frame, table)
        if self.batch.joint_names != arm_joint_names(side):
            raise IKError(f"the chain to {self.tool_frame} moves {self.batch.joint_names}, not the arm's 8 joints")
        self.joint_names = list(self.batch.joint_names)
        self.lower_rad, self.upper_rad = self.batch.lower.copy(), self.batch.upper.copy()
        self.dof = len(self.joint_names)
        if not 1 <= active_joints <= self.dof:
            raise IKError(f"active_joints must be 1..{self.dof}, got {active_joints}")
        self.active_joints = active_joints
        self.lower_rad[active_joints:] = 0.0
        self.upper_rad[active_joints:] = 0.0
        # Per joint: the fixed rotation and offset before it, and its unit axis (skew form for Rodrigues).
        self._fixed_rotations: list[FloatArray] = []
        self._fixed_offsets: list[FloatArray] = []
        self._fixed_axes: list[FloatArray] = []  # each joint's axis in the frame before its fixed transform
        # The fixed rotation times each Rodrigues term: F R(q) = F + sin q (F K) + (1 - cos q) (F K^2).
        self._fixed_skews: list[FloatArray] = []
        self._fixed_skews2: list[FloatArray] = []
        pending = np.eye(4)
        for joint in table.chain(table.root_link, self.tool_frame):
            pending = pending @ origin_transform(joint.xyz_m, joint.rpy_rad)
            if joint.is_revolute:
                assert joint.axis is not None
                axis = np.asarray(joint.axis, dtype=float) / np.linalg.norm(joint.axis)
                self._fixed_rotations.append(pending[:3, :3].copy())
                self._fixed_offsets.append(pending[:3, 3].copy())
                self._fixed_axes.append(pending[:3, :3] @ axis)
                skew = _skew(axis)
                self._fixed_skews.append(pending[:3, :3] @ skew)
                self._fixed_skews2.append(pending[:3, :3] @ skew @ skew)
                pending = np.eye(4)
        self._tip_rotation = pending[:3, :3].copy()
        self._tip_offset = pending[:3, 3].copy()
        self._kernel_arrays = (
            np.ascontiguousarray(self._fixed_rotations),
            np.ascontiguousarray(self._fixed_offsets),
            np.ascontiguousarray(self._fixed_axes),
            np.ascontiguousarray(self._fixed_skews),
            np.ascontiguousarray(self._fixed_skews2),
            np.ascontiguousarray(np.vstack([self._tip_rotation, self._tip_offset])),
        )

    def kernel_arrays(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """The chain for compiled kernels (`dls.py`): per joint the fixed rotation (dof, 3, 3), offset (dof, 3),
        axis (dof, 3) and Rodrigues terms F K, F K^2 (dof, 3, 3); then the tip as 4 x 3 (rotation rows, offset)."""
        return self._kernel_arrays

    def _fixed_then_joint(self, index: int, angle_rad: float) -> FloatArray:
        """The fixed rotation before joint `index` times the joint's own rotation, in one sum."""
        product: FloatArray = (
            self._fixed_rotations[index]
            + math.sin(angle_rad) * self._fixed_skews[index]
            + (1.0 - math.cos(angle_rad)) * self._fixed_skews2[index]
        )
        return product

    def pose(self, joints_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(position [m], rotation matrix) of the tool frame in the world."""
        rotation, position = np.eye(3), np.zeros(3)
        for index in range(self.dof):
            position = position + rotation @ self._fixed_offsets[index]
            rotation = rotation @ self._fixed_then_joint(index, float(joints_rad[index]))
        return position + rotation @ self._tip_offset, rotation @ self._tip_rotation

    def pose_and_jacobian(self, joints_rad: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Tool position, rotation and the 6 x dof world Jacobian (linear rows, then angular) at `joints_rad`."""
        rotation, position = np.eye(3), np.zeros(3)
        axes_world = np.empty((self.dof, 3))
        origins = np.empty((self.dof, 3))
        for index in range(self.dof):
            position = position + rotation @ self._fixed_offsets[index]
            axes_world[index] = rotation @ self._fixed_axes[index]
            origins[index] = position
            rotation = rotation @ self._fixed_then_joint(index, float(joints_rad[index]))
        tip = position + rotation @ self._tip_offset
        jacobian = np.empty((6, self.dof))
        lever = tip - origins  # np.cross costs more than the arithmetic on these small arrays
        jacobian[0] = axes_world[:, 1] * lever[:, 2] - axes_world[:, 2] * lever[:, 1]
        jacobian[1] = axes_world[:, 2] * lever[:, 0] - axes_world[:, 0] * lever[:, 2]
        jacobian[2] = axes_world[:, 0] * lever[:, 1] - axes_world[:, 1] * lever[:, 0]
        jacobian[3:] = axes_world.T
        return tip, rotation @ self._tip_rotation, jacobian

    def clip(self, joints_rad: npt.ArrayLike) -> FloatArray:
        """Joint values forced into the hard limits."""
        clipped: FloatArray = np.clip(np.asarray(joints_rad, dtype=float), self.lower_rad, self.upper_rad)
        return clipped

    def random_joints(self, rng: np.random.Generator, count: int | None = None) -> FloatArray:
        """Uniform joint values within the limits: one vector, or `count` rows."""
        shape = (self.dof,) if count is None else (count, self.dof)
        joints: FloatArray = rng.uniform(self.lower_rad, self.upper_rad, size=shape)
        return joints

    def start_joints(self, seed_rad: npt.ArrayLike | None, rng: np.random.Generator) -> FloatArray:
        """Where a solve starts: the caller's seed forced into the limits, or uniform random joints."""
        return self.clip(seed_rad) if seed_rad is not None else self.random_joints(rng)


@functools.cache
def arm_reach(side: Side) -> ReachBound:
    """How far the arm reaches (`reach.py`), from its chain with all 8 joints (fewer reach no farther); computed
    once per process."""
    return reach_bound(side, ArmChain(side).kernel_arrays())


class Goal:
    """A checked target in the solver's terms: position, rotation matrix (None for position-only)."""

    def __init__(self, chain: ArmChain, target: IKTarget) -> None:
        check_target(chain, target)
        self.position_m = np.asarray(target.position_m, dtype=float)
        self.rotation: FloatArray | None = None
        if target.orientation_xyzw is not None:
            self.rotation = Rotation.from_quat(unit_quaternion(target.orientation_xyzw)).as_matrix()

    @property
    def full_pose(self) -> bool:
        return self.rotation is not None

    def errors(self, position_m: FloatArray, rotation: FloatArray) -> tuple[float, float]:
        """Position error [m] and orientation error [rad] (the angle of the rotation between pose and goal)."""
        position_error = float(np.linalg.norm(position_m - self.position_m))
        if self.rotation is None:
            return position_error, 0.0
        return position_error, rotation_angle_rad(self.rotation.T @ rotation)

    def batch_errors(self, poses: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Position [m] and orientation [rad] errors of (N, 4, 4) poses."""
        position_errors: FloatArray = np.linalg.norm(poses[:, :3, 3] - self.position_m, axis=1)
        if self.rotation is None:
            return position_errors, np.zeros(len(poses))
        traces = np.einsum("ij,nij->n", self.rotation, poses[:, :3, :3])
        angles: FloatArray = np.arccos(np.clip((traces - 1.0) / 2.0, -1.0, 1.0))
        return position_errors, angles

    def meets(self, position_error_m: float, orientation_error_rad: float, tolerance: IKTolerance) -> bool:
        return position_error_m <= tolerance.position_m and (
            self.rotation is None or math.degrees(orientation_error_rad) <= tolerance.orientation_deg
        )


class ChainSolver(IKSolver):
    """A solver on one arm's `ArmChain`; the generator and the clock are injected so a seed gives the same run."""

    def __init__(
        self,
        side: Side,
        rng: np.random.Generator,
        clock: Callable[[], float] = time.perf_counter,
        active_joints: int = 8,
    ) -> None:
        self.side: Side = side
        self.rng = rng
        self.clock = clock
        self.chain = ArmChain(side, active_joints)

    def solve(
        self,
        target: IKTarget,
        seed_rad: npt.ArrayLike | None = None,
        budget_s: float = 1.0,
        tolerance: IKTolerance | None = None,
    ) -> IKResult:
        """The opening every chain solver shares (the target checked for this arm, the tolerance: strict when
        None; a target beyond the arm's reach answered not reached at once), then the solver's own search.

        A solver asked for the closest pose (`answers_closest`) searches even then: the caller wants that pose.
        """
        goal, wanted = solve_goal(self.chain, target, tolerance)
        self._check_target(target)
        if not self.answers_closest:
            reach = arm_reach(self.side)
            why = reach.out_of_reach(goal.position_m, goal.rotation, wanted)
            if why is not None:  # no search step taken: the budget's clock is not read either
                floor_m = reach.position_error_floor_m(goal.position_m)
                orientation_deg = 0.0 if goal.rotation is None else math.inf  # unknown: never searched for
                return IKResult(None, False, floor_m, orientation_deg, 0, 0.0, self.name, out_of_reach=why)
        return self._search(SolveRequest(target, goal, wanted, seed_rad, budget_s))

    @property
    def answers_closest(self) -> bool:
        """Whether a solve that misses still answers the closest pose it found (then it always searches)."""
        return False

    def _check_target(self, target: IKTarget) -> None:
        """Raise IKError for a target this solver cannot take at all, before the reach bound would answer it."""

    @abc.abstractmethod
    def _search(self, request: SolveRequest) -> IKResult:
        """Search up to `request.budget_s` for joints reaching `request.goal`, near `request.seed_rad` when given."""


class ConfiguredSolver(ChainSolver, Generic[ConfigT]):
    """A chain solver with settings (`config_type()` when none are given); `_prepare` sets up what else it needs."""

    config_type: type[ConfigT]

    def __init__(
        self,
        side: Side,
        rng: np.random.Generator,
        config: ConfigT | None = None,
        clock: Callable[[], float] = time.perf_counter,
        active_joints: int = 8,
    ) -> None:
        super().__init__(side, rng, clock, active_joints)
        self.config: ConfigT = config or self.config_type()
        self._prepare()

    def _prepare(self) -> None:
        """Once the chain and the settings are there: what the solver keeps beside them."""


class SolveRequest(NamedTuple):
    """One solve as a chain solver's search receives it: the target, its checked goal, the tolerance to meet."""

    target: IKTarget
    goal: Goal
    tolerance: IKTolerance
    seed_rad: npt.ArrayLike | None
    budget_s: float


def solve_goal(chain: ArmChain, target: IKTarget, tolerance: IKTolerance | None) -> tuple[Goal, IKTolerance]:
    """What every solve starts from: the checked goal and the tolerance (TRAC-IK's strict 1e-5 when None)."""
    if target.side != chain.side:
        raise IKError(f"this solver is for the {chain.side} arm, the target is for the {target.side} arm")
    return Goal(chain, target), tolerance or STRICT


@dataclass
class RestartSearch:
    """The bookkeeping of a solve that restarts from random joints until the tolerance is met or the budget ends.

    `check` measures each candidate and keeps the closest, so a solve that runs out of time still reports how near
    it came; results carry the iterations and attempts the solver counted here.
    """

    solver: str
    chain: ArmChain
    goal: Goal
    tolerance: IKTolerance
    clock: Callable[[], float]
    budget_s: float
    started_s: float = field(init=False)
    iterations: int = 0
    attempts: int = 0
    best_errors: tuple[float, float] = (math.inf, math.inf)

    def __post_init__(self) -> None:
        self.started_s = self.clock()

    def check(self, joints_rad: FloatArray) -> IKResult | None:
        """The reached result when `joints_rad` meet the tolerance, else None (after noting how close they came)."""
        errors = self.goal.errors(*self.chain.pose(joints_rad))
        self.best_errors = min(self.best_errors, errors)
        if not self.goal.meets(*errors, self.tolerance):
            return None
        return self._result(joints_rad, True, errors)

    def run(
        self,
        start_rad: FloatArray,
        attempt: Callable[[FloatArray], tuple[FloatArray, int]],
        rng: np.random.Generator,
    ) -> IKResult:
        """`attempt(start) -> (joints, iterations)` from `start_rad`, then from uniform random joints, until one
        meets the tolerance or the budget ends."""
        start = start_rad
        while True:
            self.attempts += 1
            joints, used = attempt(start)
            self.iterations += used
            reached = self.check(joints)
            if reached is not None:
                return reached
            if self.out_of_time():
                return self.missed()
            start = self.chain.random_joints(rng)

    def out_of_time(self) -> bool:
        return self.clock() - self.started_s >= self.budget_s

    def missed(self) -> IKResult:
        """The result of a solve whose budget ended: no joints, the closest errors seen."""
        return self._result(None, False, self.best_errors)

    def _result(self, joints_rad: FloatArray | None, reached: bool, errors: tuple[float, float]) -> IKResult:
        elapsed_s = self.clock() - self.started_s
        notes = {"attempts": float(self.attempts)}
        return result_from_errors(joints_rad, reached, errors, self.iterations, elapsed_s, self.solver, notes)


def rotation_angle_rad(relative: FloatArray) -> float:
    """Angle of a rotation matrix; the trace form loses precision near zero, so small angles use the skew part."""
    skew = np.array([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0], relative[1, 0] - relative[0, 1]])
    sin_angle = 0.5 * float(np.linalg.norm(skew))
    cos_angle = 0.5 * (float(np.trace(relative)) - 1.0)
    return math.atan2(sin_angle, cos_angle)


def unit_quaternion(xyzw: tuple[float, float, float, float]) -> FloatArray:
    """The quaternion scaled to unit length without overflow (1e308 components) or underflow on the way."""
    quaternion = np.asarray(xyzw, dtype=float)
    scaled = quaternion / np.max(np.abs(quaternion))
    unit: FloatArray = scaled / np.linalg.norm(scaled)
    return unit


def check_target(chain: ArmChain, target: IKTarget) -> None:
    """Refuse targets no solve should start on: non-finite values, a zero quaternion, a point under the table or
    with a coordinate beyond `MAX_TARGET_DISTANCE_M` (a unit mistake: no arm reaches a tenth of that)."""
    position = np.asarray(target.position_m, dtype=float)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise TargetRefusedError(f"target position must be 3 finite numbers [m], got {target.position_m!r}")
    if target.orientation_xyzw is not None:
        quaternion = np.asarray(target.orientation_xyzw, dtype=float)
        if quaternion.shape != (4,) or not np.all(np.isfinite(quaternion)) or np.max(np.abs(quaternion)) < 1e-9:
            raise TargetRefusedError(
                f"target orientation must be a non-zero quaternion [qx, qy, qz, qw], got {target.orientation_xyzw!r}"
            )
    if np.max(np.abs(position)) > MAX_TARGET_DISTANCE_M:
        raise TargetRefusedError(
            f"target position {_short(position)} m has a coordinate beyond +-{MAX_TARGET_DISTANCE_M:g} m (no arm "
            "reaches a tenth of that): a unit mistake?"
        )
    if position[2] < TABLE_TOP_Z_M:
        raise TargetRefusedError(
            f"target z {position[2]:.3f} m is under the table top (z {TABLE_TOP_Z_M:.2f} m): {chain.tool_frame} "
            "may not go there"
        )


def _short(values: FloatArray) -> str:
    return "[" + ", ".join(f"{value:.4g}" for value in values) + "]"
