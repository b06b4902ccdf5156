"""Load-time checks of what the object nodes say about the declared objects, before anything moves.

Two mistakes a run would otherwise find only once NICOL has begun (announced the pick-up, moved an arm):
- a node's written `height_m` / `radius_m` that disagree with the object's `world.objects` declaration (the
  declaration's size is the one planned with), reported at the parameter;
- a declared object that no grasp holds (`nicol.skills.grasp_poses.graspable_problem`: too low, too narrow or too
  wide for the hand), named by a node that grasps it (`needs_graspable`: grasp, pick_up, reach, place; not the
  question `can_reach`), reported at the object's entry in `world.objects`.
A `$key` object or size waits for the run, where the node fails with the same reason.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from nicol.behaviors.skill_leaves import ObjectParams, declared_size_problem
from nicol.behaviors.specs import BLACKBOARD_REF, NodeParams, NodeSpec
from nicol.config.loader import ConfigIssue, SourceMap
from nicol.hardware.world import ObjectConfig
from nicol.skills.grasp_poses import graspable_problem


class _Where(Protocol):
    @property
    def source(self) -> str: ...
    @property
    def line(self) -> int: ...


class NodeDef(Protocol):
    """A checked node as the loader holds it (`nicol.behaviors.scenario.NodeDef`), as far as these checks read it."""

    @property
    def spec(self) -> NodeSpec: ...
    @property
    def params(self) -> NodeParams: ...
    @property
    def where(self) -> _Where: ...
    def issue(self, parameter: str, message: str) -> ConfigIssue: ...


def _literal_object(node: NodeDef) -> str | None:
    """The object a node names when written as a name (not a `$key`), else None."""
    name = getattr(node.params, "object", None)
    if not isinstance(name, str) or BLACKBOARD_REF.match(name):
        return None
    return name


def _size(value: object) -> float | None:
    return value if isinstance(value, float) else None  # a `$key` (a str) waits for the run


def check_objects(
    nodes: Iterable[NodeDef], objects: list[ObjectConfig] | None, source_map: SourceMap
) -> list[ConfigIssue]:
    """The object nodes' sizes against the declarations, and the declared objects they grasp that no grasp holds
    (`objects`: `world.objects` as written, None when the file declares none; `source_map`: the scenario file's)."""
    declared = {item.name: (index, item) for index, item in enumerate(objects or [])}
    issues: list[ConfigIssue] = []
    refused: set[str] = set()
    for node in nodes:
        name = _literal_object(node)
        if name is None or name not in declared:
            continue  # an unknown name is `check_names`' to report
        index, config = declared[name]
        params = node.params
        if isinstance(params, ObjectParams):
            disagreement = declared_size_problem(config, _size(params.height_m), _size(params.radius_m))
            if disagreement is not None:
                issues.append(node.issue(*disagreement))
        if getattr(node.spec.node, "needs_graspable", False) and name not in refused:
            problem = graspable_problem(config)
            if problem is not None:
                refused.add(name)
                same_file = node.where.source == source_map.source_name
                where = f"line {node.where.line}" if same_file else str(node.where)
                names_it = f"`{node.spec.name}` at {where} grasps it"
                issues.append(source_map.issue(("world", "objects", index), f"{problem} ({names_it})"))
    return issues
