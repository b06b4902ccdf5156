"""`on_table`: a condition on a declared object, against a fake robot's object states and on the simulator."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from nicol.app.backends import backend_named
from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext
from nicol.behaviors.registry import default_registry
from nicol.behaviors.scenario import build_tree, load_scenario
from nicol.behaviors.world_nodes import OBJECT_TRACKING, OnTable
from nicol.config.loader import ConfigFileError
from nicol.hardware.interfaces import ObjectState, Robot
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import PersonConfig, grasp_object
from nicol.skills.toolbox import Skills

from .conftest import ClockOnlyRobot

# The scenarios declare their cup, as a researcher would: the checker holds object names to world.objects.
CUP_WORLD = (
    "world: {objects: [{name: cup, shape: cylinder, position_xy_m: [0.55, -0.35], radius_m: 0.03, height_m: 0.14}]}\n"
)
STANDING = ObjectState("cup", (0.55, -0.35, 0.87), upright=True, on_table=True)


class TrackingRobot(ClockOnlyRobot):
    """A robot that is a clock and a list of object states, set by the test."""

    def __init__(self, states: dict[str, ObjectState]) -> None:
        super().__init__()
        self.states = states

    def object_states(self) -> dict[str, ObjectState]:
        return dict(self.states)


def _ticked(path: Path, robot: Robot) -> py_trees.behaviour.Behaviour:
    scenario = load_scenario(path)
    context = ScenarioContext(
        robot, Skills(robot, np.random.default_rng(0)), Blackboard(), EventRecord(robot.clock.now_s)
    )
    root = build_tree(scenario.root)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(context=context)
    tree.tick()
    return root


@pytest.mark.parametrize(
    ("state", "status", "reason"),
    [
        (STANDING, Status.SUCCESS, "cup stands on the table"),
        (ObjectState("cup", (0.6, -0.3, 0.95), True, False, held_by="right"), Status.FAILURE, "held by the right hand"),
        (ObjectState("cup", (1.2, -0.3, 0.5), False, False), Status.FAILURE, "cup is off the table"),
        (ObjectState("cup", (0.5, -0.3, 0.83), False, True), Status.FAILURE, "cup has tipped over"),
        (None, Status.FAILURE, "cup is unknown to this backend"),
    ],
)
def test_on_table_says_whether_the_object_stands_on_the_table_and_why_not(
    write: Callable[..., Path], state: ObjectState | None, status: Status, reason: str
) -> None:
    robot = TrackingRobot({} if state is None else {"cup": state})
    root = _ticked(write("scenario: t\n" + CUP_WORLD + "tree: {on_table: cup}\n"), robot)
    assert isinstance(root, OnTable)
    assert root.status is status and reason in root.feedback_message


def test_on_table_takes_a_mapping_or_the_shorthand_and_a_name(write: Callable[..., Path]) -> None:
    path = write(
        "scenario: t\n"
        + CUP_WORLD
        + "tree:\n  sequence:\n    - {on_table: {object: cup}}\n    - {name: still there, on_table: cup}\n"
    )
    labels = [node.label for node in load_scenario(path).nodes()]
    assert labels == ["sequence", "on_table 'cup'", "still there"]
    with pytest.raises(ConfigFileError, match=r"4:27: tree.on_table.arm: unknown key .arm."):
        load_scenario(write("scenario: t\n" + CUP_WORLD + "tree:\n  on_table: {object: cup, arm: right}\n"))


def test_on_table_marks_its_object_for_the_world_check_and_needs_object_tracking(write: Callable[..., Path]) -> None:
    spec = default_registry().get("on_table")
    extra = spec.params.model_fields["object"].json_schema_extra
    assert isinstance(extra, dict) and extra.get("world_object") is True
    assert spec.requires == frozenset({OBJECT_TRACKING}) and spec.summary and OnTable.__doc__
    path = write("scenario: t\n" + CUP_WORLD + "tree: {on_table: cup}\n")
    for backend in ("emulated", "real"):  # the real drivers cannot tell where an object is
        with pytest.raises(ConfigFileError, match=f"node 'on_table' needs object_tracking, which the {backend} back"):
            load_scenario(path, backend=backend, capabilities=backend_named(backend).capabilities)
    assert load_scenario(path, backend="sim", capabilities=backend_named("sim").capabilities).root.label


def test_on_table_on_the_simulator_fails_once_the_object_is_pushed_off(write: Callable[..., Path]) -> None:
    config = SimConfig(objects=[grasp_object((0.85, 0.5), name="cup")], person=PersonConfig(enabled=False))
    path = write("scenario: t\n" + CUP_WORLD + "tree: {on_table: cup}\n")
    with SimRobot(config) as robot:
        root = _ticked(path, robot)
        assert root.status is Status.SUCCESS, root.feedback_message
        robot.world.push_object("cup", (3.0, 0.0, 0.0))
        robot.clock.advance(1.5)
        root = _ticked(path, robot)
    assert root.status is Status.FAILURE and "cup is off the table" in root.feedback_message
