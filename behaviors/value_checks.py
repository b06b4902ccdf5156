"""Blackboard values checked against every parameter that reads them, before anything moves.

A node checks what a `$key` holds when it starts (`context.resolve_params`); a value that cannot do there fails the
node in the middle of a run, and a selector may then take a branch nobody meant. Most of those values are known
before the run: the scenario's starting values (`blackboard:`), a study condition's overrides, `run --set`, and
what a `set` of a literal writes. This module checks each against the same value type, at load time:

- a starting value, against every read that no node writing the key comes before (in tree order, the order
  `check_blackboard` uses): those reads see it;
- a value a node writes where the value is known (`NodeSpec.written_values`: a `set` of a literal), against the
  reads after it, up to the next node writing the key; a written value not known (a skill's output) is left to
  the node that reads it.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from nicol.behaviors.context import format_value
from nicol.behaviors.specs import (
    BLACKBOARD_REF,
    WORLD_OBJECT,
    WRITES,
    NodeParams,
    NodeSpec,
    Param,
    field_marker,
    param_of,
    suggestion,
    takes_none,
)
from nicol.config.loader import ConfigIssue

_UNIT = re.compile(r"\[([A-Za-z/%]{1,8})\]")  # `[s]`, `[m]`, `[rad/s]` in a parameter's description
MAX_SHOWN_CHARS = 60


class NodeDef(Protocol):
    """A checked node as the loader keeps it (`scenario.NodeDef`): what these checks read of it."""

    @property
    def spec(self) -> NodeSpec: ...

    @property
    def params(self) -> NodeParams: ...

    def issue(self, parameter: str, message: str) -> ConfigIssue: ...

    def walk(self) -> Iterator[NodeDef]: ...


@dataclass(frozen=True)
class KeyRead:
    """One parameter of one node written as a whole `$key`: the value the key holds must suit it."""

    key: str
    node: NodeDef
    parameter: str
    param: Param | None
    unit: str  # from the parameter's description, when its value type does not say it: "[s]"
    world_object: bool  # names an object of the world
    may_be_none: bool

    def place(self, shown_from: str | None) -> str:
        """Where the read is written: `line 12` in the file the message is about, else `file:12`."""
        at = self.node.issue(self.parameter, "")
        return f"line {at.line}" if at.source == shown_from else f"{at.source}:{at.line}"

    def refusal(self, value: Any, objects: Sequence[str]) -> str | None:
        """Why the parameter cannot take `value` (`which takes a number > 0 [s]`), or None when it can."""
        if value is None and self.may_be_none:
            return None
        if self.param is not None:
            try:
                value = self.param.check_value(value)
            except ValueError:
                return f"which takes {self._takes()}{self.unit}{self._nearest(value)}"
        for name in _names(value) if self.world_object and objects else []:
            if name not in objects:
                listed = ", ".join(objects)
                return f"which names an object of the world{suggestion(name, objects)} (world.objects: {listed})"
        return None

    def _takes(self) -> str:
        """What the parameter takes, its names listed where its description leaves them out."""
        assert self.param is not None
        what, names = self.param.what, self.param.names
        if not names or all(name in what for name in names):
            return what
        listed = ", ".join(names)
        return f"{what} ({listed})" if self.param.takes_text else f"{what}, or a {self.param.kind} ({listed})"

    def _nearest(self, value: Any) -> str:
        names = self.param.names if self.param is not None else ()
        return suggestion(value, names) if isinstance(value, str) and names else ""


@dataclass(frozen=True)
class ValueProblem:
    """A value some parameter cannot take: `key` is the blackboard key, `message` says where it is used and why."""

    key: str
    message: str


@dataclass(frozen=True)
class WrittenValueProblem:
    """A known written value (a `set` of a literal) some later parameter cannot take, at the writer's value."""

    writer: NodeDef
    parameter: str  # the writer's parameter that holds the value
    key: str
    message: str


def _names(value: Any) -> list[str]:
    """The object names a value holds: itself, or the texts of a list."""
    if isinstance(value, str):
        return [value]
    return [item for item in value if isinstance(item, str)] if isinstance(value, list | tuple) else []


def shown_value(value: Any) -> str:
    """A value as a message quotes it: text in quotes, everything else as a person writes it."""
    text = repr(value) if isinstance(value, str) else format_value(value)
    return text if len(text) <= MAX_SHOWN_CHARS else text[: MAX_SHOWN_CHARS - 3] + "..."


def key_reads(node: NodeDef) -> Iterator[KeyRead]:
    """The node's parameters written as a whole `$key` (a key inside a text or a list is not one value)."""
    for name, info in type(node.params).model_fields.items():
        raw = getattr(node.params, name)
        found = BLACKBOARD_REF.match(raw) if name != "name" and isinstance(raw, str) else None
        if found is None or field_marker(info, WRITES):
            continue
        param = param_of(info)
        unit = ""
        if param is not None and "[" not in param.what:
            units = _UNIT.findall(info.description or "")
            unit = f" [{units[-1]}]" if units and units[-1] not in param.what.split() else ""
        yield KeyRead(found.group(1), node, name, param, unit, field_marker(info, WORLD_OBJECT), takes_none(info))


def _misuse(value: Any, read: KeyRead, objects: Sequence[str], shown_from: str | None) -> str | None:
    """`'15 s' is used as timeout.duration_s (line 9), which takes a number > 0 [s]`, or None when it does."""
    why = read.refusal(value, objects)
    if why is None:
        return None
    use = f"{read.node.spec.name}.{read.parameter}"
    return f"{shown_value(value)} is used as {use} ({read.place(shown_from)}), {why}"


def start_value_problems(
    root: NodeDef, values: Mapping[str, Any], objects: Sequence[str], shown_from: str | None
) -> list[ValueProblem]:
    """Each starting value against every read that no writer of its key comes before, in tree order.

    `shown_from` is the file the messages are reported in (a use written there is `line N`, elsewhere `file:N`).
    """
    problems: list[ValueProblem] = []
    written: set[str] = set()
    seen: set[tuple[str, str]] = set()  # a subtree used twice is one use
    for node in root.walk():
        for read in key_reads(node):
            if read.key in values and read.key not in written:
                message = _misuse(values[read.key], read, objects, shown_from)
                if message is not None and (read.key, message) not in seen:
                    seen.add((read.key, message))
                    problems.append(ValueProblem(read.key, message))
        written.update(node.spec.writes(node.params))
    return problems


def written_value_problems(root: NodeDef, objects: Sequence[str]) -> list[WrittenValueProblem]:
    """Each value a node writes that is known before the run, against the reads after it until the key is written
    again."""
    problems: list[WrittenValueProblem] = []
    known: dict[str, tuple[NodeDef, str, Any]] = {}  # key -> the writer, its parameter and the value, while known
    seen: set[tuple[str, int, int, str]] = set()
    for node in root.walk():
        for read in key_reads(node):
            if read.key not in known:
                continue
            writer, parameter, value = known[read.key]
            at = writer.issue(parameter, "")
            message = _misuse(value, read, objects, at.source)
            spot = (at.source, at.line, at.column, message or "")
            if message is not None and spot not in seen:
                seen.add(spot)
                problems.append(WrittenValueProblem(writer, parameter, read.key, f"written to {read.key}: {message}"))
        values = node.spec.written_values(node.params)
        for key in node.spec.writes(node.params):
            if key in values:
                known[key] = (node, *values[key])
            else:
                known.pop(key, None)
    return problems
