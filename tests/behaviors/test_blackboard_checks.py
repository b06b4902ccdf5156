"""The blackboard checked when a node starts: a `$key` holding what the parameter cannot take, or a key a skipped
branch never wrote, fails the node with one line naming the key and the value; the right value runs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

TreeFrom = Callable[..., Any]


@pytest.mark.parametrize(
    ("node", "value", "expected"),
    [
        ("wait: $d", '"long"', "wait '$d': duration_s is $d, which holds 'long': expected a number >= 0 [s]"),
        ("wait: {duration_s: $d}", "-1", "duration_s is $d, which holds -1: Input should be greater than or equal"),
        ("timeout: {duration_s: $d, child: {succeed: }}", "[1, 2]", "timeout: duration_s is $d, which holds [1, 2]"),
        ("repeat: {times: $d, child: {succeed: }}", "2.5", "repeat: times is $d, which holds 2.5"),
        ("retry: {attempts: $d, child: {succeed: }}", "true", "retry: attempts is $d, which holds true"),
        ("add: {key: d, amount: $d}", "oops", "amount is $d, which holds 'oops': expected a number"),
        ("near: {a: $d, b: [0, 0]}", "[1, 2, 3, 4]", "a is $d, which holds [1, 2, 3, 4]: "),
        ("look_at: $d", '"nowhere"', "look_at '$d': target is $d, which holds 'nowhere': unknown gaze target"),
        ("show_expression: $d", "joy", "expression is $d, which holds 'joy': unknown expression"),
        ("release: $d", "up", "arm is $d, which holds 'up': unknown arm"),
        ("holding: {arm: $d}", "7", "arm is $d, which holds 7: "),
        ("point_at: {target: person_face, arm: $d}", "up", "arm is $d, which holds 'up': unknown arm"),
        ("locate: {pipeline: $d}", "cnnn", "pipeline is $d, which holds 'cnnn': unknown vision pipeline"),
    ],
)
def test_a_key_holding_the_wrong_value_fails_the_node_with_one_line(
    tree_from: TreeFrom, node: str, value: str, expected: str
) -> None:
    tree = tree_from(f"scenario: s\nblackboard: {{d: {value}}}\ntree:\n  {node}\n")
    assert tree.tick() is Status.FAILURE
    message = tree.root.feedback_message
    assert expected in message and "\n" not in message, message


def test_a_key_naming_an_object_the_backend_lacks_fails_the_node(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {o: cupp}\ntree:\n  holding: {arm: right, object: $o}\n")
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
    tree = tree_from("scenario: s\nblackboard: {p: [1, 2, 3, 4, 5]}\ntree:\n  look_at: $p\n")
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
