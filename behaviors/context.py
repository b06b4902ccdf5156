"""What a running scenario's nodes share: the robot, the skills over it, the blackboard and the event record.

Nodes get the context in `setup()`, never in `__init__`, so a tree can be built and drawn without a robot.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any, TypeVar

import py_trees

from nicol.behaviors.specs import (
    BLACKBOARD_REF,
    WORLD_OBJECT,
    WRITES,
    NodeParams,
    ParamValues,
    TextKey,
    field_marker,
    param_of,
    parse_text,
    suggestion,
    takes_none,
    text_fields,
)
from nicol.config.errors import NicolError
from nicol.hardware.interfaces import Robot
from nicol.skills.toolbox import Skills

_RUN_NUMBERS = itertools.count(1)
ValuesT = TypeVar("ValuesT", bound=ParamValues)


class ScenarioRuntimeError(NicolError):
    """A running scenario met something its checks could not see before it started (a key never written)."""


class ParameterValueError(ScenarioRuntimeError):
    """A `$key` parameter whose blackboard value the node cannot take, found when the node starts: one line."""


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


def format_value(value: Any) -> str:
    """A blackboard value as a person reads it in a sentence: 3 (not 3.0), [0.55, -0.35], true, text as it is."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return format_value(value.tolist())
    if isinstance(value, float):
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{format_value(key)}: {format_value(item)}" for key, item in value.items()) + "}"
    return str(value)


def fill_text(text: str, blackboard: Blackboard) -> str:
    """A text parameter with each `${key}` replaced by the key's value (`$$` is a `$`); a whole `$key` is its value."""
    whole = BLACKBOARD_REF.match(text)
    if whole:
        return format_value(blackboard.get(whole.group(1)))
    try:
        parts = parse_text(text)
    except ValueError:  # refused by the checks before the run; kept as written if a caller skipped them
        return text
    return "".join(format_value(blackboard.get(part.key)) if isinstance(part, TextKey) else part for part in parts)


def resolve_params(
    params: NodeParams,
    values_model: type[ValuesT],
    blackboard: Blackboard,
    node: str,
    world_objects: Callable[[], Collection[str]] | None = None,
) -> ValuesT:
    """A node's parameters with every `$key` and `${key}` filled in and each blackboard value checked, as the
    node's values model (`values_model`: the same fields with the value types).

    A value the parameter cannot take (a `$key` holding text where a number belongs, a name no object has)
    raises ParameterValueError with one line naming the node, the parameter, the key and the value.
    `world_objects`, asked only for a node that names objects, answers the objects the backend knows (none: any).
    """
    resolved: dict[str, Any] = {}
    texts = set(text_fields(type(params)))
    for name, info in type(params).model_fields.items():
        if name == "name":
            continue
        raw = getattr(params, name)
        if field_marker(info, WRITES):
            resolved[name] = raw
            continue
        if name in texts and isinstance(raw, str):
            resolved[name] = fill_text(raw, blackboard)
            continue
        value = resolve(raw, blackboard)
        whole = BLACKBOARD_REF.match(raw) if isinstance(raw, str) else None
        param = param_of(info)
        if whole is not None and param is not None and not (value is None and takes_none(info)):
            try:
                value = param.check_value(value)
            except ValueError as error:
                raise ParameterValueError(f"{node}: {name} is {raw}, which holds {_shown(value)}: {error}") from None
        if world_objects is not None and field_marker(info, WORLD_OBJECT):
            _check_objects(node, name, raw, value, world_objects)
        resolved[name] = value
    return values_model.model_validate(resolved)


def _check_objects(node: str, name: str, raw: Any, value: Any, world_objects: Callable[[], Collection[str]]) -> None:
    """An object name (or list of names) a `$key` or a changed world made: one the backend does not know fails."""
    if isinstance(value, str):
        names = [value]
    elif isinstance(value, list | tuple):
        names = [item for item in value if isinstance(item, str)]
    else:
        return
    known = sorted(world_objects()) if names else []
    for item in names if known else []:
        if item not in known:
            came = f" ({raw})" if isinstance(raw, str) and BLACKBOARD_REF.match(raw) else ""
            raise ParameterValueError(
                f"{node}: {name}{came} names no object in the world: {item!r}{suggestion(item, known)} "
                f"(objects: {', '.join(known)})"
            )


def _shown(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else format_value(value)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass
class ScenarioContext:
    robot: Robot
    skills: Skills
    blackboard: Blackboard
    events: EventRecord
    capabilities: frozenset[str] = field(default_factory=frozenset)

    def now_s(self) -> float:
        return self.robot.clock.now_s()

    def world_objects(self) -> frozenset[str]:
        """The names of the objects the backend knows (empty where it knows none, as on a real robot)."""
        return frozenset(self.robot.object_states())
