"""`kdl`: Newton-Raphson with joint limits after KDL's ChainIkSolverPos_NR_JL, restarted at random like MoveIt.

One attempt is KDL's loop: the twist from the current pose to the goal (KDL::diff: position difference, rotation
vector of R_goal R^T, both in the base frame); stop when every component is within `eps`; otherwise take the joint
step of ChainIkSolverVel_pinv (SVD pseudo-inverse, singular values under 1e-5 dropped) and clamp to the limits.
KDL's defaults as TRAC-IK and MoveIt configure it: eps 1e-5, 100 iterations per attempt. When an attempt ends
without meeting the tolerance, MoveIt's KDL plugin starts again from uniformly random joints until the budget ends.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial.transform import Rotation

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side
from nicol.skills.ik.base import IKResult, IKTolerance, WallClock, register_solver
from nicol.skills.ik.chain import ChainSolver, Goal, RestartSearch, SolveRequest

NAME = "kdl"
KDL_EPS = 1e-5  # per twist component [m, rad]
KDL_MAX_ITERATIONS = 100
PINV_SINGULAR_EPS = 1e-5  # ChainIkSolverVel_pinv's default threshold


def twist_to_goal(goal: Goal, position_m: FloatArray, rotation: FloatArray) -> FloatArray:
    """KDL::diff(current, goal): linear then angular part in the base frame (angular zero for position goals)."""
    twist = np.zeros(6)
    twist[:3] = goal.position_m - position_m
    if goal.rotation is not None:
        twist[3:] = Rotation.from_matrix(goal.rotation @ rotation.T).as_rotvec()
    return twist


def pinv_step(jacobian: FloatArray, twist: FloatArray) -> FloatArray:
    """ChainIkSolverVel_pinv: the least-squares joint step through an SVD with small singular values dropped."""
    u, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
    inverse = np.where(singular > PINV_SINGULAR_EPS, 1.0 / np.maximum(singular, PINV_SINGULAR_EPS), 0.0)
    step: FloatArray = vt.T @ (inverse * (u.T @ twist))
    return step


def component_eps(tolerance: IKTolerance) -> float:
    """KDL's eps bounds each twist component; tighten it so the error norms meet a stricter tolerance too."""
    norm_bound = min(tolerance.position_m, math.radians(tolerance.orientation_deg)) / math.sqrt(3.0)
    return min(KDL_EPS, norm_bound)


class KDLSolver(ChainSolver):
    """KDL's NR_JL with random restarts until the budget; deterministic for the same `rng` seed (budget aside)."""

    name = NAME

    def __init__(
        self,
        side: Side,
        rng: np.random.Generator,
        max_iterations: int = KDL_MAX_ITERATIONS,
        clock: WallClock = time.perf_counter,
    ) -> None:
        super().__init__(side, rng, clock)
        self.max_iterations = max_iterations

    def _attempt(self, goal: Goal, start_rad: FloatArray, eps: float) -> tuple[FloatArray, int]:
        q = self.chain.clip(start_rad)
        rows = slice(0, 6) if goal.full_pose else slice(0, 3)
        for iteration in range(1, self.max_iterations + 1):
            position, rotation, jacobian = self.chain.pose_and_jacobian(q)
            twist = twist_to_goal(goal, position, rotation)
            if np.all(np.abs(twist) <= eps):
                return q, iteration
            q = self.chain.clip(q + pinv_step(jacobian[rows], twist[rows]))
        return q, self.max_iterations

    def _search(self, request: SolveRequest) -> IKResult:
        _, goal, tolerance, seed_rad, budget_s = request
        eps = component_eps(tolerance)
        search = RestartSearch(NAME, self.chain, goal, tolerance, self.clock, budget_s)
        return search.run(
            self.chain.start_joints(seed_rad, self.rng), lambda start: self._attempt(goal, start, eps), self.rng
        )


register_solver(NAME, lambda side, rng, clock: KDLSolver(side, rng, clock=clock))
