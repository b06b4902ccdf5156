"""Trees tested against a robot that is only a clock: the nodes here need nothing else of the body."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext
from nicol.behaviors.scenario import build_tree, load_scenario
from nicol.hardware.interfaces import Robot, RobotClock
from nicol.skills.toolbox import Skills


class ManualClock(RobotClock):
    def __init__(self) -> None:
        self.time_s = 0.0

    def now_s(self) -> float:
        return self.time_s

    def advance(self, period_s: float) -> None:
        self.time_s += period_s


class ClockOnlyRobot(Robot):
    backend = "clock"

    def __init__(self) -> None:
        self.clock = ManualClock()
        self.arms = {}
        self.hands = {}
        self.cameras = {}

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass


class TreeUnderTest:
    """A scenario file's tree ticked by hand at a fixed period on the manual clock."""

    def __init__(self, path: Path, period_s: float = 0.1) -> None:
        scenario = load_scenario(path)
        self.robot = ClockOnlyRobot()
        self.blackboard = Blackboard(scenario.header.blackboard)
        self.events = EventRecord(self.robot.clock.now_s)
        skills = Skills(self.robot, np.random.default_rng(0))
        self.context = ScenarioContext(self.robot, skills, self.blackboard, self.events)
        self.root = build_tree(scenario.root)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tree.setup(context=self.context)
        self.period_s = period_s

    def tick(self, times: int = 1) -> Status:
        for _ in range(times):
            self.tree.tick()
            self.robot.clock.advance(self.period_s)
        return self.root.status

    def run(self, max_ticks: int = 1000) -> tuple[Status, int]:
        for count in range(1, max_ticks + 1):
            if self.tick() in (Status.SUCCESS, Status.FAILURE):
                return self.root.status, count
        return self.root.status, max_ticks


@pytest.fixture
def tree_of() -> Callable[..., TreeUnderTest]:
    return TreeUnderTest


@pytest.fixture
def write(tmp_path: Path) -> Iterator[Callable[..., Path]]:
    def _write(text: str, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    yield _write
