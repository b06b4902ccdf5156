"""`pybullet`: `calculateInverseKinematics` on the project's URDF, what most simulation users reach for.

The solver owns a DIRECT client with the whole robot loaded as a fixed base. One attempt sets the arm to its start,
asks pybullet for a solution (damped least squares with its null-space limit handling: lower / upper limits, ranges
and rest poses for every movable joint), clamps the arm's joints to their limits (pybullet's null space only pulls
towards them) and measures the pose with the project's FK. Attempts restart from uniform random joints until the
budget ends.
"""

from __future__ import annotations

import time

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side
from nicol.hardware.model.urdf import cached_urdf_path
from nicol.hardware.native_output import import_quietly, quiet_native_output
from nicol.skills.ik.base import IKError, IKResult, IKTarget, WallClock, register_solver
from nicol.skills.ik.chain import ChainSolver, Goal, RestartSearch, SolveRequest, unit_quaternion

pybullet = import_quietly("pybullet")
BulletClient = import_quietly("pybullet_utils.bullet_client").BulletClient


NAME = "pybullet"
MAX_ITERATIONS = 200  # pybullet's default is 20; more lets it converge on an 8-joint arm
RESIDUAL_THRESHOLD = 1e-6


class PyBulletSolver(ChainSolver):
    """pybullet's IK for one arm; the client is closed by `close()` (or when the solver is collected)."""

    name = NAME

    def __init__(self, side: Side, rng: np.random.Generator, clock: WallClock = time.perf_counter) -> None:
        super().__init__(side, rng, clock)
        with quiet_native_output((1, 2)):
            self.client = BulletClient(pybullet.DIRECT)
            self.body = self.client.loadURDF(str(cached_urdf_path(for_physics=True)), useFixedBase=True)
        joint_index: dict[str, int] = {}
        link_index: dict[str, int] = {}
        lower, upper, movable = [], [], []
        for index in range(self.client.getNumJoints(self.body)):
            info = self.client.getJointInfo(self.body, index)
            joint_index[info[1].decode()] = index
            link_index[info[12].decode()] = index
            if info[2] != pybullet.JOINT_FIXED:
                movable.append(index)
                lower.append(float(info[8]))
                upper.append(float(info[9]))
        if self.chain.tool_frame not in link_index:
            raise IKError(f"pybullet's model has no link {self.chain.tool_frame!r}")
        self.tool_link = link_index[self.chain.tool_frame]
        self.arm_joints = [joint_index[name] for name in self.chain.joint_names]
        # calculateInverseKinematics answers one value per movable joint, in joint-index order.
        self._arm_columns = [movable.index(index) for index in self.arm_joints]
        self._lower, self._upper = lower, upper
        self._ranges = [high - low for low, high in zip(lower, upper, strict=True)]
        self._rest = [0.5 * (low + high) for low, high in zip(lower, upper, strict=True)]
        self._closed = False

    def close(self) -> None:
        """Disconnect the solver's physics client; safe to call twice."""
        if not self._closed:
            self._closed = True
            self.client.disconnect()

    def _attempt(self, goal: Goal, start_rad: FloatArray, target: IKTarget) -> FloatArray:
        for index, value in zip(self.arm_joints, start_rad, strict=True):
            self.client.resetJointState(self.body, index, float(value))
        arguments: dict[str, object] = {
            "lowerLimits": self._lower,
            "upperLimits": self._upper,
            "jointRanges": self._ranges,
            "restPoses": self._rest,
            "maxNumIterations": MAX_ITERATIONS,
            "residualThreshold": RESIDUAL_THRESHOLD,
        }
        if target.orientation_xyzw is not None:
            arguments["targetOrientation"] = [float(value) for value in unit_quaternion(target.orientation_xyzw)]
        answer = self.client.calculateInverseKinematics(self.body, self.tool_link, list(goal.position_m), **arguments)
        return self.chain.clip(np.asarray(answer, dtype=float)[self._arm_columns])

    def _search(self, request: SolveRequest) -> IKResult:
        target, goal, tolerance, seed_rad, budget_s = request
        search = RestartSearch(NAME, self.chain, goal, tolerance, self.clock, budget_s)
        return search.run(
            self.chain.start_joints(seed_rad, self.rng),
            lambda start: (self._attempt(goal, start, target), 1),  # one pybullet call per attempt
            self.rng,
        )


register_solver(NAME, lambda side, rng, clock: PyBulletSolver(side, rng, clock=clock))
