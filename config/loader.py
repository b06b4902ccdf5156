"""Typed configuration from YAML, with every mistake reported as `file:line:col: field: message` before anything runs.

ruamel.yaml's round-trip loader keeps the line and column of every mapping key and sequence item; pydantic v2
validates. This module joins the two: a pydantic error location (`("objects", 0, "size_m")`) is looked up in a
`SourceMap` built while loading, so a user is pointed at the key they wrote, not at a Python traceback.

Nothing here knows about NICOL: robot configuration and scenarios both load through it. Models should set
`extra="forbid"` so that a misspelt key is an error (reported with its line and the keys that are allowed).

Every file is treated as possibly hostile, since a path on a command line (or in an `include:`) can name anything.
A file is read through `nicol.config.files` (a regular file of at most `MAX_YAML_FILE_BYTES`), then the parser's
event stream is checked before any Python object is built: nesting deeper than `MAX_YAML_DEPTH`, more than
`MAX_YAML_NODES` values once aliases are counted as the size of what they name (a "billion laughs" file of a few
hundred bytes names billions), an alias inside the collection it names (an endless structure), and any tag beyond
plain YAML's (`!!python/...`, `!custom`) are each one error at file:line:col. Error messages never quote a file's
lines: ruamel's source snippets and duplicate-key values are left out, a document that is not a mapping is named
by its kind, not by its text, and a mapping none of whose keys the model knows is "some other file", its keys not
listed (a password or credentials file named by mistake is not printed back).
"""

from __future__ import annotations

import difflib
import hashlib
import re
import types
import typing
import warnings
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import pydantic
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq, TaggedScalar
from ruamel.yaml.constructor import DuplicateKeyError
from ruamel.yaml.error import MarkedYAMLError, YAMLError, YAMLFutureWarning, YAMLWarning
from ruamel.yaml.events import (
    AliasEvent,
    CollectionEndEvent,
    CollectionStartEvent,
    MappingStartEvent,
    NodeEvent,
    ScalarEvent,
    SequenceStartEvent,
)
from ruamel.yaml.nodes import ScalarNode
from ruamel.yaml.parser import RoundTripParser
from ruamel.yaml.reader import ReaderError
from ruamel.yaml.scalarbool import ScalarBoolean

from nicol.config.errors import ConfigError
from nicol.config.files import BYTES_PER_KIB, FileRefusedError, NotTextError, format_size, read_bounded_text

ModelT = TypeVar("ModelT", bound=pydantic.BaseModel)

Position = tuple[int, int]  # line, column; both 1-based, as editors show them
DataPath = tuple[Hashable, ...]  # mapping keys and sequence indices from the document root

TEXT_SOURCE_NAME = "<string>"
_DICT_KEY_MARKER = "[key]"  # pydantic's location suffix for an error in a mapping key rather than its value
_INPUT_REPR_MAX_CHARS = 60
_PYDANTIC_PREFIXES = ("Value error, ", "Assertion failed, ")
_LOOKS_LIKE_A_FILE_NAME = re.compile(r"[^\s:{}\[\],#]+\.ya?ml")  # a str source is YAML text, not a path
_SUGGESTION_CUTOFF = 0.75  # difflib similarity above which an unknown key is probably a typo of an allowed one

# The limits bound a hostile file to seconds of parsing and megabytes of memory (ruamel's round-trip parser is pure
# Python: each value costs about as much as 25 bytes of plain text), and stay far above any real file.
MAX_YAML_FILE_BYTES = 256 * BYTES_PER_KIB  # a scenario or robot file is 2-6 KiB; 256 KiB is ~6,000 lines
MAX_YAML_DEPTH = 64  # mappings and lists inside each other; the shipped scenarios reach 16
MAX_YAML_NODES = 10_000  # scalars and collections once aliases are expanded; the shipped scenarios have < 400
_YAML_TAG_PREFIX = "tag:yaml.org,2002:"
_SCALAR_TAG_NAMES = ("str", "int", "float", "bool", "null", "timestamp", "merge")
_PLAIN_TAGS: dict[type[NodeEvent], frozenset[str]] = {  # explicit tags allowed on each kind of node
    ScalarEvent: frozenset(_YAML_TAG_PREFIX + name for name in _SCALAR_TAG_NAMES),
    SequenceStartEvent: frozenset({_YAML_TAG_PREFIX + "seq"}),
    MappingStartEvent: frozenset({_YAML_TAG_PREFIX + "map"}),
}
_NON_SPECIFIC_TAG = "!"  # `! value`: no tag, the value as written
_MESSAGE_MAX_CHARS = 160  # a parser message longer than this is cut: it may be carrying a file's text
_QUOTED_MAX_CHARS = 40  # a key, tag or alias name quoted in a message is cut to this


def format_path(path: Iterable[Hashable]) -> str:
    """`("objects", 0, "size_m")` -> `objects[0].size_m`: how a user would name the field."""
    text = ""
    for part in path:
        if isinstance(part, int) and not isinstance(part, bool):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


@dataclass(frozen=True)
class ConfigIssue:
    """One problem at one place in a configuration file."""

    source: str
    line: int
    column: int
    field: str  # "" when the problem is the document itself (syntax, wrong top-level type)
    message: str

    def __str__(self) -> str:
        what = f"{self.field}: " if self.field else ""
        return f"{self.source}:{self.line}:{self.column}: {what}{self.message}"


class ConfigFileError(ConfigError):
    """Every problem found in one configuration file, one per line in file order; the first sets source/line/field."""

    def __init__(self, issues: Sequence[ConfigIssue]) -> None:
        if not issues:
            raise ValueError("ConfigFileError needs at least one issue")
        self.issues: tuple[ConfigIssue, ...] = tuple(issues)
        super().__init__("\n".join(str(issue) for issue in self.issues))
        first = self.issues[0]
        self.source = first.source
        self.line = first.line
        self.column = first.column
        self.field = first.field or None


class SourceMap:
    """Where each value of a loaded document was written, by its path from the root.

    `position` points at a mapping entry's key or at a sequence item; `value_position` at the value itself.
    """

    def __init__(
        self,
        source_name: str,
        key_positions: Mapping[DataPath, Position],
        value_positions: Mapping[DataPath, Position],
        field_prefix: DataPath = (),
    ) -> None:
        self.source_name = source_name
        self.field_prefix = field_prefix  # where this map sits in its document, for field names in messages
        self._key_positions = dict(key_positions)
        self._value_positions = dict(value_positions)

    def __contains__(self, path: object) -> bool:
        return path in self._key_positions

    def position(self, path: Sequence[Hashable]) -> Position:
        """(line, column) of the key or item at `path`; `()` is the document. KeyError when nothing is there."""
        return self._key_positions[tuple(path)]

    def value_position(self, path: Sequence[Hashable]) -> Position:
        """(line, column) where the value at `path` starts."""
        return self._value_positions[tuple(path)]

    def locate(self, path: Sequence[Hashable]) -> tuple[DataPath, Position]:
        """The longest prefix of `path` present in the document and its position (for a key that is missing)."""
        prefix = tuple(path)
        while prefix not in self._key_positions:
            prefix = prefix[:-1]
        return prefix, self._key_positions[prefix]

    def issue(self, path: Sequence[Hashable], message: str) -> ConfigIssue:
        """A problem at `path` (or at its nearest written ancestor), for checks beyond the model's own."""
        _, (line, column) = self.locate(path)
        return ConfigIssue(self.source_name, line, column, self.field_name(path), message)

    def field_name(self, path: Sequence[Hashable]) -> str:
        return format_path((*self.field_prefix, *path))

    def error(self, path: Sequence[Hashable], message: str) -> ConfigFileError:
        return ConfigFileError([self.issue(path, message)])

    def within(self, prefix: Sequence[Hashable]) -> SourceMap:
        """The part of the map under `prefix`, with paths relative to it: validate a sub-document with its lines."""
        prefix = tuple(prefix)
        size = len(prefix)

        def cut(positions: Mapping[DataPath, Position]) -> dict[DataPath, Position]:
            return {path[size:]: at for path, at in positions.items() if path[:size] == prefix}

        keys = cut(self._key_positions)
        values = cut(self._value_positions)
        if () not in keys:
            _, keys[()] = self.locate(prefix)
            values[()] = keys[()]
        return SourceMap(self.source_name, keys, values, (*self.field_prefix, *prefix))


class YamlDocument(NamedTuple):
    """Plain data (dicts, lists, str, int, float, bool, None, dates) and where each part of it was written."""

    data: Any
    source_map: SourceMap
    sha256: str = ""  # of the bytes read (for a file) or of the text's UTF-8: what a study log records


# --- loading -----------------------------------------------------------------------------------------------------


def _read(source: Path | str, source_name: str | None) -> tuple[str, str]:
    if not isinstance(source, Path):
        name = source_name or TEXT_SOURCE_NAME
        if len(source) > MAX_YAML_FILE_BYTES and len(source.encode("utf-8")) > MAX_YAML_FILE_BYTES:
            raise FileRefusedError(f"longer than the {format_size(MAX_YAML_FILE_BYTES)} limit for YAML", source=name)
        return source, name
    name = source_name or str(source)
    try:
        return read_bounded_text(source, MAX_YAML_FILE_BYTES, what="a YAML file", source_name=name), name
    except NotTextError as error:
        raise ConfigFileError([ConfigIssue(name, error.line or 1, error.column, "", error.problem)]) from None


def _issue_at(mark: Any, source_name: str, message: str) -> ConfigFileError:
    line, column = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
    return ConfigFileError([ConfigIssue(source_name, line, column, "", message)])


def _short(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _shown_tag(tag: str) -> str:
    shown = "!!" + tag[len(_YAML_TAG_PREFIX) :] if tag.startswith(_YAML_TAG_PREFIX) else tag
    return _short(shown, _QUOTED_MAX_CHARS)


def _parser_words(error: MarkedYAMLError) -> str:
    """What the parser says is wrong, without the file's text: no snippet, no duplicate key's values."""
    problem = str(error.problem or "")
    if isinstance(error, DuplicateKeyError):
        problem = re.sub(r'\s+with value ".*', "", problem, flags=re.DOTALL)
        key = re.fullmatch(r'found duplicate key "(.*)"', problem, flags=re.DOTALL)
        if key is not None:
            problem = f'found duplicate key "{_short(key.group(1), _QUOTED_MAX_CHARS)}"'
    return problem


def _syntax_error(error: MarkedYAMLError, source_name: str) -> ConfigFileError:
    mark = error.problem_mark or error.context_mark
    problem = _parser_words(error)
    message = problem or str(error.context or "invalid YAML")
    if problem and error.context:
        context = str(error.context)
        if error.context_mark is not None and error.context_mark is not mark:
            context += f" started at line {error.context_mark.line + 1}, column {error.context_mark.column + 1}"
        message += f" ({context})"
    return _issue_at(mark, source_name, f"YAML syntax: {_short(message, _MESSAGE_MAX_CHARS)}")


def _reader_error(error: ReaderError, text: str, source_name: str) -> ConfigFileError:
    """A character YAML does not allow (a NUL, most control characters): where it is, never the text around it."""
    position = max(0, min(int(error.position), len(text)))
    line = text.count("\n", 0, position) + 1
    column = position - (text.rfind("\n", 0, position) + 1) + 1
    character = error.character
    code = ord(character) if isinstance(character, str) and len(character) == 1 else int(character or 0)
    message = f"not YAML text: character U+{code:04X} is not allowed ({error.reason})"
    return ConfigFileError([ConfigIssue(source_name, line, column, "", message)])


class _Open:
    """An anchored collection still being read: an alias to it would make the structure endless."""


@dataclass
class _OpenCollection:
    anchor: str | None
    nodes_before: int  # expanded values seen before it started: its size is the count at its end minus this
    marker: _Open
    child_height: int = 0  # the deepest child's nesting in collections, aliases expanded


class _StructureCheck:
    """Refuses deep nesting, alias bombs, alias loops and non-plain tags, one parser event at a time.

    It sees every event the composer takes, before the composer builds a node from it and long before anything is
    constructed, so a refused file costs no more than reading it up to the offending event. An alias counts as
    the expanded size of what it names, so the count is what building would cost, in time linear in the file's
    length however many times the aliases multiply.
    """

    def __init__(self, source_name: str) -> None:
        self.source_name = source_name
        self.expanded_nodes = 0
        # anchor -> (expanded size, expanded height in collections) of its node, or _Open while it is read
        self.anchored: dict[str, tuple[int, int] | _Open] = {}
        self.open_collections: list[_OpenCollection] = []

    def _too_deep(self, event: Any) -> ConfigFileError:
        return _issue_at(
            event.start_mark,
            self.source_name,
            f"nested more than {MAX_YAML_DEPTH} levels deep (mappings and lists inside each other, aliases expanded)",
        )

    def _add_child(self, height: int) -> None:
        if self.open_collections:
            parent = self.open_collections[-1]
            parent.child_height = max(parent.child_height, height)

    def see(self, event: Any) -> None:
        if isinstance(event, CollectionEndEvent):
            closed = self.open_collections.pop()
            height = closed.child_height + 1
            if closed.anchor is not None and self.anchored.get(closed.anchor) is closed.marker:
                self.anchored[closed.anchor] = (self.expanded_nodes - closed.nodes_before, height)
            self._add_child(height)
            return
        if not isinstance(event, NodeEvent):
            return  # stream and document start / end
        if isinstance(event, AliasEvent):
            named = self.anchored.get(event.anchor, (1, 0))  # an undefined alias is the composer's to report
            if isinstance(named, _Open):
                name = _short(str(event.anchor), _QUOTED_MAX_CHARS)
                raise _issue_at(event.start_mark, self.source_name, f"alias *{name} is inside what it names (endless)")
            size, height = named
            if len(self.open_collections) + height > MAX_YAML_DEPTH:
                raise self._too_deep(event)
            self.expanded_nodes += size
            self._add_child(height)
        else:
            self._check_tag(event)
            if isinstance(event, CollectionStartEvent):
                if len(self.open_collections) >= MAX_YAML_DEPTH:
                    raise self._too_deep(event)
                opened = _OpenCollection(event.anchor, self.expanded_nodes, _Open())
                self.open_collections.append(opened)
                if event.anchor is not None:
                    self.anchored[event.anchor] = opened.marker
            else:
                if event.anchor is not None:
                    self.anchored[event.anchor] = (1, 0)
                self._add_child(0)
            self.expanded_nodes += 1
        if self.expanded_nodes > MAX_YAML_NODES:
            raise _issue_at(
                event.start_mark,
                self.source_name,
                f"more than {MAX_YAML_NODES:,} values once its aliases (*name) are expanded",
            )

    def _check_tag(self, event: NodeEvent) -> None:
        tag = getattr(event, "tag", None)  # scalars and collection starts carry one
        if tag is None or str(tag) == _NON_SPECIFIC_TAG or str(tag) in _PLAIN_TAGS.get(type(event), frozenset()):
            return
        kind = {ScalarEvent: "a value", SequenceStartEvent: "a list"}.get(type(event), "a mapping")
        raise _issue_at(
            event.start_mark,
            self.source_name,
            f"tag {_shown_tag(str(tag))} on {kind} is not read: only plain YAML "
            "(text, numbers, true/false, null, dates, lists, mappings)",
        )


class _CheckedParser(RoundTripParser):
    """ruamel's round-trip parser, showing each event to the loader's `_StructureCheck` as the composer takes it."""

    def get_event(self) -> Any:
        event = super().get_event()
        self.loader.structure_check.see(event)
        return event


def _checked_yaml(source_name: str) -> YAML:
    yaml = YAML(typ="rt")
    yaml.Parser = _CheckedParser
    yaml.structure_check = _StructureCheck(source_name)  # type: ignore[attr-defined]
    return yaml


def _bad_scalar(text: str, source_name: str) -> ConfigFileError | None:
    """The first scalar whose value cannot be built (`!!int abc`, the date 2020-13-45), found after the load failed."""
    yaml = YAML(typ="rt")
    for event in yaml.parse(text):
        if not isinstance(event, ScalarEvent):
            continue
        tag = event.ctag
        if tag is None or str(tag) == _NON_SPECIFIC_TAG:
            tag = yaml.resolver.resolve(ScalarNode, event.value, event.implicit)
        node = ScalarNode(tag, event.value, event.start_mark, event.end_mark, style=event.style)
        try:
            yaml.constructor.construct_object(node, deep=True)
        except (ValueError, KeyError, TypeError, ArithmeticError, YAMLError) as error:
            reason = _short(str(error).splitlines()[0] if str(error) else type(error).__name__, _MESSAGE_MAX_CHARS)
            message = f"cannot read this value as {_shown_tag(str(tag))}: {reason}"
            return _issue_at(event.start_mark, source_name, message)
    return None


def _parse(text: str, source_name: str) -> Any:
    """ruamel's round-trip nodes of a checked document; every failure is one ConfigFileError at its line."""
    with warnings.catch_warnings():  # ruamel's warnings (a reused anchor) quote the file's lines on stderr
        warnings.simplefilter("ignore", YAMLWarning)
        warnings.simplefilter("ignore", YAMLFutureWarning)
        return _parse_quietly(text, source_name)


def _parse_quietly(text: str, source_name: str) -> Any:
    try:
        return _checked_yaml(source_name).load(text)
    except MarkedYAMLError as error:
        raise _syntax_error(error, source_name) from None
    except ReaderError as error:
        raise _reader_error(error, text, source_name) from None
    except YAMLError as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ConfigFileError(
            [ConfigIssue(source_name, 1, 1, "", f"YAML: {_short(first_line, _MESSAGE_MAX_CHARS)}")]
        ) from None
    except (ValueError, KeyError, TypeError, ArithmeticError) as error:
        located = _bad_scalar(text, source_name)
        if located is not None:
            raise located from None
        raise ConfigFileError(
            [ConfigIssue(source_name, 1, 1, "", f"YAML value cannot be read ({type(error).__name__})")]
        ) from None


class _Builder:
    """Turns ruamel's round-trip nodes into plain data, recording positions on the way."""

    def __init__(self) -> None:
        self.key_positions: dict[DataPath, Position] = {}
        self.value_positions: dict[DataPath, Position] = {}

    def plain(self, node: Any, path: DataPath, fallback: Position) -> Any:
        if isinstance(node, CommentedMap):
            return self._mapping(node, path, fallback)
        if isinstance(node, CommentedSeq):
            return self._sequence(node, path, fallback)
        if isinstance(node, TaggedScalar):  # an explicit tag such as `!!str 5`: the text is what was meant
            return str(node.value)
        if isinstance(node, ScalarBoolean | bool):
            return bool(node)
        if isinstance(node, int):
            return int(node)
        if isinstance(node, float):
            return float(node)
        if isinstance(node, str):
            return str(node)
        return node

    def _mapping(self, node: CommentedMap, path: DataPath, fallback: Position) -> dict[Any, Any]:
        here = (node.lc.line + 1, node.lc.col + 1) if node.lc.line is not None else fallback
        result: dict[Any, Any] = {}
        for key, value in node.items():
            plain_key = self.plain(key, path, here)
            child = (*path, plain_key)
            spot = node.lc.data.get(key)  # absent for keys merged in with `<<:`: use the mapping's position
            key_at = (spot[0] + 1, spot[1] + 1) if spot else here
            value_at = (spot[2] + 1, spot[3] + 1) if spot else here
            self.key_positions[child] = key_at
            self.value_positions[child] = value_at
            result[plain_key] = self.plain(value, child, value_at)
        return result

    def _sequence(self, node: CommentedSeq, path: DataPath, fallback: Position) -> list[Any]:
        here = (node.lc.line + 1, node.lc.col + 1) if node.lc.line is not None else fallback
        result: list[Any] = []
        for index, value in enumerate(node):
            child = (*path, index)
            spot = node.lc.data.get(index)
            item_at = (spot[0] + 1, spot[1] + 1) if spot else here
            self.key_positions[child] = item_at
            self.value_positions[child] = item_at
            result.append(self.plain(value, child, item_at))
        return result


def load_yaml_data(source: Path | str, *, source_name: str | None = None) -> YamlDocument:
    """Parse one YAML document (a file when `source` is a Path, else the YAML text itself) into plain data.

    Raises ConfigError for a file that cannot be read and ConfigFileError (a ConfigError) for a syntax error,
    with its line and column.
    """
    if isinstance(source, str) and _LOOKS_LIKE_A_FILE_NAME.fullmatch(source.strip()):
        raise TypeError(f"{source!r} looks like a file name; pass Path({source!r}) to load a file")
    text, name = _read(source, source_name)
    raw = _parse(text, name)
    builder = _Builder()
    document_start = (1, 1)
    if isinstance(raw, CommentedMap | CommentedSeq) and raw.lc.line is not None:
        document_start = (raw.lc.line + 1, raw.lc.col + 1)
    builder.key_positions[()] = document_start
    builder.value_positions[()] = document_start
    data = builder.plain(raw, (), document_start)
    digest = hashlib.sha256(text.encode("utf-8", errors="surrogatepass")).hexdigest()
    return YamlDocument(data, SourceMap(name, builder.key_positions, builder.value_positions), digest)


# --- validation ----------------------------------------------------------------------------------------------------


def _unwrap(annotation: Any) -> Any:
    """Strip `Annotated[...]` and `X | None`, which add no segment to pydantic's error locations."""
    while True:
        if typing.get_origin(annotation) is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
            continue
        if _is_union(annotation):
            members = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
            if len(members) == 1:
                annotation = members[0]
                continue
        return annotation


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel)


def _field_keys(model: type[pydantic.BaseModel]) -> dict[str, Any]:
    """Key as written in YAML (the alias when there is one) -> field annotation."""
    keys: dict[str, Any] = {}
    for name, info in model.model_fields.items():
        keys[info.alias or name] = info.annotation
    return keys


def _union_member(annotation: Any, tag: Hashable) -> Any | None:
    """The member of a union that pydantic's location segment `tag` names (class name or discriminator value)."""
    members = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
    for member in members:
        if getattr(_unwrap(member), "__name__", None) == tag:
            return member
    by_literal = []
    for member in members:
        plain = _unwrap(member)
        if _is_model(plain):
            for field_annotation in _field_keys(plain).values():
                if typing.get_origin(field_annotation) is typing.Literal and tag in typing.get_args(field_annotation):
                    by_literal.append(member)
                    break
    return by_literal[0] if len(by_literal) == 1 else None


def _child_annotation(annotation: Any, part: Hashable) -> Any | None:
    if _is_model(annotation):
        return _field_keys(annotation).get(str(part))
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (list, set, frozenset) or (origin is not None and origin.__name__ in ("Sequence", "MutableSequence")):
        return args[0] if args else None
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[part] if isinstance(part, int) and 0 <= part < len(args) else None
    if origin is dict or (origin is not None and origin.__name__ in ("Mapping", "MutableMapping")):
        return args[1] if len(args) == 2 else None
    return None


@dataclass(frozen=True)
class _TypeWalk:
    union_tags: frozenset[int]  # indices of location segments that select a union member, not data
    owner_of_last: type[pydantic.BaseModel] | None  # the model whose field the last data segment names


def _walk_types(model: type[pydantic.BaseModel], loc: Sequence[Hashable]) -> _TypeWalk:
    annotation: Any = model
    tags: set[int] = set()
    owner: type[pydantic.BaseModel] | None = None
    for index, part in enumerate(loc):
        annotation = _unwrap(annotation)
        if _is_union(annotation):
            member = _union_member(annotation, part)
            if member is not None:
                tags.add(index)
                annotation = member
                continue
            annotation = None
        owner = annotation if _is_model(annotation) else None
        annotation = _child_annotation(annotation, part) if annotation is not None else None
    return _TypeWalk(frozenset(tags), owner)


def _has_child(node: Any, part: Hashable) -> bool:
    if isinstance(node, dict):
        return part in node
    if isinstance(node, list):
        return isinstance(part, int) and not isinstance(part, bool) and -len(node) <= part < len(node)
    return False


def _data_path(data: Any, loc: Sequence[Hashable], union_tags: frozenset[int]) -> tuple[DataPath, DataPath]:
    """Split a pydantic location into the path present in the data and the missing rest (internal segments dropped).

    A segment that is not in the data is internal (a union member, a validator's name) when the type walk says so
    or when a later segment is in the data; otherwise it and what follows are what is missing.
    """
    found: list[Hashable] = []
    node = data
    parts = [part for part in loc if part != _DICT_KEY_MARKER]
    tags = {index for index in union_tags if index < len(parts)}
    for index, part in enumerate(parts):
        if _has_child(node, part) and index not in tags:
            found.append(part)
            node = node[part]
            continue
        if index in tags or any(_has_child(node, later) for later in parts[index + 1 :]):
            continue
        rest = tuple(later for offset, later in enumerate(parts[index:], start=index) if offset not in tags)
        return tuple(found), rest
    return tuple(found), ()


def _point_at_discriminator(
    error: Mapping[str, Any], data: Any, found: DataPath, missing: DataPath
) -> tuple[DataPath, DataPath]:
    """A tagged union's error belongs to its tag key (`kind: sphere`), not to the whole entry."""
    if error["type"] not in ("union_tag_invalid", "union_tag_not_found") or missing:
        return found, missing
    discriminator = str((error.get("ctx") or {}).get("discriminator", "")).strip("'")
    node = data
    for part in found:
        node = node[part]
    if not discriminator.isidentifier() or not isinstance(node, dict):
        return found, missing
    if discriminator in node:
        return (*found, discriminator), missing
    return found, (discriminator,)


def _describe_input(value: Any) -> str:
    if isinstance(value, str | int | float | bool) or value is None:
        text = repr(value)
        return text if len(text) <= _INPUT_REPR_MAX_CHARS else text[: _INPUT_REPR_MAX_CHARS - 3] + "..."
    return type(value).__name__


def _kind_of(value: Any) -> str:
    if value is None:
        return "an empty value"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"{type(value).__name__} {_describe_input(value)}"


def _document_kind(value: Any) -> str:
    """What a whole document is, never quoting it: a file that is not a mapping is probably not meant for us."""
    if value is None:
        return "an empty document"
    if isinstance(value, str):
        return "plain text, not key: value lines"
    return _kind_of(value) if isinstance(value, list | dict) else f"a single {type(value).__name__} value"


def validation_message(error: Mapping[str, Any]) -> str:
    """A pydantic error's message in the checking validator's own words: without the "Value error, " or "Assertion
    failed, " pydantic puts before what a validator raised (the one place every such message is made plain)."""
    message = str(error["msg"])
    for prefix in _PYDANTIC_PREFIXES:
        message = message.removeprefix(prefix)
    return message


def _message(error: Mapping[str, Any], missing: DataPath, walk: _TypeWalk, loc: Sequence[Hashable]) -> str:
    kind = error["type"]
    if kind == "missing":
        name = missing[-1] if missing else (loc[-1] if loc else "?")
        return f"missing required key {name!r}"
    if kind == "extra_forbidden":
        key = loc[-1] if loc else "?"
        text = f"unknown key {key!r}"
        if walk.owner_of_last is not None:
            allowed = sorted(_field_keys(walk.owner_of_last))
            close = [name for name in allowed if name.startswith(f"{key}_")]  # a unit suffix left out: mass -> mass_kg
            if len(close) != 1:
                close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=_SUGGESTION_CUTOFF)
            if close:
                text += f", did you mean {close[0]!r}?"
            text += f" (allowed: {', '.join(allowed)})"
        return text
    if kind in ("model_type", "dict_type"):
        value = error.get("input")
        got = _kind_of(value) if loc else _document_kind(value)
        return f"expected a mapping (key: value), got {got}"
    if kind == "union_tag_invalid":
        context = error.get("ctx") or {}
        return f"{context.get('tag')!r} is not one of {context.get('expected_tags')}"
    if kind == "union_tag_not_found" and missing:
        return f"missing required key {missing[-1]!r}, which says what kind of entry this is"
    message = validation_message(error)
    if isinstance(error.get("input"), str | int | float | bool):
        got = _describe_input(error["input"])
        if got not in message:  # a validator's own words may quote the value already
            message += f", got {got}"
    if loc and loc[-1] == _DICT_KEY_MARKER:
        message = f"key: {message}"
    return message


def _drop_ruled_out_members(errors: list[Any], model: type[pydantic.BaseModel]) -> list[Any]:
    """For a union without a discriminator pydantic reports every member's errors; keep the members the input chose.

    A member whose literal field (`kind: box`) did not match is ruled out, when some other member was not.
    """
    walks = [_walk_types(model, error["loc"]) for error in errors]
    ruled_out: set[tuple[Hashable, ...]] = set()
    candidates: dict[tuple[Hashable, ...], set[Hashable]] = {}
    for error, walk in zip(errors, walks, strict=True):
        loc = error["loc"]
        for tag_index in walk.union_tags:
            prefix, member = tuple(loc[:tag_index]), loc[tag_index]
            candidates.setdefault(prefix, set()).add(member)
            if error["type"] == "literal_error" and len(loc) == tag_index + 2:
                ruled_out.add((*prefix, member))
    keep_out = {
        member_loc
        for member_loc in ruled_out
        if any((*member_loc[:-1], other) not in ruled_out for other in candidates[member_loc[:-1]])
    }
    return [
        error
        for error, walk in zip(errors, walks, strict=True)
        if not any(tuple(error["loc"][: tag_index + 1]) in keep_out for tag_index in walk.union_tags)
    ]


def _issues(
    error: pydantic.ValidationError, data: Any, model: type[pydantic.BaseModel], source_map: SourceMap
) -> list[ConfigIssue]:
    errors = _drop_ruled_out_members(list(error.errors(include_url=False)), model)
    issues: list[ConfigIssue] = []
    seen: set[tuple[int, int, str, str]] = set()
    for entry in errors:
        loc: tuple[Hashable, ...] = tuple(entry["loc"])
        walk = _walk_types(model, loc)
        found, missing = _data_path(data, loc, walk.union_tags)
        found, missing = _point_at_discriminator(entry, data, found, missing)
        _, (line, column) = source_map.locate(found)
        message = _message(entry, missing, walk, loc)
        field = source_map.field_name((*found, *missing))
        if (line, column, field, message) in seen:
            continue
        seen.add((line, column, field, message))
        issues.append(ConfigIssue(source_map.source_name, line, column, field, message))
    issues.sort(key=lambda issue: (issue.line, issue.column))
    return issues


def _near_an_allowed_key(key: Hashable, allowed: Sequence[str]) -> bool:
    if not isinstance(key, str):
        return False
    if key in allowed or any(name.startswith(f"{key}_") for name in allowed):
        return True
    return bool(difflib.get_close_matches(key, allowed, n=1, cutoff=_SUGGESTION_CUTOFF))


def _foreign_document(data: Any, model: type[pydantic.BaseModel], source_map: SourceMap) -> ConfigFileError | None:
    """A mapping none of whose keys the model knows, or nearly knows, is some other file: say so, quoting nothing.

    Listing its keys one by one would print another program's file back (a credentials file, a config with
    secrets) to whoever named it by mistake.
    """
    if not isinstance(data, dict) or not data or model.model_config.get("extra") != "forbid":
        return None
    allowed = sorted(_field_keys(model))
    if any(_near_an_allowed_key(key, allowed) for key in data):
        return None
    message = f"none of its {len(data)} top-level keys is one this file takes (allowed: {', '.join(allowed)})"
    return source_map.error((), f"{message}; is it the right file?")


def model_from_data(data: Any, model: type[ModelT], source_map: SourceMap) -> ModelT:
    """Validate already-loaded data; every validation error becomes one line of a ConfigFileError."""
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as error:
        foreign = _foreign_document(data, model, source_map)
        if foreign is not None:
            raise foreign from error
        raise ConfigFileError(_issues(error, data, model, source_map)) from error


def load_yaml_model(source: Path | str, model: type[ModelT], *, source_name: str | None = None) -> ModelT:
    """Load a YAML file (Path) or YAML text (str) into `model`; raises ConfigError naming file, line and field."""
    document = load_yaml_data(source, source_name=source_name)
    return model_from_data(document.data, model, document.source_map)
