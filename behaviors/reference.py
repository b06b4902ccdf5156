"""What the registry publishes: a JSON Schema for scenario files and a node reference for people.

Both are generated from the node specs, so they cannot drift from what the loader accepts: an editor with the
schema completes node names and parameters; `nicol-app nodes` prints every node with its parameters (types,
units, defaults) and the blackboard keys it reads and writes.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel

from nicol.behaviors.registry import NodeRegistry
from nicol.behaviors.scenario import SUBTREE, ScenarioHeader
from nicol.behaviors.specs import KEY_REFERENCE_PATTERN, WORLD_OBJECT, NodeKind, NodeSpec, text_fields
from nicol.hardware.world import PERSON_ACTIONS, PersonConfig, PersonStep

NODE_REF = {"$ref": "#/$defs/node"}


def _params_schema(spec: NodeSpec, defs: dict[str, Any]) -> dict[str, Any]:
    schema = spec.params.model_json_schema(ref_template="#/$defs/{model}")
    defs.update(schema.pop("$defs", {}))
    properties = dict(schema.get("properties", {}))
    required = list(schema.get("required", []))
    for child_field in spec.child_fields:
        if child_field == "children":
            properties["children"] = {"type": "array", "items": NODE_REF, "minItems": 1}
        else:
            properties[child_field] = NODE_REF
        if child_field not in spec.optional_children:
            required.append(child_field)
    result: dict[str, Any] = {"type": "object", "properties": properties, "additionalProperties": False}
    if required:
        result["required"] = required
    return result


def _node_schema(spec: NodeSpec, defs: dict[str, Any]) -> dict[str, Any]:
    params = _params_schema(spec, defs)
    forms: list[dict[str, Any]] = [params]
    if spec.child_fields == ("children",):
        forms.append({"type": "array", "items": NODE_REF, "minItems": 1})
    if spec.shorthand is not None:
        forms.append(params["properties"][spec.shorthand])
    if not params.get("required"):
        forms.append({"type": "null"})
    value: dict[str, Any] = forms[0] if len(forms) == 1 else {"anyOf": forms}
    return {
        "type": "object",
        "description": spec.summary,
        "properties": {spec.name: value, "name": {"type": "string", "description": "label of the node"}},
        "required": [spec.name],
        "additionalProperties": False,
    }


def scenario_schema(registry: NodeRegistry) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a scenario file."""
    defs: dict[str, Any] = {}
    header = ScenarioHeader.model_json_schema(ref_template="#/$defs/{model}")
    defs.update(header.pop("$defs", {}))
    node_forms = [_node_schema(registry.get(name), defs) for name in registry.names()]
    node_forms.append(
        {
            "type": "object",
            "description": "A subtree defined under `subtrees:`, here or in an included file.",
            "properties": {
                "name": {"type": "string"},
                SUBTREE: {
                    "anyOf": [
                        {"type": "string"},
                        {"type": "object", "properties": {"use": {"type": "string"}}, "required": ["use"]},
                    ]
                },
            },
            "required": [SUBTREE],
            "additionalProperties": False,
        }
    )
    defs["node"] = {"oneOf": node_forms}
    header["properties"]["tree"] = NODE_REF
    header["properties"]["subtrees"] = {"type": "object", "additionalProperties": NODE_REF}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **header, "$defs": defs}


_BOUNDS = (("exclusiveMinimum", ">"), ("minimum", ">="), ("exclusiveMaximum", "<"), ("maximum", "<="))


def _type_text(info: dict[str, Any]) -> str:
    if "anyOf" in info:
        return " or ".join(_type_text(option) for option in info["anyOf"])
    if "enum" in info:
        return " or ".join(json.dumps(value) for value in info["enum"])
    if "const" in info:
        return json.dumps(info["const"])
    if info.get("pattern") == KEY_REFERENCE_PATTERN:
        return "`$key`"
    if info.get("type") == "array":
        items = info.get("prefixItems")
        if items:
            return "[" + ", ".join(_type_text(item) for item in items) + "]"
        sizes = sorted({size for size in (info.get("minItems"), info.get("maxItems")) if isinstance(size, int)})
        count = "-".join(str(size) for size in sizes) + " " if sizes else ""
        return f"list of {count}{_type_text(info.get('items', {}))}"
    if "$ref" in info:
        return str(info["$ref"]).rsplit("/", 1)[-1]
    text = str(info.get("type", "any"))
    bounds = [f"{sign} {info[key]:g}" for key, sign in _BOUNDS if isinstance(info.get(key), int | float)]
    return f"{text} ({', '.join(bounds)})" if bounds else text


def node_reference(registry: NodeRegistry) -> str:
    """Every node as Markdown: summary, parameters (type, default, meaning with units), blackboard use, needs."""
    lines = ["# Scenario nodes", "", "Generated by `nicol-app nodes`; each description is its node's docstring.", ""]
    sections: tuple[tuple[NodeKind, str], ...] = (
        ("composite", "Composites"),
        ("decorator", "Decorators"),
        ("leaf", "Leaves"),
    )
    for kind, title in sections:
        lines += [f"## {title}", ""]
        for name in registry.names(kind):
            spec = registry.get(name)
            lines += [f"### `{name}`", "", spec.summary, ""]
            schema = spec.params.model_json_schema()
            required = set(schema.get("required", []))
            texts = set(text_fields(spec.params))
            rows = []
            for field_name, info in schema.get("properties", {}).items():
                if field_name == "name":
                    continue
                default = "required" if field_name in required else json.dumps(info.get("default"))
                note = info.get("description", "")
                shown = _type_text(info)
                if field_name in texts:
                    shown = "text with `${key}`, or `$key`"
                elif info.get(WORLD_OBJECT):
                    shown = "object name or `$key`"
                if info.get("writes"):
                    note += " (blackboard key written)"
                rows.append(f"| `{field_name}` | {shown} | {default} | {note} |")
            for child_field in spec.child_fields:
                what = "list of nodes" if child_field == "children" else "node"
                needed = "optional" if child_field in spec.optional_children else "required"
                rows.append(f"| `{child_field}` | {what} | {needed} | |")
            if rows:
                lines += ["| parameter | type | default | meaning |", "|---|---|---|---|", *rows, ""]
            extras = []
            if spec.shorthand:
                extras.append(f"shorthand: `{name}: <{spec.shorthand}>`")
            if spec.requires:
                extras.append("needs: " + ", ".join(sorted(spec.requires)))
            if spec.cue:
                extras.append(f"cue: {spec.cue}")
            if extras:
                lines += ["; ".join(extras), ""]
    lines += [
        "## Blackboard",
        "",
        "A parameter whose type lists `$key` may be written as `$key`: it is read from the blackboard when the node",
        "starts, and a value the parameter cannot take fails the node with one line naming the key and the value.",
        "In text (`say`, `note`, `fail`) each `${key}` is filled in (`$$` writes a `$`). A scenario is refused when",
        "a key is read before any node (or the file's `blackboard:` section) writes it.",
        "",
    ]
    return "\n".join(lines)


PERSON_REFERENCE_START = "<!-- the person script reference, generated by person_script_reference() -->"
PERSON_REFERENCE_END = "<!-- end of the person script reference -->"


def person_script_reference() -> str:
    """The simulated person's settings, a script step's triggers and parameters, and every action, as Markdown
    (in docs/scenarios.md between its markers): from `nicol.hardware.world`, the one home of what the person does."""
    lines = [PERSON_REFERENCE_START, "", "`world.person`:", ""]
    lines += _field_table(PersonConfig)
    lines += ["A step of `script`: its action, its triggers (`at_s`, `after_s`, `robot_says`, `robot_hand_in_zone`)"]
    lines += ["and the parameters of its action:", ""]
    lines += _field_table(PersonStep)
    lines += ["The actions:", "", "| action | takes | the step ends | what the person does |", "|---|---|---|---|"]
    for action, info in PERSON_ACTIONS.items():
        takes = ", ".join(f"`{name}`" for name in info.parameters) or "nothing"
        ends = "when the hand has arrived" if info.until_hand_arrives else "as it starts"
        lines.append(f"| `{action}` | {takes} | {ends} | {info.what} |")
    return "\n".join([*lines, "", PERSON_REFERENCE_END])


def _field_table(model: type[BaseModel]) -> list[str]:
    schema = model.model_json_schema(ref_template="{model}")
    required = set(schema.get("required", []))
    rows = ["| field | type | default | meaning |", "|---|---|---|---|"]
    for name, info in schema.get("properties", {}).items():
        default = "required" if name in required else json.dumps(info["default"]) if "default" in info else "empty"
        rows.append(f"| `{name}` | {_type_text(info)} | {default} | {info.get('description', '')} |")
    return [*rows, ""]
