"""Composites, decorators and utility nodes ticked by hand on a manual clock: timing is robot time, not wall time."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from py_trees.common import Status

Write = Callable[..., Path]
TreeOf = Callable[..., Any]


def test_timeout_fires_on_the_robot_clock_at_the_same_tick_every_time(tree_of: TreeOf, write: Write) -> None:
    path = write("scenario: s\ntree:\n  timeout: {duration_s: 0.5, child: {wait: 2}}\n")
    for _ in range(2):
        tree = tree_of(path, period_s=0.1)
        status, ticks = tree.run()
        assert (status, ticks) == (Status.FAILURE, 6)
        assert tree.root.feedback_message == "timed out after 0.5 s"


def test_repeat_takes_its_count_from_the_blackboard(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {rounds: 3, done: 0}\n"
        "tree:\n  repeat:\n    times: $rounds\n    child: {add: {key: done}}\n"
    )
    tree = tree_of(path)
    status, _ = tree.run()
    assert status is Status.SUCCESS and tree.blackboard.get("done") == 3


def test_retry_runs_the_child_again_until_its_attempts_are_used(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {tries: 0}\ntree:\n  retry:\n    attempts: 3\n    child:\n      sequence:\n"
        "        - add: {key: tries}\n        - check: {value: $tries, op: '>=', against: 2}\n"
    )
    tree = tree_of(path)
    assert tree.run()[0] is Status.SUCCESS and tree.blackboard.get("tries") == 2
    tree = tree_of(write(path.read_text().replace("against: 2", "against: 9"), "never.yaml"))
    assert tree.run()[0] is Status.FAILURE and tree.blackboard.get("tries") == 3


def test_guard_stops_the_child_when_the_condition_fails(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {ok: true}\ntree:\n  parallel:\n    policy: one\n    children:\n"
        "      - guard:\n          condition: {check: {value: $ok}}\n          child: {wait: 5}\n"
        "      - sequence: [{wait: 0.3}, {set: {key: ok, value: false}}, {wait: 5}]\n"
    )
    tree = tree_of(path)
    status, ticks = tree.run()
    assert status is Status.FAILURE and ticks == 5
    guard = next(node for node in tree.root.iterate() if node.name == "guard")
    assert "no longer holds" in guard.feedback_message


def test_inverter_succeed_anyway_and_fail(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\ntree:\n  sequence:\n    - inverter: {child: {fail: nope}}\n"
        "    - succeed_anyway: {child: {fail: also nope}}\n    - set: {key: reached, value: yes}\n"
    )
    tree = tree_of(path)
    assert tree.run() == (Status.SUCCESS, 1) and tree.blackboard.get("reached") == "yes"


def test_selector_falls_back_and_note_records_an_event(tree_of: TreeOf, write: Write) -> None:
    path = write("scenario: s\ntree:\n  selector:\n    - fail: first\n    - note: second\n")
    tree = tree_of(path)
    assert tree.run()[0] is Status.SUCCESS
    assert [event.fields["message"] for event in tree.events.of_kind("note")] == ["second"]


@pytest.mark.parametrize(("op", "against", "expected"), [("<", 3, Status.SUCCESS), (">=", 3, Status.FAILURE)])
def test_check_compares(tree_of: TreeOf, write: Write, op: str, against: int, expected: Status) -> None:
    path = write(f"scenario: s\nblackboard: {{n: 2}}\ntree:\n  check: {{value: $n, op: '{op}', against: {against}}}\n")
    assert tree_of(path).run()[0] is expected


def test_until_waits_for_its_condition(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {n: 0}\ntree:\n  parallel:\n    policy: one\n    children:\n"
        "      - until: {child: {check: {value: $n, op: '>=', against: 3}}}\n"
        "      - repeat: {times: -1, child: {add: {key: n}}}\n"
    )
    tree = tree_of(path)
    assert tree.run() == (Status.SUCCESS, 4) and tree.blackboard.get("n") == 4


def test_if_runs_one_branch_and_a_failing_then_does_not_fall_through(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {n: 1, branch: none}\ntree:\n  if:\n    condition: {check: {value: $n, op: '>', "
        "against: 0}}\n    then: {sequence: [{set: {key: branch, value: then}}, {fail: then failed}]}\n"
        "    else: {set: {key: branch, value: else}}\n"
    )
    tree = tree_of(path)
    assert tree.run()[0] is Status.FAILURE and tree.blackboard.get("branch") == "then"
    other = tree_of(write(path.read_text().replace("n: 1", "n: 0"), "other.yaml"))
    assert other.run()[0] is Status.SUCCESS and other.blackboard.get("branch") == "else"
    lone_text = "scenario: s\ntree:\n  if:\n    condition: {fail: no}\n    then: {fail: never}\n"
    lone = tree_of(write(lone_text, "lone.yaml"))
    assert lone.run()[0] is Status.SUCCESS


def test_if_waits_for_a_running_condition(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {seen: 0}\ntree:\n  if:\n    condition: {wait: 0.3}\n    then: {add: {key: seen}}\n"
    )
    tree = tree_of(path)
    assert tree.run() == (Status.SUCCESS, 4) and tree.blackboard.get("seen") == 1
