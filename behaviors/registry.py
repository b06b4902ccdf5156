"""The node registry: every node a scenario may name, assembled from the modules that define them.

Each node module declares its nodes where they are defined, in a module-level `NODE_SPECS` tuple; the registry
imports those modules (they import `specs`, never this module), so no import runs in a loop. Adding a node module
is one line in `NODE_MODULES`. The registry refuses a duplicate name (dm_control's task registry), so two modules
cannot silently claim the same node.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

from nicol.behaviors.specs import NodeKind, NodeSpec, RegistryError

# The modules of `nicol.behaviors` whose `NODE_SPECS` the project ships, in the order `nicol-app nodes` reads them.
NODE_MODULES: tuple[str, ...] = (
    "composites",
    "timing",
    "blackboard_nodes",
    "outcome_nodes",
    "human",
    "skill_leaves",
    "world_nodes",
    "operator_nodes",
)


@dataclass
class NodeRegistry:
    """The nodes a loader may build, by name."""

    specs: dict[str, NodeSpec] = field(default_factory=dict)

    def register(self, spec: NodeSpec) -> NodeSpec:
        if spec.name in self.specs:
            raise RegistryError(f"a node named {spec.name!r} is already registered")
        self.specs[spec.name] = spec
        return spec

    def get(self, name: str) -> NodeSpec:
        """The spec of a node by name; RegistryError for a name nobody registered."""
        if name not in self.specs:
            raise RegistryError(f"unknown node {name!r}")
        return self.specs[name]

    def __contains__(self, name: object) -> bool:
        return name in self.specs

    def names(self, kind: NodeKind | None = None) -> list[str]:
        return sorted(name for name, spec in self.specs.items() if kind is None or spec.kind == kind)


def node_specs(module_name: str) -> tuple[NodeSpec, ...]:
    """The `NODE_SPECS` a node module of `nicol.behaviors` declares."""
    module = importlib.import_module(f"nicol.behaviors.{module_name}")
    specs = getattr(module, "NODE_SPECS", None)
    if not isinstance(specs, tuple) or not all(isinstance(spec, NodeSpec) for spec in specs):
        raise RegistryError(f"nicol.behaviors.{module_name} declares no NODE_SPECS tuple of NodeSpec")
    return specs


def default_registry() -> NodeRegistry:
    """All nodes the project ships: composites, decorators, timing, blackboard, outcome and skill leaves."""
    registry = NodeRegistry()
    for module_name in NODE_MODULES:
        for spec in node_specs(module_name):
            registry.register(spec)
    return registry
