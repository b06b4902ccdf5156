"""`placo`: placo's QP kinematics solver with one frame task on the tool frame, iterated to convergence.

Each `KinematicsSolver.solve(True)` is one QP step (the task's error in joint space, joint limits as hard
constraints) that is applied to the robot; the steps repeat until the pose meets the tolerance or stops moving.
Only the arm's eight joints are free (every other joint of the model is masked). A converged step that misses the
goal (a local optimum against the limits) starts again from uniform random joints, until the budget ends.
"""

from __future__ import annotations

import time

import numpy as np
import placo

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import Side
from nicol.skills.ik.base import IKResult, WallClock, register_solver
from nicol.skills.ik.chain import ChainSolver, Goal, RestartSearch, SolveRequest

NAME = "placo"
MAX_STEPS_PER_ATTEMPT = 200
STALL_STEP_RAD = 1e-9  # a step smaller than this (max over joints) means the QP has converged


class PlacoSolver(ChainSolver):
    """One placo robot per solver; the frame task's target is reset for each solve."""

    name = NAME

    def __init__(self, side: Side, rng: np.random.Generator, clock: WallClock = time.perf_counter) -> None:
        super().__init__(side, rng, clock)
        self.kinematics = Kinematics()
        self.robot = self.kinematics.robot
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        for joint in self.kinematics.joint_names:
            if joint not in self.chain.joint_names:
                self.solver.mask_dof(joint)
        self._frame_task = self.solver.add_frame_task(self.chain.tool_frame, np.eye(4))
        self._frame_task.configure("ik_pose", "soft", 1.0, 1.0)
        self._position_task = self.solver.add_position_task(self.chain.tool_frame, np.zeros(3))
        self._position_task.configure("ik_position", "soft", 1.0)

    def _set_arm(self, joints_rad: FloatArray) -> None:
        for name, value in zip(self.chain.joint_names, joints_rad, strict=True):
            self.robot.set_joint(name, float(value))
        self.robot.update_kinematics()

    def _arm(self) -> FloatArray:
        return np.array([self.robot.get_joint(name) for name in self.chain.joint_names])

    def _use_goal(self, goal: Goal) -> None:
        """Weight the frame task for full poses and the position task for position-only goals."""
        if goal.rotation is not None:
            target = np.eye(4)
            target[:3, :3] = goal.rotation
            target[:3, 3] = goal.position_m
            self._frame_task.T_world_frame = target
            self._frame_task.configure("ik_pose", "soft", 1.0, 1.0)
            self._position_task.configure("ik_position", "soft", 0.0)
        else:
            self._position_task.target_world = goal.position_m
            self._position_task.configure("ik_position", "soft", 1.0)
            self._frame_task.configure("ik_pose", "soft", 0.0, 0.0)

    def _search(self, request: SolveRequest) -> IKResult:
        _, goal, tolerance, seed_rad, budget_s = request
        self._use_goal(goal)
        search = RestartSearch(NAME, self.chain, goal, tolerance, self.clock, budget_s)
        start = self.chain.start_joints(seed_rad, self.rng)
        while True:
            search.attempts += 1
            self._set_arm(start)
            previous = start
            for _ in range(MAX_STEPS_PER_ATTEMPT):
                self.solver.solve(True)
                self.robot.update_kinematics()
                search.iterations += 1
                q = self.chain.clip(self._arm())
                reached = search.check(q)
                if reached is not None:
                    return reached
                if np.max(np.abs(q - previous)) < STALL_STEP_RAD or search.out_of_time():
                    break
                previous = q
            if search.out_of_time():
                return search.missed()
            start = self.chain.random_joints(self.rng)


register_solver(NAME, lambda side, rng, clock: PlacoSolver(side, rng, clock=clock))
