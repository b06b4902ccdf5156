"""Fixtures shared by the app tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import py_trees
import pytest

from nicol.hardware.sim.robot import SimRobot

CallRecorder = Callable[[Any, str], list[tuple[Any, ...]]]


@pytest.fixture
def record_calls(monkeypatch: pytest.MonkeyPatch) -> CallRecorder:
    """`record_calls(owner, name)`: each call of `owner.name` is still made, and its arguments are listed."""

    def record(owner: Any, name: str) -> list[tuple[Any, ...]]:
        calls: list[tuple[Any, ...]] = []
        real = getattr(owner, name)

        def recording(*args: Any) -> Any:
            calls.append(args)
            return real(*args)

        monkeypatch.setattr(owner, name, recording)
        return calls

    return record


@pytest.fixture
def sim_disconnects(record_calls: CallRecorder) -> list[tuple[Any, ...]]:
    """One entry per `SimRobot.disconnect` call, which still disconnects: a test checks the robot was let go."""
    return record_calls(SimRobot, "disconnect")


@pytest.fixture
def failing_tree_setup(monkeypatch: pytest.MonkeyPatch) -> Callable[[Exception], None]:
    """`failing_tree_setup(error)`: from now on a tree's `setup()` raises `error` (a node that cannot load)."""

    def fail_with(error: Exception) -> None:
        def broken_setup(tree: object, **kwargs: object) -> None:
            raise error

        monkeypatch.setattr(py_trees.trees.BehaviourTree, "setup", broken_setup)

    return fail_with
