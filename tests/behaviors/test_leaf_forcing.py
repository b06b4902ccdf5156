"""The operator forces a leaf through `Forcible.force`: the forced status answers its next tick, its own `update`
answers again afterwards, what it drives is cancelled, and nothing of the node (class, methods) is replaced."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

from nicol.behaviors.leaf import Forcible
from nicol.behaviors.registry import default_registry

Harness = Callable[..., Any]


def test_every_leaf_a_scenario_may_name_can_be_forced() -> None:
    leaves = [spec for spec in default_registry().specs.values() if spec.kind == "leaf"]
    assert len(leaves) > 20
    assert [spec.name for spec in leaves if not issubclass(spec.node, Forcible)] == []


@pytest.mark.parametrize(("status", "message"), [(Status.SUCCESS, "skipped by the operator"), (Status.FAILURE, "x")])
def test_a_forced_skill_leaf_answers_once_and_cancels_what_it_drives(
    leaf_harness: Harness, status: Status, message: str
) -> None:
    harness = leaf_harness("say", {"text": "Hello"})
    harness.action_ticks = 50
    assert harness.tick() is Status.RUNNING
    node = harness.node
    before = (type(node), dict(vars(type(node))), set(vars(node)))
    node.force(status, message)
    assert harness.actions[0].cancelled
    assert (type(node), dict(vars(type(node)))) == before[:2]  # no method replaced, on the node or its class
    assert set(vars(node)) - before[2] == {"_forced"}  # only the forced answer is kept, as data
    assert harness.tick() is status and node.feedback_message == message
    assert harness.tick() is Status.RUNNING  # its next activation is its own again: a fresh skill call
    assert len(harness.actions) == 2 and not harness.actions[1].cancelled


def test_a_forced_wait_succeeds_at_its_next_tick_only(leaf_harness: Harness) -> None:
    harness = leaf_harness("wait", {"duration_s": 10.0})
    assert harness.tick() is Status.RUNNING
    harness.node.force(Status.SUCCESS, "succeeded by the operator")
    assert harness.tick() is Status.SUCCESS
    assert harness.tick() is Status.RUNNING  # waits again, on its own
    assert isinstance(harness.node, Forcible)
