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
