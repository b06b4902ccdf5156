"""Every node spec's parameters: what each allows (never just any text) and which take a `$key`."""

from __future__ import annotations

import typing
from typing import Any

import pytest

from nicol.behaviors.registry import default_registry
from nicol.behaviors.specs import BLACKBOARD_REF, NodeSpec, param_of, text_fields

REGISTRY = default_registry()


def _parameters() -> list[tuple[NodeSpec, str]]:
    found = []
    for name in REGISTRY.names():
        spec = REGISTRY.get(name)
        for field_name in spec.params.model_fields:
            if field_name != "name":
                found.append((spec, field_name))
    return found


def _takes_any_text(spec: NodeSpec, field_name: str) -> bool:
    info = spec.params.model_fields[field_name]
    named = param_of(info)
    return (
        info.annotation is Any  # set's value, check's sides: anything, a `$key` copies
        or field_name in text_fields(spec.params)
        or _marked(spec, field_name, "world_object")  # a name checked against the world by the loader
        or (named is not None and named.takes_text and not named.names)
    )


def _marked(spec: NodeSpec, field_name: str, marker: str) -> bool:
    extra = spec.params.model_fields[field_name].json_schema_extra
    return isinstance(extra, dict) and bool(extra.get(marker))


def _read_when_started(spec: NodeSpec, field_name: str) -> bool:
    """Not chosen when the tree is built (a composite's memory) and not a key name (set's key, an output)."""
    info = spec.params.model_fields[field_name]
    return spec.kind != "composite" and not _marked(spec, field_name, "writes") and "pattern" not in str(info.metadata)


STRICT = [(spec, name) for spec, name in _parameters() if not _takes_any_text(spec, name)]


FROM_THE_BLACKBOARD = [(spec, name) for spec, name in _parameters() if _read_when_started(spec, name)]


@pytest.mark.parametrize(("spec", "field_name"), STRICT, ids=[f"{s.name}.{f}" for s, f in STRICT])
def test_no_parameter_takes_just_any_text(spec: NodeSpec, field_name: str) -> None:
    errors = _validation_errors(spec, {field_name: "some words"})
    assert field_name in errors, f"{spec.name}.{field_name} accepted 'some words'"


@pytest.mark.parametrize(
    ("spec", "field_name"), FROM_THE_BLACKBOARD, ids=[f"{s.name}.{f}" for s, f in FROM_THE_BLACKBOARD]
)
def test_every_parameter_read_when_the_node_starts_takes_a_key(spec: NodeSpec, field_name: str) -> None:
    assert field_name not in _validation_errors(spec, {field_name: "$some_key"})
    assert field_name in _validation_errors(spec, {field_name: "$"}) or _takes_any_text(spec, field_name)


def test_the_parameter_lists_cover_the_registry() -> None:
    assert len(STRICT) >= 30 and len(FROM_THE_BLACKBOARD) >= 40
    assert ("wait", "duration_s") in [(spec.name, name) for spec, name in STRICT]


def _validation_errors(spec: NodeSpec, data: dict[str, Any]) -> set[str]:
    try:
        spec.params.model_validate(data)
    except Exception as error:  # pydantic's ValidationError: the fields it names
        return {str(entry["loc"][0]) for entry in typing.cast(Any, error).errors() if entry["loc"]}
    return set()


def test_blackboard_refs_are_whole_values_only() -> None:
    assert BLACKBOARD_REF.match("$round") and not BLACKBOARD_REF.match("$$round")
    assert not BLACKBOARD_REF.match("Round $round.")
