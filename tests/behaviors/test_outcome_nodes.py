"""`succeed`, `fail` and `note` answer on their first tick; a note is a study-log event at the robot's time."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from py_trees.common import Status

TreeFrom = Callable[..., Any]


def test_succeed_and_fail_answer_at_once(tree_from: TreeFrom) -> None:
    assert tree_from("scenario: s\ntree:\n  succeed:\n").run() == (Status.SUCCESS, 1)
    failing = tree_from("scenario: s\ntree:\n  fail:\n", name="fail.yaml")
    assert failing.run() == (Status.FAILURE, 1) and failing.root.feedback_message == "failed on purpose"


def test_a_multi_line_reason_is_one_line(tree_from: TreeFrom) -> None:
    tree = tree_from('scenario: s\ntree:\n  fail: "the cup\\n  fell over"\n')
    assert tree.tick() is Status.FAILURE and tree.root.feedback_message == "the cup fell over"


def test_a_note_is_recorded_at_the_robots_time(tree_from: TreeFrom) -> None:
    tree = tree_from("scenario: s\ntree:\n  sequence: [{wait: 0.2}, {note: {message: here, name: mark}}]\n")
    assert tree.run()[0] is Status.SUCCESS
    (note,) = tree.events.of_kind("note")
    assert note.fields == {"node": "mark", "message": "here"} and abs(note.sim_time_s - 0.2) < 1e-9
