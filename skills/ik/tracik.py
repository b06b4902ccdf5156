"""`trac-ik`: the real TRAC-IK (TRACLabs' C++ solver) through the `pytracik` bindings, on the project's URDF.

TRAC-IK runs KDL's Newton-Raphson with random restarts and an SQP solver (NLopt) side by side in two threads until
one succeeds or its timeout passes; the timeout is the solve's budget. It reads the chain from a URDF string, so the
solver is built from the URDF generated from the kinematics table, from `world` to the arm's tool frame. Its
`epsilon` bounds each twist component; it is tightened below the caller's tolerance so the error norms meet it.
TRAC-IK's bindings take no free axes, so it answers full poses only. Its limits are stored as float32 inside, so
answers are clamped to the table's limits and their errors measured after that.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytracik

from nicol.hardware.model.parts import Side
from nicol.hardware.model.urdf import build_urdf
from nicol.skills.ik.base import IKError, IKResult, IKTarget, WallClock, register_solver, result_from_errors
from nicol.skills.ik.chain import ChainSolver, SolveRequest, unit_quaternion
from nicol.skills.ik.kdl import component_eps

NAME = "trac-ik"
BASE_LINK = "world"


class TracIKSolver(ChainSolver):
    """TRAC-IK's Speed mode. Its random restarts use TRAC-IK's own generator, so answers vary from run to run."""

    name = NAME

    def __init__(self, side: Side, rng: np.random.Generator, clock: WallClock = time.perf_counter) -> None:
        super().__init__(side, rng, clock)
        self._urdf = build_urdf()
        self._solvers: dict[tuple[float, float], object] = {}

    def _solver(self, budget_s: float, eps: float) -> object:
        key = (budget_s, eps)
        solver = self._solvers.get(key)
        if solver is None:
            solver = pytracik.TRAC_IK(
                BASE_LINK, self.chain.tool_frame, self._urdf, budget_s, eps, pytracik.SolveType.Speed
            )
            if pytracik.get_num_joints(solver) != self.chain.dof:
                raise IKError(f"TRAC-IK found {pytracik.get_num_joints(solver)} joints to {self.chain.tool_frame}")
            pytracik.set_joint_limits(solver, list(self.chain.lower_rad), list(self.chain.upper_rad))
            self._solvers[key] = solver
        return solver

    def _check_target(self, target: IKTarget) -> None:
        if target.orientation_xyzw is None:
            raise IKError("trac-ik solves full poses only: give the target an orientation")

    def _search(self, request: SolveRequest) -> IKResult:
        target, goal, tolerance, seed_rad, budget_s = request
        solver = self._solver(budget_s, component_eps(tolerance))
        seed = self.chain.start_joints(seed_rad, self.rng)
        assert target.orientation_xyzw is not None  # `_check_target` refused a position-only target
        qx, qy, qz, qw = (float(value) for value in unit_quaternion(target.orientation_xyzw))
        x, y, z = target.position_m
        start = self.clock()
        answer = np.asarray(pytracik.ik(solver, seed, x, y, z, qx, qy, qz, qw), dtype=float)
        elapsed = self.clock() - start
        if answer[0] < 0:
            return IKResult(None, False, math.inf, math.inf, 1, elapsed, NAME)
        joints = self.chain.clip(answer[1:])
        errors = goal.errors(*self.chain.pose(joints))
        reached = goal.meets(*errors, tolerance)
        return result_from_errors(joints if reached else None, reached, errors, 1, elapsed, NAME)


register_solver(NAME, lambda side, rng, clock: TracIKSolver(side, rng, clock=clock))
