"""Action combinators: steps in sequence (the first failure names its step), plan-then-move's planning failure."""

from __future__ import annotations

from typing import Any

import numpy as np

from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.action import FinishedAction, InlineExecutor, SkillAction, SkillStatus
from nicol.skills.combinators import PlanThenMove, SequenceAction
from nicol.skills.paths import MotionError

from .conftest import CAMERAS


class Ticks(SkillAction[str]):
    def __init__(self, name: str, ticks: int) -> None:
        super().__init__(name)
        self.left = ticks
        self.cancelled = False

    def _step(self) -> None:
        self.left -= 1
        if self.left <= 0:
            self._succeed(self.description)

    def _on_cancel(self) -> None:
        self.cancelled = True


def test_a_sequence_starts_each_step_when_the_previous_succeeded_and_ends_with_the_last_value() -> None:
    started: list[str] = []

    def step(name: str, ticks: int) -> Any:
        return lambda: started.append(name) or Ticks(name, ticks)

    sequence = SequenceAction("both", [step("first", 2), step("second", 1)])
    assert started == ["first"] and sequence.status is SkillStatus.RUNNING
    assert sequence.poll() is SkillStatus.SUCCEEDED
    assert started == ["first", "second"] and sequence.value == "second"


def test_a_sequence_fails_with_the_failing_steps_description_and_reason_and_cancel_reaches_the_step() -> None:
    failing = SequenceAction("pick", [lambda: FinishedAction("hold cup", failure="closed on nothing")])
    assert failing.status is SkillStatus.FAILED and failing.reason == "hold cup: closed on nothing"
    running = Ticks("slow", 10)
    sequence = SequenceAction("pick", [lambda: running])
    sequence.cancel("stop")
    assert sequence.status is SkillStatus.CANCELLED and running.cancelled


def test_plan_then_move_fails_with_the_plans_reason_and_nothing_moves() -> None:
    with SimRobot(SimConfig(cameras=CAMERAS)) as robot:
        start = robot.arms["right"].read_positions()

        def plan() -> Any:
            raise MotionError("no IK solution for the goal")

        action = PlanThenMove("reach", robot, "right", InlineExecutor(), plan)
        assert action.status is SkillStatus.FAILED and "no IK solution" in action.reason
        robot.clock.advance(0.2)
        np.testing.assert_allclose(robot.arms["right"].read_positions(), start, atol=1e-3)
