"""The registry: assembled from the node modules without an import loop, every node described by its own class's
docstring, names unique, and a module that declares no specs named."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import sys
import types
from pathlib import Path

import py_trees
import pytest

import nicol.behaviors
from nicol.behaviors.reference import node_reference
from nicol.behaviors.registry import NODE_MODULES, NodeRegistry, default_registry, node_specs
from nicol.behaviors.specs import NodeParams, NodeSpec, RegistryError, docstring_summary, leaf_spec
from nicol.behaviors.timing import Wait, WaitParams

PACKAGE = "nicol.behaviors"
MODULES = sorted(info.name for info in pkgutil.iter_modules(nicol.behaviors.__path__))


def _imported_modules(module: str) -> set[str]:
    """The modules of the package a module imports anywhere in it (inside functions too)."""
    source = Path(importlib.import_module(f"{PACKAGE}.{module}").__file__ or "").read_text(encoding="utf-8")
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module == PACKAGE:
            found.update(alias.name for alias in node.names if alias.name in MODULES)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(PACKAGE + "."):
            found.add((node.module or "").split(".")[2])
        elif isinstance(node, ast.Import):
            found.update(alias.name.split(".")[2] for alias in node.names if alias.name.startswith(PACKAGE + "."))
    return found - {module}


def _a_loop(graph: dict[str, set[str]]) -> list[str] | None:
    """One import loop of the graph as the modules along it, or None when there is none."""
    done: set[str] = set()

    def visit(module: str, path: list[str]) -> list[str] | None:
        if module in path:
            return [*path[path.index(module) :], module]
        if module in done:
            return None
        for imported in sorted(graph.get(module, ())):
            loop = visit(imported, [*path, module])
            if loop is not None:
                return loop
        done.add(module)
        return None

    for module in sorted(graph):
        loop = visit(module, [])
        if loop is not None:
            return loop
    return None


def test_the_behaviors_modules_import_one_another_without_a_loop() -> None:
    graph = {module: _imported_modules(module) for module in MODULES}
    graph["registry"] |= set(NODE_MODULES)  # imported by name when the default registry is assembled
    assert _a_loop(graph) is None, " -> ".join(_a_loop(graph) or [])
    assert all("registry" not in graph[module] for module in NODE_MODULES)  # node modules import `specs` only


def test_the_loop_finder_finds_a_loop() -> None:
    assert _a_loop({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _a_loop({"a": {"b"}, "b": set()}) is None


def test_every_module_that_declares_nodes_is_registered() -> None:
    declaring = [name for name in MODULES if hasattr(importlib.import_module(f"{PACKAGE}.{name}"), "NODE_SPECS")]
    assert sorted(NODE_MODULES) == declaring


def test_every_node_is_described_by_its_own_docstring_in_the_reference() -> None:
    registry = default_registry()
    reference = node_reference(registry)
    for name in registry.names():
        spec = registry.get(name)
        own = vars(spec.node).get("__doc__") if isinstance(spec.node, type) else spec.node.__doc__
        assert own, f"{name}: {spec.node.__qualname__} has no docstring of its own"
        assert spec.summary == " ".join(inspect.cleandoc(own).split("\n\n")[0].split())
        assert f"### `{name}`\n\n{spec.summary}\n" in reference


def test_every_node_class_of_the_package_has_a_docstring() -> None:
    undocumented = [
        f"{module}.{name}"
        for module in MODULES
        for name, value in vars(importlib.import_module(f"{PACKAGE}.{module}")).items()
        if isinstance(value, type)
        and issubclass(value, py_trees.behaviour.Behaviour)
        and value.__module__ == f"{PACKAGE}.{module}"
        and not vars(value).get("__doc__")
    ]
    assert undocumented == []


def test_an_inherited_docstring_does_not_describe_a_node() -> None:
    class Quiet(Wait):
        pass

    with pytest.raises(RegistryError, match="Quiet has no docstring"):
        docstring_summary(Quiet)
    assert docstring_summary(Wait) == "Wait for a time on the robot's clock."


def test_a_node_named_twice_is_refused_and_an_unknown_name_is_named() -> None:
    registry = NodeRegistry()
    spec = leaf_spec("pause", Wait, WaitParams)
    registry.register(spec)
    with pytest.raises(RegistryError, match="a node named 'pause' is already registered"):
        registry.register(spec)
    with pytest.raises(RegistryError, match="unknown node 'paws'"):
        registry.get("paws")
    assert "pause" in registry and registry.names("leaf") == ["pause"] and registry.names("composite") == []


def test_the_shipped_node_names_are_unique_across_modules() -> None:
    names = [spec.name for module in NODE_MODULES for spec in node_specs(module)]
    assert len(names) == len(set(names)) and len(names) == len(default_registry().names())


def test_a_module_without_node_specs_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType(f"{PACKAGE}.empty_nodes")
    module.NODE_SPECS = [leaf_spec("pause", Wait, WaitParams)]  # type: ignore[attr-defined]  # a list, not a tuple
    monkeypatch.setitem(sys.modules, f"{PACKAGE}.empty_nodes", module)
    with pytest.raises(RegistryError, match=r"nicol\.behaviors\.empty_nodes declares no NODE_SPECS tuple of NodeSpec"):
        node_specs("empty_nodes")


def test_a_leaf_spec_builds_its_class_with_the_parameters() -> None:
    spec = leaf_spec("pause", Wait, WaitParams, shorthand="duration_s")
    params = WaitParams(duration_s=0.5)
    node = spec.build("a pause", params, [])
    assert isinstance(node, Wait) and node.name == "a pause" and node.params is params
    assert isinstance(spec, NodeSpec) and spec.kind == "leaf" and issubclass(spec.params, NodeParams)
