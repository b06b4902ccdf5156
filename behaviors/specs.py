"""What a node is: its typed parameters, the blackboard keys it uses, and the spec the registry holds.

Node modules import this module (never the registry), and the registry imports the node modules, so the imports
run one way. A node's parameters are a pydantic model, so the loader validates them with line numbers, `nicol-app
schema` publishes them as JSON Schema and `nicol-app nodes` documents them. Blackboard use is read off the
parameters: a string value `$key` reads `key`, a text parameter reads each `${key}` in it, and a field marked
`writes=True` names a key the node writes.

A parameter that may come from the blackboard is typed `Annotated[... | str, Param(value_type, ...)]`: the loader
accepts the value type or a `$key` (pattern-checked, never any other string), and the node checks what the key
holds against the same value type when it starts.
"""

from __future__ import annotations

import difflib
import inspect
import re
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Any, Literal

import py_trees
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    StrictFloat,
    StrictInt,
    TypeAdapter,
    ValidationError,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from nicol.config.errors import NicolError
from nicol.config.loader import validation_message
from nicol.hardware.model.parts import Side

NodeKind = Literal["leaf", "composite", "decorator"]
KEY_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
BLACKBOARD_REF = re.compile(rf"^\$({KEY_NAME})$")
KEY_REFERENCE_PATTERN = rf"^\${KEY_NAME}$"
KEY_PATTERN = rf"^{KEY_NAME}$"
KEY_REGEX = re.compile(KEY_PATTERN)
KEY_REFERENCE_SCHEMA: dict[str, Any] = {
    "type": "string",
    "pattern": KEY_REFERENCE_PATTERN,
    "description": "`$key`: read from the blackboard when the node starts",
}
NAME_SUGGESTION_CUTOFF = 0.6  # difflib similarity above which an unknown name is probably a typo of a known one

# Markers a parameter's Field may carry in `json_schema_extra`; the loader checks marked fields generically.
WRITES = "writes"  # names a blackboard key the node writes
WORLD_OBJECT = "world_object"  # names an object the scenario's `world.objects` must hold
VISION_OBJECT = "vision_object"  # names an object a shipped vision model must know


def suggestion(name: str, known: Sequence[str]) -> str:
    """`; did you mean 'x'?` for a close known name, else the empty string."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=NAME_SUGGESTION_CUTOFF)
    return f"; did you mean {close[0]!r}?" if close else ""


@dataclass(frozen=True)
class Param:
    """Pydantic metadata of a parameter that is a value of `value_type` or a `$key` read when the node starts.

    `names`, when given, are the words the parameter also accepts (a gaze target's `person_face`), checked with a
    suggestion for a typo. A string that is neither a `$key` nor one of the names is refused unless `value_type`
    itself takes text. `what` says in messages what the value should be ("a number [s]").
    """

    value_type: Any
    what: str
    names: tuple[str, ...] = ()
    kind: str = "value"  # how the names are called in messages: expression, gaze target, arm

    @cached_property
    def _adapter(self) -> TypeAdapter[Any]:
        return TypeAdapter(self.value_type)

    @property
    def takes_text(self) -> bool:
        return self.value_type is str

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
        inner = handler.generate_schema(self.value_type)
        serialization = core_schema.wrap_serializer_function_ser_schema(_serialize_value_or_key, schema=inner)
        return core_schema.no_info_wrap_validator_function(self._validate, inner, serialization=serialization)

    def __get_pydantic_json_schema__(self, schema: CoreSchema, handler: GetJsonSchemaHandler) -> JsonSchemaValue:
        forms: list[dict[str, Any]] = []
        if self.names:
            forms.append({"enum": list(self.names)})
        if not self.names or not self.takes_text:
            forms.append(handler(schema))
        forms.append(dict(KEY_REFERENCE_SCHEMA))
        return {"anyOf": forms}

    def _validate(self, value: Any, handler: core_schema.ValidatorFunctionWrapHandler) -> Any:
        if isinstance(value, str):
            if value.startswith("$"):
                if BLACKBOARD_REF.match(value):
                    return value
                raise PydanticCustomError(
                    "key_reference", "a `$key` is $ and a name of letters, digits and _ (a literal $ is $$)"
                )
            self._check_text(value)
            if self.names:
                return value
        return handler(value)

    def _check_text(self, value: str) -> None:
        if self.names:
            if value in self.names:
                return
            raise PydanticCustomError(
                "unknown_name",
                "unknown {kind}{hint} (known: {known})",
                {"kind": self.kind, "hint": suggestion(value, self.names), "known": ", ".join(self.names)},
            )
        if not self.takes_text:
            raise PydanticCustomError("value_or_key", "expected {what} or `$key`", {"what": self.what})

    def check_value(self, value: Any) -> Any:
        """A blackboard value checked against the value type (no `$key` this time); ValueError says why not."""
        if hasattr(value, "tolist"):  # numpy arrays and scalars a skill may have written
            value = value.tolist()
        if isinstance(value, str):
            try:
                self._check_text(value)
            except PydanticCustomError as error:
                raise ValueError(_without_key(error.message())) from None
            if self.names:
                return value
        try:
            return self._adapter.validate_python(value)
        except ValidationError as error:
            first = error.errors(include_url=False)[0]
            where = "".join(f"[{part}]" for part in first["loc"])
            raise ValueError(
                f"{where + ': ' if where else ''}{validation_message(first)}; expected {self.what}"
            ) from None


def _serialize_value_or_key(value: Any, serialize: core_schema.SerializerFunctionWrapHandler) -> Any:
    return value if isinstance(value, str) else serialize(value)


def _without_key(message: str) -> str:
    return message.removesuffix(" or `$key`")


def param_of(info: Any) -> Param | None:
    """The `Param` metadata of a model field, if it has one (also inside `X | None`)."""
    for item in getattr(info, "metadata", ()):
        if isinstance(item, Param):
            return item
    for member in typing.get_args(getattr(info, "annotation", None)):
        for item in getattr(member, "__metadata__", ()):
            if isinstance(item, Param):
                return item
    return None


def takes_none(info: Any) -> bool:
    """Whether a model field may be left as None (`arm: ArmOrKey | None`)."""
    return type(None) in typing.get_args(getattr(info, "annotation", None))


def field_marker(info: Any, marker: str) -> bool:
    extra = getattr(info, "json_schema_extra", None)
    return isinstance(extra, dict) and bool(extra.get(marker))


# The usual parameter types: a value of the kind named, or `$key`.
NumberOrKey = Annotated[float | str, Param(StrictFloat, "a number")]
PositiveNumberOrKey = Annotated[float | str, Param(Annotated[StrictFloat, Field(gt=0)], "a number > 0")]
CountOrKey = Annotated[int | str, Param(Annotated[StrictInt, Field(ge=1)], "a whole number >= 1")]
FlagOrKey = Annotated[bool | str, Param(bool, "true or false")]
TablePointOrKey = Annotated[
    tuple[float, float] | str, Param(tuple[StrictFloat, StrictFloat], "a table point [x, y] [m]")
]
WorldPointOrKey = Annotated[
    tuple[float, float, float] | str,
    Param(tuple[StrictFloat, StrictFloat, StrictFloat], "a world point [x, y, z] [m]"),
]


def _two_or_three(point: tuple[float, ...]) -> tuple[float, ...]:
    if len(point) not in (2, 3):
        raise ValueError(f"a point is [x, y, z] or table [x, y], not {len(point)} numbers")
    return point


POINT = Annotated[tuple[StrictFloat, ...], AfterValidator(_two_or_three)]
PointOrKey = Annotated[tuple[float, ...] | str, Param(POINT, "a point [x, y, z] or table [x, y] [m]")]
ARM_NAMES: tuple[str, ...] = typing.get_args(Side)
ArmOrKey = Annotated[str, Param(str, "right or left", names=ARM_NAMES, kind="arm")]
ObjectNameOrKey = Annotated[str, Param(str, "an object's name")]


_TEXT_TOKEN = re.compile(r"\$(?:(?P<dollar>\$)|\{(?P<braced>[^}]*)\}|(?P<bare>[A-Za-z_][A-Za-z0-9_]*)|(?P<open>\{))")


@dataclass(frozen=True)
class TextKey:
    """A `${key}` inside a text, filled in from the blackboard when the node starts."""

    key: str


def parse_text(text: str) -> list[str | TextKey]:
    """A text parameter as literal parts and `${key}` places; ValueError names the first malformed `$`.

    `$$` is a literal `$`, and so is a `$` before anything but a letter, `_` or `{` (`$5`). A bare `$key` inside a
    longer text is refused rather than said literally: it is almost always a `${key}` with the braces left out.
    """
    parts: list[str | TextKey] = []
    last = 0
    for found in _TEXT_TOKEN.finditer(text):
        parts.append(text[last : found.start()])
        last = found.end()
        if found.group("dollar") is not None:
            parts.append("$")
        elif found.group("braced") is not None:
            key = found.group("braced").strip()
            if not KEY_REGEX.fullmatch(key):
                raise ValueError(f"'${{{found.group('braced')}}}' is not a blackboard key (letters, digits and _)")
            parts.append(TextKey(key))
        elif found.group("bare") is not None:
            name = found.group("bare")
            raise ValueError(f"write ${{{name}}} to put the value of {name!r} here (or $${name} for the text ${name})")
        else:
            raise ValueError("'${' is not closed with '}'")
    parts.append(text[last:])
    return [part for part in parts if part != ""]


def text_reads(text: str) -> list[str]:
    """The keys a text reads: a whole-value `$key`, or each `${key}` in it (none when it does not parse)."""
    whole = BLACKBOARD_REF.match(text)
    if whole:
        return [whole.group(1)]
    try:
        return [part.key for part in parse_text(text) if isinstance(part, TextKey)]
    except ValueError:
        return []


@dataclass(frozen=True)
class TextTemplate:
    """Pydantic metadata of a free-text parameter: `${key}` in it is filled in from the blackboard when the node
    starts, so a malformed `$` is refused when the file is checked, at the text's line."""

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
        return core_schema.no_info_after_validator_function(_checked_text, handler(source))


def _checked_text(text: str) -> str:
    if not BLACKBOARD_REF.match(text):
        try:
            parse_text(text)
        except ValueError as error:
            raise PydanticCustomError("text_template", "{reason}", {"reason": str(error)}) from None
    return text


# Free text: `say: "Round ${round} of ${rounds}."`; a whole-value `$key` is the key's value as text.
Text = Annotated[str, TextTemplate()]


def world_object_field(default: Any, description: str, *, vision: bool = False) -> Any:
    """A parameter naming an object of the scenario's world (and, with `vision`, one a vision model knows)."""
    extra: dict[str, Any] = {WORLD_OBJECT: True}
    if vision:
        extra[VISION_OBJECT] = True
    return Field(default, description=description, json_schema_extra=extra)


class RegistryError(NicolError):
    """A node registered twice, or looked up under a name nobody registered."""


class NodeParams(BaseModel):
    """Base of every node's parameters: unknown keys are errors; `name` labels the node in displays and logs."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str | None = Field(None, description="label shown in the tree display and the study log")


class ParamValues(BaseModel):
    """A node's parameters as it reads them when it starts: each `$key` and `${key}` filled in, each value of its
    value type (`morph_steps: int`, `at: tuple[float, float]`), so a node reads typed attributes and casts nothing.

    Each parameter model has one, with the same fields in the same order (less `name`; `values_model_problem` says
    where they differ). The node checks a `$key`'s value against the parameter's own value type first (that check
    words the one-line reason); pydantic then builds these values in strict mode, so nothing is converted on the
    way and the study log records the values as they were read.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class NoValues(ParamValues):
    """The values of a node whose only parameter is its `name`."""


def values_model_problem(params: type[NodeParams], values: type[ParamValues]) -> str | None:
    """How a values model's fields differ from its parameter model's (less `name`), or None when they match."""
    wanted = [name for name in params.model_fields if name != "name"]
    have = list(values.model_fields)
    if have == wanted:
        return None
    return f"{values.__name__} has the fields {have}, {params.__name__} has {wanted} (in this order)"


def output_key(default: str, description: str) -> Any:
    """A parameter naming the blackboard key a node writes its result to."""
    return Field(default, pattern=KEY_PATTERN, description=description, json_schema_extra={WRITES: True})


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
        if field_marker(info, WRITES):
            value = getattr(params, name)
            if isinstance(value, str):
                keys.append(value)
    return keys


def text_fields(params: type[NodeParams]) -> list[str]:
    """The free-text parameters of a node (typed `Text`): `${key}` in them is filled in when it starts."""
    return [
        name
        for name, info in params.model_fields.items()
        if any(isinstance(item, TextTemplate) for item in info.metadata)
    ]


# build(label, params, children) -> the py_trees behaviour; children are already built.
NodeBuilder = Callable[[str, Any, Sequence[py_trees.behaviour.Behaviour]], py_trees.behaviour.Behaviour]


@dataclass(frozen=True)
class NodeSpec:
    """One kind of node: what it is called, what it takes, what it needs from the robot."""

    name: str
    kind: NodeKind
    node: Callable[..., Any]  # the class it builds (or the builder): its docstring says what the node does
    params: type[NodeParams]
    build: NodeBuilder
    requires: frozenset[str] = frozenset()  # robot capabilities, e.g. "arms", "cameras", "sim_person"
    child_fields: tuple[str, ...] = ()  # parameter fields holding child nodes (decorators, guards)
    optional_children: tuple[str, ...] = ()  # child fields that may be left out
    extra_writes: Callable[[Any], list[str]] | None = None  # keys written beyond the output fields
    extra_reads: Callable[[Any], list[str]] | None = None  # keys read beyond the `$key` values
    # keys written with a value known before the run (a `set` of a literal): key -> (its parameter, the value)
    known_writes: Callable[[Any], dict[str, tuple[str, Any]]] | None = None
    shorthand: str | None = None  # the parameter a bare value sets: `say: Hello` means `say: {text: Hello}`
    cue: str | None = None  # the kind of cue the node emits: gaze, expression, utterance, motion

    @property
    def summary(self) -> str:
        """The first paragraph of the node's own docstring, as one line: what `nicol-app nodes` says it does."""
        return docstring_summary(self.node)

    def reads(self, params: NodeParams) -> list[str]:
        keys = list(blackboard_reads(params.model_dump()))
        for name in text_fields(type(params)):
            value = getattr(params, name)
            if isinstance(value, str) and not BLACKBOARD_REF.match(value):
                keys.extend(text_reads(value))
        if self.extra_reads is not None:
            keys.extend(self.extra_reads(params))
        return keys

    def writes(self, params: NodeParams) -> list[str]:
        keys = written_keys(params)
        if self.extra_writes is not None:
            keys.extend(self.extra_writes(params))
        return keys

    def written_values(self, params: NodeParams) -> dict[str, tuple[str, Any]]:
        """The keys this node writes with a value the file already holds, so later reads can be checked against
        it before the run: key -> (the parameter holding the value, the value)."""
        return {} if self.known_writes is None else self.known_writes(params)


def docstring_summary(documented: Callable[..., Any]) -> str:
    """The first paragraph of an object's own docstring (not one inherited from a base class), as one line."""
    own = vars(documented).get("__doc__") if isinstance(documented, type) else documented.__doc__
    if not own:
        name = getattr(documented, "__qualname__", repr(documented))
        raise RegistryError(f"{name} has no docstring: it is what `nicol-app nodes` says the node does")
    return " ".join(inspect.cleandoc(own).split("\n\n")[0].split())


def leaf_spec(
    name: str, node: type[py_trees.behaviour.Behaviour], params: type[NodeParams], **options: Any
) -> NodeSpec:
    """The spec of a leaf built as `node(label, params)` (most leaves are)."""

    def build(label: str, values: NodeParams, children: Sequence[py_trees.behaviour.Behaviour]) -> Any:
        return node(label, values)  # type: ignore[call-arg]

    return NodeSpec(name, "leaf", node, params, build, **options)
