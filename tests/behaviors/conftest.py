"""Trees tested against a robot that is only a clock, and leaves against skills that answer as a test scripts.

`tree_from(text)` writes a scenario and builds its tree on the manual clock; `leaf_harness` builds one node of the
registry over scripted skills, to see it start, poll and cancel.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext
from nicol.behaviors.registry import default_registry
from nicol.behaviors.scenario import build_tree, load_scenario
from nicol.hardware.interfaces import Robot, RobotClock
from nicol.skills.action import SkillAction
from nicol.skills.toolbox import Skills

REGISTRY = default_registry()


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


@pytest.fixture
def tree_from(write: Callable[..., Path]) -> Callable[..., TreeUnderTest]:
    """A scenario's text written to a file and built into a tree on the manual clock."""

    def _tree_from(text: str, period_s: float = 0.1, name: str = "scenario.yaml") -> TreeUnderTest:
        return TreeUnderTest(write(text, name), period_s)

    return _tree_from


# --- leaves over scripted skills ----------------------------------------------------------------------------------


class ScriptedAction(SkillAction[Any]):
    """A skill call that runs for `ticks` polls, then succeeds with `value` or fails with `failure`."""

    def __init__(self, description: str, ticks: int = 2, value: Any = None, failure: str | None = None) -> None:
        super().__init__(description)
        self.ticks = ticks
        self.finish_value = value
        self.failure = failure
        self.polls = 0
        self.cancelled = False

    def _step(self) -> None:
        self.polls += 1
        if self.polls >= self.ticks:
            if self.failure is None:
                self._succeed(self.finish_value)
            else:
                self._fail(self.failure)

    def _on_cancel(self) -> None:
        self.cancelled = True


class SkillRecorder:
    """Stands in for `Skills`: any call (`social.say`, `motion.reach`) is recorded and answers the next action.

    `answers` maps a call's path to what it returns instead of an action (`motion.arm_for`: a side), and
    `attributes` an attribute's path to its value (`motion.chains`).
    """

    def __init__(
        self,
        calls: list[tuple[str, tuple[Any, ...]]],
        answers: dict[str, Any],
        attributes: dict[str, Any],
        path: str = "",
    ) -> None:
        self._calls = calls
        self._answers = answers
        self._attributes = attributes
        self._path = path
        self.next_action: Callable[[str], SkillAction[Any]] = ScriptedAction

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        path = f"{self._path}.{name}".lstrip(".")
        if path in self._attributes:
            return self._attributes[path]
        child = SkillRecorder(self._calls, self._answers, self._attributes, path)
        child.next_action = self.next_action
        return child

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        self._calls.append((self._path, args))
        if self._path in self._answers:
            return self._answers[self._path]
        return self.next_action(self._path)


class LeafHarness:
    """One node of the registry built with `params`, set up over scripted skills on a clock-only robot."""

    def __init__(self, node_type: str, params: dict[str, Any], blackboard: dict[str, Any] | None = None) -> None:
        self.robot = ClockOnlyRobot()
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        self.answers: dict[str, Any] = {}
        # No declared objects (an object node plans for the paper's object), and no motion planned yet.
        self.attributes: dict[str, Any] = {"objects": (), "motion.last_approach": {}}
        self.actions: list[ScriptedAction] = []
        self.skills = SkillRecorder(self.calls, self.answers, self.attributes)
        self.skills.next_action = self._action
        self.action_ticks = 2
        self.failure: str | None = None
        self.blackboard = Blackboard(blackboard)
        self.events = EventRecord(self.robot.clock.now_s)
        context = ScenarioContext(self.robot, cast(Skills, self.skills), self.blackboard, self.events)
        spec = REGISTRY.get(node_type)
        self.node = spec.build(node_type, spec.params.model_validate(params), [])
        self.node.setup(context=context)

    def _action(self, path: str) -> ScriptedAction:
        action = ScriptedAction(path, self.action_ticks, failure=self.failure)
        self.actions.append(action)
        return action

    def tick(self) -> Status:
        for _ in self.node.tick():
            pass
        self.robot.clock.advance(0.1)
        return self.node.status

    def kinds(self) -> list[str]:
        return [event.kind for event in self.events.events]


@pytest.fixture
def leaf_harness() -> Callable[..., LeafHarness]:
    return LeafHarness
