"""What a running scenario's nodes share: the robot, the skills over it, the blackboard and the event record.

Nodes get the context in `setup()`, never in `__init__`, so a tree can be built and drawn without a robot.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import py_trees

from nicol.behaviors.registry import BLACKBOARD_REF
from nicol.hardware.errors import NicolError
from nicol.hardware.interfaces import Robot
from nicol.skills.toolbox import Skills

_RUN_NUMBERS = itertools.count(1)


class ScenarioRuntimeError(NicolError):
    """A running scenario met something its checks could not see before it started (a key never written)."""


@dataclass(frozen=True)
class ScenarioEvent:
    """One entry of a run's record: a leaf starting or ending, a cue, a human event, a status change."""

    kind: str  # leaf_start, leaf_end, cue, human, status
    sim_time_s: float
    fields: dict[str, Any]


class EventRecord:
    """Every event of a run, in order; listeners (the study log, the live display) see each as it happens."""

    def __init__(self, now_s: Callable[[], float]) -> None:
        self._now_s = now_s
        self.events: list[ScenarioEvent] = []
        self._listeners: list[Callable[[ScenarioEvent], None]] = []

    def listen(self, listener: Callable[[ScenarioEvent], None]) -> None:
        self._listeners.append(listener)

    def record(self, kind: str, **fields: Any) -> ScenarioEvent:
        event = ScenarioEvent(kind, self._now_s(), fields)
        self.events.append(event)
        for listener in self._listeners:
            listener(event)
        return event

    def of_kind(self, kind: str) -> list[ScenarioEvent]:
        return [event for event in self.events if event.kind == kind]


class Blackboard:
    """The run's blackboard: py_trees storage under a namespace of its own, so two runs never share keys."""

    def __init__(self, initial: dict[str, Any] | None = None) -> None:
        self.namespace = f"/nicol_run_{next(_RUN_NUMBERS)}"
        self._client = py_trees.blackboard.Client(name="scenario", namespace=self.namespace)
        for key, value in (initial or {}).items():
            self.set(key, value)

    def _register(self, key: str) -> None:
        if not self._client.is_registered(key):
            self._client.register_key(key, access=py_trees.common.Access.WRITE)

    def set(self, key: str, value: Any) -> None:
        self._register(key)
        self._client.set(key, value)

    def has(self, key: str) -> bool:
        self._register(key)
        return bool(self._client.exists(key))

    def get(self, key: str) -> Any:
        if not self.has(key):
            raise ScenarioRuntimeError(f"blackboard key {key!r} was read before any node wrote it")
        return self._client.get(key)

    def snapshot(self) -> dict[str, Any]:
        prefix = self.namespace + "/"
        storage = py_trees.blackboard.Blackboard.storage
        return {key[len(prefix) :]: value for key, value in storage.items() if key.startswith(prefix)}

    def clear(self) -> None:
        prefix = self.namespace + "/"
        for key in [key for key in py_trees.blackboard.Blackboard.storage if key.startswith(prefix)]:
            py_trees.blackboard.Blackboard.unset(key)


def resolve(value: Any, blackboard: Blackboard) -> Any:
    """A parameter with every `$key` replaced by the blackboard's value, read when the node starts."""
    if isinstance(value, str):
        found = BLACKBOARD_REF.match(value)
        return blackboard.get(found.group(1)) if found else value
    if isinstance(value, dict):
        return {name: resolve(item, blackboard) for name, item in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(resolve(item, blackboard) for item in value)
    return value


@dataclass
class ScenarioContext:
    robot: Robot
    skills: Skills
    blackboard: Blackboard
    events: EventRecord
    capabilities: frozenset[str] = field(default_factory=frozenset)

    def now_s(self) -> float:
        return self.robot.clock.now_s()
