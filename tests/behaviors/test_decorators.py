"""Decorators ticked by hand on a manual clock: a timeout fires on robot time, counts may come from the blackboard."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

TreeFrom = Callable[..., Any]
RETRY = (
    "scenario: s\nblackboard: {tries: 0}\ntree:\n  retry:\n    attempts: 3\n    child:\n      sequence:\n"
    "        - add: {key: tries}\n        - check: {value: $tries, op: '>=', against: NEEDED}\n"
)


def test_timeout_fires_on_the_robot_clock_at_the_same_tick_every_time(tree_from: TreeFrom) -> None:
    for _ in range(2):
        tree = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 0.5, child: {wait: 2}}\n", period_s=0.1)
        assert tree.run() == (Status.FAILURE, 6)
        assert tree.root.feedback_message == "timed out after 0.5 s"


def test_timeout_follows_the_robot_clock_not_the_tick_count(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 0.5, child: {wait: 2}}\n", period_s=0.25)
    assert tree.run() == (Status.FAILURE, 3)  # 0.5 s of robot time is two periods of 0.25 s, then the check


def test_timeout_stops_its_child_and_lets_a_quick_child_succeed(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 1, child: {wait: 0.2}}\n")
    assert tree.run() == (Status.SUCCESS, 3)
    slow = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 0.2, child: {wait: 1}}\n", name="slow.yaml")
    assert slow.run()[0] is Status.FAILURE
    assert slow.root.decorated.status is Status.INVALID  # stopped, not left running


def test_timeout_takes_its_duration_from_the_blackboard(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {d: 0.3}\ntree:\n  timeout: {duration_s: $d, child: {wait: 5}}\n")
    assert tree.run() == (Status.FAILURE, 4)
    assert tree.root.feedback_message == "timed out after 0.3 s"


def test_repeat_takes_its_count_from_the_blackboard(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {rounds: 3, done: 0}\n"
        "tree:\n  repeat:\n    times: $rounds\n    child: {add: {key: done}}\n"
    )
    assert tree.run()[0] is Status.SUCCESS and tree.blackboard.get("done") == 3


def test_repeat_and_retry_fail_with_the_childs_reason(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\nblackboard: {n: 0}\ntree:\n  repeat: {times: 5, child: {check: {value: $n}}}\n")
    assert tree.run()[0] is Status.FAILURE
    assert tree.root.feedback_message == "failed after 0 of 5: 0 == true: false"
    retry = tree_from("scenario: s\ntree:\n  retry: {attempts: 3, child: {fail: broken}}\n", name="retry.yaml")
    assert retry.run() == (Status.FAILURE, 3)
    assert retry.root.feedback_message == "all 3 attempts failed: broken"


@pytest.mark.parametrize(("needed", "status", "tries"), [(2, Status.SUCCESS, 2), (9, Status.FAILURE, 3)])
def test_retry_runs_the_child_again_until_its_attempts_are_used(
    tree_from: TreeFrom, needed: int, status: Status, tries: int
) -> None:
    tree = tree_from(RETRY.replace("NEEDED", str(needed)))
    assert tree.run()[0] is status and tree.blackboard.get("tries") == tries


def test_guard_stops_the_child_when_the_condition_fails(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {ok: true}\ntree:\n  parallel:\n    policy: one\n    children:\n"
        "      - guard:\n          condition: {check: {value: $ok}}\n          child: {wait: 5}\n"
        "      - sequence: [{wait: 0.3}, {set: {key: ok, value: false}}, {wait: 5}]\n"
    )
    status, ticks = tree.run()
    assert status is Status.FAILURE and ticks == 5
    guard = next(node for node in tree.root.iterate() if node.name == "guard")
    assert "no longer holds" in guard.feedback_message
    assert guard.decorated.status is Status.INVALID


def test_inverter_succeed_anyway_and_fail(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\ntree:\n  sequence:\n    - inverter: {child: {fail: nope}}\n"
        "    - succeed_anyway: {child: {fail: also nope}}\n    - set: {key: reached, value: yes}\n"
    )
    assert tree.run() == (Status.SUCCESS, 1) and tree.blackboard.get("reached") == "yes"
    inverted = tree_from("scenario: s\ntree:\n  inverter: {child: {succeed: }}\n", name="inverted.yaml")
    assert inverted.run()[0] is Status.FAILURE


def test_until_waits_for_its_condition(tree_from: TreeFrom) -> None:
    tree = tree_from(
        "scenario: s\nblackboard: {n: 0}\ntree:\n  parallel:\n    policy: one\n    children:\n"
        "      - until: {child: {check: {value: $n, op: '>=', against: 3}}}\n"
        "      - repeat: {times: -1, child: {add: {key: n}}}\n"
    )
    assert tree.run() == (Status.SUCCESS, 4) and tree.blackboard.get("n") == 4
