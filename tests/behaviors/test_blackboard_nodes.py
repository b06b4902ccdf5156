"""`set`, `add`, `check` and `near`: what each writes or answers, and one line (never a crash) for what cannot be."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

TreeFrom = Callable[..., Any]


def test_set_writes_a_value_and_copies_a_key(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {a: [1, 2]}\ntree:\n  sequence:\n"
        "    - set: {key: b, value: $a}\n    - set: {key: c, value: {x: 1}}\n"
    )
    assert tree.run()[0] is Status.SUCCESS
    assert (tree.blackboard.get("b"), tree.blackboard.get("c")) == ([1, 2], {"x": 1})


@pytest.mark.parametrize(
    ("start", "amount", "result"), [("1", "1", 2), ("1", "-0.5", 0.5), ("2.0", "3", 5), ("0", "$step", 4)]
)
def test_add_counts_and_keeps_whole_numbers_whole(tree_from: TreeFrom, start: str, amount: str, result: Any) -> None:
    tree = tree_from(f"scenario: s\nblackboard: {{n: {start}, step: 4}}\ntree:\n  add: {{key: n, amount: {amount}}}\n")
    assert tree.tick() is Status.SUCCESS
    value = tree.blackboard.get("n")
    assert value == result and type(value) is type(result)


@pytest.mark.parametrize("held", ["text", "true", "[1]"])
def test_add_to_a_key_that_holds_no_number_fails_with_one_line(tree_from: TreeFrom, held: str) -> None:
    tree = tree_from(f"scenario: s\nblackboard: {{n: {held}}}\ntree:\n  add: {{key: n}}\n")
    assert tree.tick() is Status.FAILURE
    assert tree.root.feedback_message.startswith("add: cannot add to n, which holds")


@pytest.mark.parametrize(
    ("op", "against", "expected"),
    [("<", 3, Status.SUCCESS), (">=", 3, Status.FAILURE), ("==", 2, Status.SUCCESS), ("!=", 2, Status.FAILURE)],
)
def test_check_compares(tree_from: TreeFrom, op: str, against: int, expected: Status) -> None:
    tree = tree_from(
        f"scenario: s\nblackboard: {{n: 2}}\ntree:\n  check: {{value: $n, op: '{op}', against: {against}}}\n"
    )
    assert tree.run()[0] is expected
    assert tree.root.feedback_message.startswith(f"2 {op} {against}: ")


def test_check_of_values_that_cannot_be_compared_fails_and_says_so(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {n: 2}\ntree:\n  check: {value: $n, op: '<', against: two}\n")
    assert tree.tick() is Status.FAILURE
    assert tree.root.feedback_message == "cannot compare 2 < two"


@pytest.mark.parametrize(
    ("b", "within_m", "expected"),
    [
        ("[0.5, -0.3]", 0.01, Status.SUCCESS),
        ("[0.5, -0.25]", 0.01, Status.FAILURE),
        ("[0.5, -0.25]", 0.06, Status.SUCCESS),
    ],
)
def test_near_measures_between_two_points(tree_from: TreeFrom, b: str, within_m: float, expected: Status) -> None:
    tree = tree_from(f"scenario: s\ntree:\n  near: {{a: [0.5, -0.3], b: {b}, within_m: {within_m}}}\n")
    assert tree.tick() is expected


def test_near_of_points_of_two_sizes_fails_and_says_so(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  near: {a: [0.5, -0.3], b: [0.5, -0.3, 0.8]}\n")
    assert tree.tick() is Status.FAILURE
    assert tree.root.feedback_message == "cannot measure between [0.5, -0.3] and [0.5, -0.3, 0.8]: sizes differ"
