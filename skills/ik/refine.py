"""Local refinement shared by the solvers: SLSQP within the joint bounds on a smooth pose error, analytic gradient.

The genetic fitness, (1 - w) sqrt(d) + w angle, has an unbounded gradient at the goal, so gradient steps work on a
smooth error with the same minimum instead: squared position error plus a weighted (3 - trace(R_goal^T R)), which
is 2 (1 - cos angle) ~ angle^2. Both terms have exact gradients from the chain's Jacobian: d trace / dq_i is the
world joint axis dotted with the skew part of R R_goal^T. The objective raises `_ReachedError` as soon as the pose meets
the tolerance, so a solve stops at the accuracy goal instead of polishing further.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import Bounds, minimize

from nicol.hardware.arrays import FloatArray
from nicol.skills.ik.base import IKTolerance
from nicol.skills.ik.chain import ArmChain, Goal

# Weight of (3 - trace) against squared metres: one radian of orientation counts like 10 cm of position.
ORIENTATION_WEIGHT_M2 = 0.01
# The error is scaled so the strict tolerance (1e-5 m) is still well above SLSQP's precision goal.
ERROR_SCALE = 1e4
SLSQP_FTOL = 1e-16


class _ReachedError(Exception):
    """Raised inside the objective to stop SLSQP at the first evaluation that meets the tolerance."""

    def __init__(self, joints_rad: FloatArray) -> None:
        super().__init__()
        self.joints_rad = joints_rad


class _OutOfTimeError(Exception):
    """Raised inside the objective when the solve's deadline has passed, so a refinement cannot overrun it."""


class PoseObjective:
    """Smooth pose error with its gradient, evaluated once per joint vector (SLSQP asks for f and grad apart)."""

    def __init__(
        self,
        chain: ArmChain,
        goal: Goal,
        tolerance: IKTolerance,
        deadline_s: float = math.inf,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.chain = chain
        self.deadline_s = deadline_s
        self.clock = clock
        self.goal = goal
        self.tolerance = tolerance
        self.evaluations = 0
        self._last_x: FloatArray | None = None
        self._last: tuple[float, FloatArray] = (0.0, np.zeros(chain.dof))
        self.best_joints_rad: FloatArray | None = None
        self.best_errors: tuple[float, float] = (math.inf, math.inf)
        self._best_value = math.inf

    def _evaluate(self, requested: FloatArray) -> tuple[float, FloatArray]:
        if self._last_x is not None and np.array_equal(requested, self._last_x):
            return self._last
        self.evaluations += 1
        x = self.chain.clip(requested)  # SLSQP may step a hair past a bound; the limits are hard
        position, rotation, jacobian = self.chain.pose_and_jacobian(x)
        delta = position - self.goal.position_m
        value = float(delta @ delta)
        gradient = 2.0 * (jacobian[:3].T @ delta)
        if self.goal.rotation is not None:
            mixed = rotation @ self.goal.rotation.T
            trace = float(np.trace(mixed))
            skew = np.array([mixed[1, 2] - mixed[2, 1], mixed[2, 0] - mixed[0, 2], mixed[0, 1] - mixed[1, 0]])
            value += ORIENTATION_WEIGHT_M2 * (3.0 - trace)
            gradient -= ORIENTATION_WEIGHT_M2 * (jacobian[3:].T @ skew)
        self._last_x = requested.copy()
        self._last = (value * ERROR_SCALE, gradient * ERROR_SCALE)
        if value < self._best_value:
            self._best_value = value
            self.best_joints_rad = x.copy()
            self.best_errors = self.goal.errors(position, rotation)
            if self.goal.meets(*self.best_errors, self.tolerance):
                raise _ReachedError(x.copy())
        if self.clock() >= self.deadline_s:
            raise _OutOfTimeError
        return self._last

    def value(self, x: FloatArray) -> float:
        return self._evaluate(x)[0]

    def gradient(self, x: FloatArray) -> FloatArray:
        return self._evaluate(x)[1]


def refine_slsqp(
    chain: ArmChain,
    goal: Goal,
    start_rad: FloatArray,
    tolerance: IKTolerance,
    max_iterations: int,
    deadline_s: float = math.inf,
    clock: Callable[[], float] = time.perf_counter,
) -> tuple[FloatArray, tuple[float, float], int]:
    """SLSQP from `start_rad` within the joint bounds: (joints, (position error m, angle rad), evaluations)."""
    objective = PoseObjective(chain, goal, tolerance, deadline_s, clock)
    start = chain.clip(start_rad)
    try:
        minimize(
            objective.value,
            start,
            jac=objective.gradient,
            method="SLSQP",
            bounds=Bounds(chain.lower_rad, chain.upper_rad),
            options={"maxiter": max_iterations, "ftol": SLSQP_FTOL},
        )
    except _ReachedError as reached:
        return reached.joints_rad, objective.best_errors, objective.evaluations
    except _OutOfTimeError:
        pass
    assert objective.best_joints_rad is not None
    return objective.best_joints_rad, objective.best_errors, objective.evaluations
