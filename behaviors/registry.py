"""The node registry: every node a scenario may name, with its typed parameters and the blackboard keys it uses.

A node's parameters are a pydantic model, so the loader validates them with line numbers, `nicol-app schema`
publishes them as JSON Schema and `nicol-app nodes` documents them. Blackboard use is read off the parameters:
a string value `$key` reads `key`; a field marked `writes=True` names a key the node writes. The registry
refuses a duplicate name (dm_control's task registry), so two rooms cannot silently claim the same node.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import py_trees
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.errors import NicolError

NodeKind = Literal["leaf", "composite", "decorator"]
BLACKBOARD_REF = re.compile(r"^\$([A-Za-z_][A-Za-z0-9_]*)$")
KEY_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
KEY_REGEX = re.compile(KEY_PATTERN)

# A parameter given either as a value or as `$key`, read from the blackboard when the node starts.
BlackboardKey = str


class RegistryError(NicolError):
    """A node registered twice, or looked up under a name nobody registered."""


class NodeParams(BaseModel):
    """Base of every node's parameters: unknown keys are errors; `name` labels the node in displays and logs."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str | None = Field(None, description="label shown in the tree display and the study log")


def output_key(default: str, description: str) -> Any:
    """A parameter naming the blackboard key a node writes its result to."""
    return Field(default, pattern=KEY_PATTERN, description=description, json_schema_extra={"writes": True})


def blackboard_reads(value: Any) -> Iterator[str]:
    """Every `$key` inside a parameter value (nested lists and mappings included)."""
    if isinstance(value, str):
        found = BLACKBOARD_REF.match(value)
        if found:
            yield found.group(1)
    elif isinstance(value, Mapping):
        for item in value.values():
            yield from blackboard_reads(item)
    elif isinstance(value, list | tuple):
        for item in value:
            yield from blackboard_reads(item)


def written_keys(params: NodeParams) -> list[str]:
    keys = []
    for name, info in type(params).model_fields.items():
        extra = info.json_schema_extra
        if isinstance(extra, dict) and extra.get("writes"):
            value = getattr(params, name)
            if isinstance(value, str):
                keys.append(value)
    return keys


# build(label, params, children) -> the py_trees behaviour; children are already built.
NodeBuilder = Callable[[str, Any, Sequence[py_trees.behaviour.Behaviour]], py_trees.behaviour.Behaviour]


@dataclass(frozen=True)
class NodeSpec:
    """One kind of node: what it is called, what it takes, what it needs from the robot."""

    name: str
    kind: NodeKind
    summary: str
    params: type[NodeParams]
    build: NodeBuilder
    requires: frozenset[str] = frozenset()  # robot capabilities, e.g. "arms", "cameras", "sim_person"
    child_fields: tuple[str, ...] = ()  # parameter fields holding child nodes (decorators, guards)
    optional_children: tuple[str, ...] = ()  # child fields that may be left out
    extra_writes: Callable[[Any], list[str]] | None = None  # keys written beyond the output fields
    extra_reads: Callable[[Any], list[str]] | None = None  # keys read beyond the `$key` values
    shorthand: str | None = None  # the parameter a bare value sets: `say: Hello` means `say: {text: Hello}`
    cue: str | None = None  # the kind of cue the node emits: gaze, expression, utterance, motion

    def reads(self, params: NodeParams) -> list[str]:
        keys = list(blackboard_reads(params.model_dump()))
        if self.extra_reads is not None:
            keys.extend(self.extra_reads(params))
        return keys

    def writes(self, params: NodeParams) -> list[str]:
        keys = written_keys(params)
        if self.extra_writes is not None:
            keys.extend(self.extra_writes(params))
        return keys


@dataclass
class NodeRegistry:
    specs: dict[str, NodeSpec] = field(default_factory=dict)

    def register(self, spec: NodeSpec) -> NodeSpec:
        if spec.name in self.specs:
            raise RegistryError(f"a node named {spec.name!r} is already registered")
        self.specs[spec.name] = spec
        return spec

    def get(self, name: str) -> NodeSpec:
        spec = self.specs.get(name)
        if spec is None:
            raise RegistryError(f"unknown node {name!r}")
        return spec

    def __contains__(self, name: object) -> bool:
        return name in self.specs

    def names(self, kind: NodeKind | None = None) -> list[str]:
        return sorted(name for name, spec in self.specs.items() if kind is None or spec.kind == kind)


def default_registry() -> NodeRegistry:
    """All nodes the project ships: composites, decorators, timing, blackboard and skill leaves."""
    from nicol.behaviors import composites, human, skill_leaves, utility, world_nodes

    registry = NodeRegistry()
    for module in (composites, utility, human, skill_leaves, world_nodes):
        module.register(registry)
    return registry
