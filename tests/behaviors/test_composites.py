"""Composites ticked by hand on a manual clock: the order children run in, memory, parallel policies and `if`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

TreeFrom = Callable[..., Any]
IF_THEN_FAILS = (
    "scenario: s\nblackboard: {n: N, branch: none}\ntree:\n  if:\n    condition: {check: {value: $n, op: '>', "
    "against: 0}}\n    then: {sequence: [{set: {key: branch, value: then}}, {fail: then failed}]}\n"
    "    else: {set: {key: branch, value: else}}\n"
)


def test_sequence_runs_in_order_and_stops_at_the_first_failure(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  sequence:\n    - note: one\n    - fail: two failed\n    - note: three\n")
    assert tree.run() == (Status.FAILURE, 1)
    assert [event.fields["message"] for event in tree.events.of_kind("note")] == ["one"]


def test_sequence_with_memory_resumes_at_the_running_child(tree_from: TreeFrom) -> None:
    text = "scenario: s\nblackboard: {n: 0}\ntree:\n  sequence:\n    memory: MEMORY\n    children:\n"
    text += "      - add: {key: n}\n      - wait: 0.3\n"
    remembering = tree_from(text.replace("MEMORY", "true"))
    assert remembering.run()[0] is Status.SUCCESS and remembering.blackboard.get("n") == 1
    forgetting = tree_from(text.replace("MEMORY", "false"), name="reactive.yaml")
    assert forgetting.run()[0] is Status.SUCCESS and forgetting.blackboard.get("n") == 4  # add ran every tick


def test_selector_falls_back_and_note_records_an_event(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  selector:\n    - fail: first\n    - note: second\n    - fail: third\n")
    assert tree.run()[0] is Status.SUCCESS
    assert [event.fields["message"] for event in tree.events.of_kind("note")] == ["second"]


def test_a_selector_of_failures_fails(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  selector: [{fail: a}, {fail: b}]\n")
    assert tree.run() == (Status.FAILURE, 1)


@pytest.mark.parametrize(("policy", "status", "ticks"), [("all", Status.SUCCESS, 6), ("one", Status.SUCCESS, 3)])
def test_parallel_succeeds_when_all_or_one_child_succeeded(
    tree_from: TreeFrom, policy: str, status: Status, ticks: int
) -> None:
    tree = tree_from(
        f"scenario: s\ntree:\n  parallel:\n    policy: {policy}\n    children: [{{wait: 0.2}}, {{wait: 0.5}}]\n"
    )
    assert tree.run() == (status, ticks)


def test_parallel_fails_when_a_child_fails(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  parallel: [{wait: 5}, {fail: broken}]\n")
    assert tree.run() == (Status.FAILURE, 1)


@pytest.mark.parametrize(("n", "status", "branch"), [(1, Status.FAILURE, "then"), (0, Status.SUCCESS, "else")])
def test_if_runs_one_branch_and_a_failing_then_does_not_fall_through(
    tree_from: TreeFrom, n: int, status: Status, branch: str
) -> None:
    tree = tree_from(IF_THEN_FAILS.replace("N", str(n), 1))
    assert tree.run()[0] is status and tree.blackboard.get("branch") == branch


def test_if_without_else_succeeds_when_the_condition_fails(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  if:\n    condition: {fail: no}\n    then: {fail: never}\n")
    assert tree.run()[0] is Status.SUCCESS
    assert tree.root.feedback_message == "condition failed: nothing to do"


def test_if_waits_for_a_running_condition(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {seen: 0}\ntree:\n  if:\n    condition: {wait: 0.3}\n    then: {add: {key: seen}}\n"
    )
    assert tree.run() == (Status.SUCCESS, 4) and tree.blackboard.get("seen") == 1
