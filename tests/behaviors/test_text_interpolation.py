"""Text that reads the blackboard: `${key}` in `say`, `note` and `fail` is filled in when the node starts."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.behaviors.context import format_value
from nicol.behaviors.scenario import load_scenario
from nicol.behaviors.specs import parse_text, text_reads
from nicol.config.loader import ConfigFileError

Write = Callable[..., Path]
TreeFrom = Callable[..., Any]


# the scenario's blackboard and notes -> the lines the notes wrote, in order
NOTES = [
    (
        "{round: 1, rounds: 3}",
        ['note: "Round ${round} of ${rounds}."', "add: {key: round}", 'note: "Round ${ round } of ${rounds}."'],
        ["Round 1 of 3.", "Round 2 of 3."],
    ),
    (
        "{round: 3.0, where: [0.55, -0.35], ok: true, who: P07}",
        ["note: $round", "note: $where", "note: $ok", "note: $who", 'note: "at ${where}, ${ok}"'],
        ["3", "[0.55, -0.35]", "true", "P07", "at [0.55, -0.35], true"],
    ),
    ("{n: 2}", ['note: "costs $5, $$n is ${n}, $${n} stays"', "note: $$n"], ["costs $5, $n is 2, ${n} stays", "$n"]),
]


@pytest.mark.parametrize(("blackboard", "steps", "lines"), NOTES, ids=["keys", "whole_values", "literal_dollar"])
def test_keys_in_a_note_are_filled_in_when_it_starts(
    tree_from: TreeFrom, blackboard: str, steps: list[str], lines: list[str]
) -> None:
    body = "".join(f"    - {step}\n" for step in steps)
    tree = tree_from(f"scenario: s\nblackboard: {blackboard}\ntree:\n  sequence:\n{body}")
    assert tree.run()[0] is Status.SUCCESS
    assert [str(event.fields["message"]) for event in tree.events.of_kind("note")] == lines


def test_fail_says_its_filled_in_reason(tree_from: TreeFrom) -> None:
    tree = tree_from('scenario: s\nblackboard: {tries: 4}\ntree:\n  fail: "gave up after ${tries} tries"\n')
    assert tree.tick() is Status.FAILURE
    assert tree.root.feedback_message == "gave up after 4 tries"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('"Round $round."', "3:3: tree.note.message: write ${round} to put the value of 'round' here"),
        ('"Round ${round."', "3:3: tree.note.message: '${' is not closed with '}'"),
        ('"Round ${2nd}."', "3:3: tree.note.message: '${2nd}' is not a blackboard key"),
    ],
)
def test_a_malformed_dollar_in_text_is_refused_at_its_line(write: Write, text: str, expected: str) -> None:
    path = write(f"scenario: s\ntree:\n  note: {text}\nblackboard: {{round: 1}}\n")
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
    (issue,) = caught.value.issues
    assert f"{issue.line}:{issue.column}: {issue.field}: {issue.message}".startswith(expected), str(issue)


@pytest.mark.parametrize(
    "node", ['note: "Round ${round}."', "note: $round", 'say: "Round ${round}."', 'fail: "after ${round}"']
)
def test_a_key_in_text_read_before_it_is_written_is_refused(write: Write, node: str) -> None:
    path = write(f"scenario: s\ntree:\n  sequence:\n    - {node}\n    - set: {{key: round, value: 1}}\n")
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
    (issue,) = caught.value.issues
    assert issue.message == "blackboard key 'round' is read here before any node writes it"


def test_the_text_grammar() -> None:
    assert text_reads("Round ${round} of ${ rounds }, $$x ${round}") == ["round", "rounds", "round"]
    assert text_reads("$round") == ["round"] and text_reads("$$round") == []
    assert parse_text("a $5 b $$ c $") == ["a $5 b ", "$", " c $"]


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (3.0, "3"),
        (3, "3"),
        (0.1, "0.1"),
        (-0.35, "-0.35"),
        ([0.55, -0.35], "[0.55, -0.35]"),
        ((1.0, 2.5), "[1, 2.5]"),
        (np.array([0.5, 1.0]), "[0.5, 1]"),
        (np.float64(2.0), "2"),
        (True, "true"),
        (None, "null"),
        ("text", "text"),
        ({"a": 1.0}, "{a: 1}"),
    ],
)
def test_values_read_as_a_person_wrote_them(value: Any, text: str) -> None:
    assert format_value(value) == text
