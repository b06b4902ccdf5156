"""Scenario files: what a person writes is checked before anything moves, every mistake at its line."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.behaviors.scenario import load_scenario
from nicol.hardware.config_loader import ConfigFileError

Write = Callable[..., Path]


def _errors(path: Path, **options: object) -> list[str]:
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path, **options)  # type: ignore[arg-type]
    return [str(issue).split(": ", 1)[0].rsplit("/", 1)[-1] + ": " + str(issue).split(": ", 1)[1]
            for issue in caught.value.issues]  # fmt: skip


def test_a_good_file_loads_with_shorthands_subtrees_and_includes(write: Write) -> None:
    write("subtrees:\n  pause:\n    wait: 0.2\n", "library.yaml")
    path = write(
        "scenario: good\n"
        "include: [library.yaml]\n"
        "blackboard: {rounds: 2}\n"
        "subtrees:\n"
        "  count:\n"
        "    add: {key: rounds, amount: -1}\n"
        "tree:\n"
        "  sequence:\n"
        "    - subtree: pause\n"
        "    - subtree: {use: count}\n"
        "    - note: counted\n"
        "    - timeout: {duration_s: 1, child: {wait: 0.5}}\n"
    )
    scenario = load_scenario(path)
    assert [node.label for node in scenario.nodes()] == [
        "sequence",
        "pause",
        "count",
        "note 'counted'",
        "timeout",
        "wait 0.5",
    ]
    assert scenario.root.children[0].where.source.endswith("library.yaml")
    assert len(scenario.sha256) == 64 and len(scenario.files) == 2


def test_unknown_nodes_and_keys_are_named_with_a_suggestion(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - sey: hi\n    - wait: {duraton_s: 1}\n")
    errors = _errors(path)
    assert errors[0] == "scenario.yaml:4:7: tree.sequence[0].sey: unknown node 'sey'; did you mean 'set'?"
    assert any(
        "5:14: tree.sequence[1].wait.duraton_s: unknown key 'duraton_s', did you mean 'duration_s'?" in e
        for e in errors
    )


def test_a_wrong_type_or_range_names_the_field(write: Write) -> None:
    path = write("scenario: s\ntree:\n  timeout:\n    duration_s: soon\n    child: {succeed: }\n")
    assert _errors(path) == ["scenario.yaml:4:5: tree.timeout.duration_s: expected a number > 0 or `$key`, got 'soon'"]


def test_a_missing_child_and_an_empty_list_are_refused(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - retry: {attempts: 2}\n    - selector: []\n")
    errors = _errors(path)
    assert errors[0].startswith("scenario.yaml:4:7: tree.sequence[0].retry: retry needs `child:`")
    assert errors[1].startswith("scenario.yaml:5:7: tree.sequence[1].selector: selector needs a non-empty list")


def test_a_node_with_two_keys_hints_at_indentation(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - wait: 1\n      note: hi\n")
    (error,) = _errors(path)
    expected = "a node is a mapping with one key, its type (and optionally `name:`); got keys wait, note"
    assert f"{expected} (is a child indented too far?)" in error


def test_a_key_read_before_any_node_writes_it_is_refused(write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {a: 1}\ntree:\n  sequence:\n"
        "    - check: {value: $a}\n    - check: {value: $position}\n    - set: {key: position, value: 1}\n"
        "    - check: {value: $position}\n"
    )
    assert _errors(path) == [
        "scenario.yaml:6:7: tree.sequence[1].check: blackboard key 'position' is read here before any node writes it"
    ]


def test_a_subtree_that_uses_itself_and_a_file_that_includes_itself(write: Write) -> None:
    write("include: [b.yaml]\nsubtrees: {}\n", "a.yaml")
    write("include: [a.yaml]\nsubtrees: {}\n", "b.yaml")
    path = write(
        "scenario: s\ninclude: [a.yaml]\nsubtrees:\n  loop:\n    sequence: [{subtree: loop}]\ntree: {subtree: loop}\n"
    )
    errors = _errors(path)
    assert any("b.yaml:1:11: include[0]: the file includes itself (a.yaml -> b.yaml -> a.yaml)" in e for e in errors)
    assert any(
        "5:17: subtrees.loop.sequence[0].subtree: subtree 'loop' uses itself (loop -> loop)" in e for e in errors
    )


def test_unknown_subtree_and_missing_include(write: Write) -> None:
    path = write("scenario: s\ninclude: [nowhere.yaml]\ntree: {subtree: greet}\n")
    errors = _errors(path)
    assert errors[0].startswith("scenario.yaml:2:11: include[0]: included file 'nowhere.yaml' does not exist")
    assert errors[1] == "scenario.yaml:3:8: tree.subtree: unknown subtree 'greet' (known: none defined)"


def test_an_unused_subtree_is_checked_too(write: Write) -> None:
    path = write("scenario: s\nsubtrees:\n  spare: {wait: -2}\ntree: {succeed: }\n")
    assert _errors(path) == [
        "scenario.yaml:3:11: subtrees.spare.wait.duration_s: Input should be greater than or equal to 0, got -2"
    ]


def test_a_node_the_backend_lacks_is_refused(write: Write) -> None:
    path = write("scenario: s\ntree: {wait_for_take: right}\n")
    assert _errors(path, backend="bare", capabilities=frozenset({"arms"})) == [
        "scenario.yaml:2:8: tree.wait_for_take: node 'wait_for_take' needs hands, which the bare backend lacks"
    ]


def test_yaml_syntax_errors_keep_their_position(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence: [wait: 1\n")
    (error,) = _errors(path)
    assert error.startswith("scenario.yaml:4:1: YAML syntax:")


def test_a_name_beside_the_type_labels_the_node(write: Write) -> None:
    path = write("scenario: s\ntree:\n  name: main\n  sequence:\n    - name: pause\n      wait: 0.1\n")
    scenario = load_scenario(path)
    assert [node.label for node in scenario.nodes()] == ["main", "pause"]
