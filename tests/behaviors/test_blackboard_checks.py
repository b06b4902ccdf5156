"""The blackboard checked when a node starts: a `$key` holding what the parameter cannot take, or a key a skipped
branch never wrote, fails the node with one line naming the key and the value; the right value runs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.behaviors.scenario import load_scenario
from nicol.behaviors.value_checks import shown_value
from nicol.config.loader import ConfigFileError, load_yaml_data

TreeFrom = Callable[..., Any]


# node, a value it takes (the file's), one it cannot (written while the run goes on), the node's one-line reason
WRONG_VALUES = [
    ("wait: $d", "0.1", '"long"', "wait '$d': duration_s is $d, which holds 'long': expected a number >= 0 [s]"),
    ("wait: {duration_s: $d}", "0.1", "-1", "duration_s is $d, which holds -1: Input should be greater than or equal"),
    ("timeout: {duration_s: $d, child: {succeed: }}", "1", "[1, 2]", "timeout: duration_s is $d, which holds [1, 2]"),
    ("repeat: {times: $d, child: {succeed: }}", "1", "2.5", "repeat: times is $d, which holds 2.5"),
    ("retry: {attempts: $d, child: {succeed: }}", "1", "true", "retry: attempts is $d, which holds true"),
    ("add: {key: d, amount: $d}", "1", "oops", "amount is $d, which holds 'oops': expected a number"),
    ("near: {a: $d, b: [0, 0]}", "[0, 0]", "[1, 2, 3, 4]", "a is $d, which holds [1, 2, 3, 4]: "),
    (
        "look_at: $d",
        "person_face",
        '"nowhere"',
        "look_at '$d': target is $d, which holds 'nowhere': unknown gaze target",
    ),
    ("show_expression: $d", "happiness", "joy", "expression is $d, which holds 'joy': unknown expression"),
    ("release: $d", "right", "up", "arm is $d, which holds 'up': unknown arm"),
    ("holding: {arm: $d}", "right", "7", "arm is $d, which holds 7: "),
    ("point_at: {target: person_face, arm: $d}", "right", "up", "arm is $d, which holds 'up': unknown arm"),
    ("locate: {pipeline: $d}", "colour", "cnnn", "pipeline is $d, which holds 'cnnn': unknown vision pipeline"),
]


def _value(text: str) -> Any:
    return load_yaml_data(f"value: {text}\n").data["value"]


@pytest.mark.parametrize(("node", "good", "value", "expected"), WRONG_VALUES)
def test_a_key_holding_the_wrong_value_fails_the_node_with_one_line(
    tree_from: TreeFrom, node: str, good: str, value: str, expected: str
) -> None:
    tree = tree_from(f"scenario: s\nblackboard: {{d: {good}}}\ntree:\n  {node}\n")
    tree.blackboard.set("d", _value(value))  # as a skill's output or a caller's override, after the checks
    assert tree.tick() is Status.FAILURE
    message = tree.root.feedback_message
    assert expected in message and "\n" not in message, message


@pytest.mark.parametrize(("node", "good", "value", "expected"), WRONG_VALUES)
def test_a_starting_value_a_reader_cannot_take_is_refused_at_check(
    write: Callable[..., Path], node: str, good: str, value: str, expected: str
) -> None:
    """The same values as starting values: refused before the run, at the value's line, naming the reader."""
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(write(f"scenario: s\nblackboard:\n  d: {value}\ntree:\n  {node}\n"))
    (issue,) = caught.value.issues
    reader = node.split(":")[0]
    assert (issue.line, issue.column, issue.field) == (3, 6, "blackboard.d"), issue
    assert issue.message.startswith(f"{shown_value(_value(value))} is used as {reader}."), issue.message
    assert "(line 5), which " in issue.message, issue.message


def test_a_key_naming_an_object_the_backend_lacks_fails_the_node(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {o: grasp_object}\ntree:\n  holding: {arm: right, object: $o}\n")
    tree.blackboard.set("o", "cupp")
    tree.robot.object_states = lambda: {"cup": None}  # the objects this backend knows
    assert tree.tick() is Status.FAILURE
    expected = "holding 'right': object ($o) names no object in the world: 'cupp'; did you mean 'cup'? (objects: cup)"
    assert tree.root.feedback_message == expected


def test_a_key_a_skipped_branch_never_wrote_fails_the_node(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {go: false}\ntree:\n  sequence:\n    - selector:\n"
        "        - sequence: [{check: {value: $go}}, {set: {key: d, value: 1}}]\n        - succeed:\n"
        "    - wait: $d\n"
    )
    assert tree.run()[0] is Status.FAILURE
    wait = next(node for node in tree.root.iterate() if node.name == "wait '$d'")
    assert wait.feedback_message == "wait '$d': blackboard key 'd' was read before any node wrote it"


def test_a_failed_leaf_records_its_one_line_reason(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {p: [1, 2, 3]}\ntree:\n  look_at: $p\n")
    tree.blackboard.set("p", [1, 2, 3, 4, 5])
    assert tree.tick() is Status.FAILURE
    (end,) = tree.events.of_kind("leaf_end")
    assert end.fields["status"] == "failed" and "target is $p, which holds [1, 2, 3, 4, 5]" in end.fields["reason"]


def test_a_key_holding_the_right_value_runs(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {d: 0.3, n: 2}\ntree:\n  repeat: {times: $n, child: {wait: $d}}\n")
    assert tree.run() == (Status.SUCCESS, 8)  # 4 ticks of 0.1 s per wait


def test_a_point_a_skill_wrote_as_an_array_is_taken(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {a: [0, 0]}\ntree:\n  near: {a: $a, b: [0.5, -0.3]}\n")
    tree.blackboard.set("a", np.array([0.5, -0.3]))
    assert tree.tick() is Status.SUCCESS
