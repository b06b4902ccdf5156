"""`wait` on the robot's clock: how long it runs depends on robot time, never on how many ticks or how fast."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

TreeFrom = Callable[..., Any]


@pytest.mark.parametrize(("period_s", "ticks"), [(0.1, 6), (0.25, 3), (0.5, 2)])
def test_wait_lasts_its_duration_in_robot_time(tree_from: TreeFrom, period_s: float, ticks: int) -> None:
    tree = tree_from("scenario: s\ntree:\n  wait: 0.5\n", period_s=period_s)
    assert tree.run() == (Status.SUCCESS, ticks)


def test_wait_says_how_long_is_left(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  wait: {duration_s: 1}\n", period_s=0.25)
    assert tree.tick() is Status.RUNNING and tree.root.feedback_message == "1.00 s left"
    assert tree.tick() is Status.RUNNING and tree.root.feedback_message == "0.75 s left"


def test_a_zero_wait_succeeds_on_its_first_tick(tree_from: TreeFrom) -> None:
    assert tree_from("scenario: s\ntree:\n  wait: 0\n").run() == (Status.SUCCESS, 1)


def test_a_wait_started_again_waits_again(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  repeat: {times: 3, child: {wait: 0.2}}\n")
    assert tree.run() == (Status.SUCCESS, 9)  # each start measures from its own start time


def _waits(tree: Any) -> list[tuple[float, dict[str, Any]]]:
    return [(event.sim_time_s, event.fields) for event in tree.events.of_kind("wait")]


def test_a_wait_is_logged_from_its_start_to_its_end_so_a_timeline_shows_it(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  sequence: [{wait: 0.5}, {wait: 0.2}]\n")
    assert tree.run() == (Status.SUCCESS, 8)
    (start, started), (end, ended), (_, again), _ = _waits(tree)
    assert started == {"node": "wait 0.5", "state": "started", "duration_s": 0.5, "waits_for": "time"}
    assert ended == {"node": "wait 0.5", "state": "ended", "outcome": "elapsed"}
    assert (start, round(end, 6)) == (0.0, 0.5) and again["node"] == "wait 0.2"


def test_a_timeout_is_logged_as_a_wait_for_its_child_that_ends_timed_out_or_with_the_child(
    tree_from: TreeFrom,
) -> None:
    slow = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 0.2, child: {wait: 1}}\n")
    assert slow.run()[0] is Status.FAILURE
    timeouts = [fields for _, fields in _waits(slow) if fields["node"].startswith("timeout")]
    assert timeouts[0] == {
        "node": "timeout",
        "state": "started",
        "duration_s": 0.2,
        "waits_for": "wait 1.0",
    }
    assert timeouts[1] == {"node": "timeout", "state": "ended", "outcome": "timed out"}
    inner = [fields for _, fields in _waits(slow) if fields["node"] == "wait 1.0"]
    assert inner[-1]["outcome"] == "interrupted"
    quick = tree_from("scenario: s\ntree:\n  timeout: {duration_s: 1, child: {wait: 0.2}}\n", name="quick.yaml")
    assert quick.run()[0] is Status.SUCCESS
    assert _waits(quick)[-1][1] == {"node": "timeout", "state": "ended", "outcome": "succeeded"}
