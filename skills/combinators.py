"""Action combinators the motion and grasp skills build on: plan then move, and steps in sequence."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from typing import Any

from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import Robot
from nicol.hardware.model.parts import Side
from nicol.hardware.safety import JointTrajectory
from nicol.skills.action import CommandAction, SkillAction, SkillStatus, WorkerAction


class PlanThenMove(SkillAction[FloatArray]):
    """Plan in the executor, then follow the planned trajectory; the value is the arm's final joint goal."""

    def __init__(self, description: str, robot: Robot, side: Side, executor: Executor, plan: Callable[[], Any]):
        super().__init__(description)
        self._robot = robot
        self._side = side
        self._planning = WorkerAction(f"plan {description}", executor, plan)
        self._moving: CommandAction[Any] | None = None
        self._goal: FloatArray | None = None
        self._step()

    def _step(self) -> None:
        if self._moving is None:
            status = self._planning.poll()
            if status is SkillStatus.FAILED:
                self._fail(self._planning.reason)
                return
            if status is not SkillStatus.SUCCEEDED:
                return
            trajectory = self._planning.value
            assert isinstance(trajectory, JointTrajectory)
            self._goal = trajectory.positions_rad[-1].copy()
            self._moving = CommandAction(self.description, self._robot.arms[self._side].follow(trajectory))
        status = self._moving.poll()
        self._set_progress(self._moving.progress)
        if status is SkillStatus.SUCCEEDED:
            self._succeed(self._goal)
        elif status is SkillStatus.FAILED:
            self._fail(self._moving.reason)
        elif status is SkillStatus.CANCELLED:
            self.cancel(self._moving.reason)

    def _on_cancel(self) -> None:
        self._planning.cancel(self.reason)
        if self._moving is not None:
            self._moving.cancel(self.reason)


class SequenceAction(SkillAction[Any]):
    """Steps started one after another, each when the previous succeeded; the first failure fails the whole."""

    def __init__(self, description: str, steps: Sequence[Callable[[], SkillAction[Any]]]) -> None:
        super().__init__(description)
        self._steps = list(steps)
        self._index = 0
        self._current: SkillAction[Any] | None = None
        self._step()

    def _step(self) -> None:
        while self._index < len(self._steps):
            if self._current is None:
                self._current = self._steps[self._index]()
            status = self._current.poll()
            self._set_progress((self._index + self._current.progress) / len(self._steps))
            if status is SkillStatus.RUNNING:
                return
            if status is not SkillStatus.SUCCEEDED:
                self._fail(f"{self._current.description}: {self._current.reason or status.value}")
                return
            self._value = self._current.value
            self._index += 1
            self._current = None
        self._succeed(self._value)

    def _on_cancel(self) -> None:
        if self._current is not None:
            self._current.cancel(self.reason)
