"""Scenario files that load: shorthands, subtrees, includes and labels; the tree built from them, with each
`if_capable` replaced by the branch the backend can run (the refusals are in test_loader_errors)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.behaviors.composites import ClockTimeout, SequenceNode
from nicol.behaviors.scenario import build_tree, load_scenario
from nicol.behaviors.timing import Wait

Write = Callable[..., Path]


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


def test_a_name_beside_the_type_labels_the_node(write: Write) -> None:
    path = write("scenario: s\ntree:\n  name: main\n  sequence:\n    - name: pause\n      wait: 0.1\n")
    scenario = load_scenario(path)
    assert [node.label for node in scenario.nodes()] == ["main", "pause"]


def test_the_tree_is_built_from_the_node_classes_with_their_labels(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - timeout: {duration_s: 1, child: {wait: 0.5}}\n")
    root = build_tree(load_scenario(path).root)
    assert isinstance(root, SequenceNode) and root.name == "sequence"
    (timeout,) = root.children
    assert isinstance(timeout, ClockTimeout) and isinstance(timeout.decorated, Wait)
    assert timeout.decorated.name == "wait 0.5"


IF_CAPABLE = "scenario: s\ntree:\n  if_capable:\n    child: {note: seen}\n    otherwise: {locate: grasp_object}\n"


@pytest.mark.parametrize(
    ("capabilities", "chosen"),
    [(None, "note 'seen'"), (frozenset(), "note 'seen'"), (frozenset({"head", "cameras"}), "note 'seen'")],
)
def test_if_capable_becomes_a_branch_the_backend_can_run(
    write: Write, capabilities: frozenset[str] | None, chosen: str
) -> None:
    assert build_tree(load_scenario(write(IF_CAPABLE)).root, capabilities).name == chosen


def test_if_capable_falls_back_when_the_backend_lacks_what_the_child_needs(write: Write) -> None:
    text = "scenario: s\ntree:\n  if_capable:\n    child: {locate: grasp_object}\n    otherwise: {note: blind}\n"
    path = write(text)
    assert build_tree(load_scenario(path).root, frozenset({"arms"})).name == "note 'blind'"
    assert build_tree(load_scenario(path).root, frozenset({"head", "cameras"})).name == "locate 'grasp_object'"
