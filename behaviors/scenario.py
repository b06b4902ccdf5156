"""Scenario files: YAML -> checked node definitions -> a py_trees tree, every mistake reported as `file:line:col`.

A node is a mapping with one key, its type, as a person would write it:

    sequence:                    # a composite: a list of children, or {memory: ..., children: [...]}
      - say: Hello               # a leaf with its shorthand parameter
      - look_at: {target: person_face}
      - timeout:                 # a decorator: its parameters and `child`
          duration_s: 5
          child: {wait_for_take: {arm: right}}
      - subtree: greet           # a subtree defined under `subtrees:` here or in an included file

Everything is checked before anything moves: unknown nodes and parameters (with a suggestion), types and ranges,
blackboard keys read before any node writes them (in tree order, the order a sequence runs them), nodes the
chosen backend cannot run, subtrees that use themselves and files that include themselves.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import py_trees
from pydantic import BaseModel, ConfigDict, Field, field_validator

from nicol.behaviors.leaf import ContextNode
from nicol.behaviors.object_checks import check_objects
from nicol.behaviors.person_script import person_script_warnings
from nicol.behaviors.registry import NodeRegistry, default_registry
from nicol.behaviors.specs import (
    BLACKBOARD_REF,
    KEY_REGEX,
    VISION_OBJECT,
    WORLD_OBJECT,
    NodeParams,
    NodeSpec,
    field_marker,
    suggestion,
)
from nicol.behaviors.value_checks import ValueProblem, start_value_problems, written_value_problems
from nicol.config.errors import ConfigError
from nicol.config.loader import (
    ConfigFileError,
    ConfigIssue,
    SourceMap,
    load_yaml_data,
    model_from_data,
)
from nicol.hardware.world import ObjectConfig, PersonConfig, default_objects, unique_object_names
from nicol.skills.toolbox import SkillsConfig
from nicol.skills.vision.pipelines import DESCRIBE_PIPELINE, LEARNED_PIPELINES, LOCATE_PIPELINES

SUBTREE = "subtree"
IF_CAPABLE = "if_capable"  # chooses a branch by what the backend can do, when the tree is built
NAME_KEY = "name"
MAX_SUBTREE_DEPTH = 32
MAX_INCLUDED_FILES = 64  # files one scenario may include, all levels together
OptionalPart = Literal["face"]  # the parts a scenario may declare it can do without


class WorldConfig(BaseModel):
    """The simulator's side of a scenario: what stands on the table and what the person does."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    objects: list[ObjectConfig] | None = Field(None, description="objects on the table (default: the grasp object)")
    person: PersonConfig | None = Field(None, description="the simulated person and their script")

    @field_validator("objects")
    @classmethod
    def _unique_names(cls, objects: list[ObjectConfig] | None) -> list[ObjectConfig] | None:
        return None if objects is None else unique_object_names(objects)

    def table_objects(self) -> list[ObjectConfig]:
        """The objects on the table: those declared, else the simulator's default ones (the paper's object)."""
        return list(self.objects) if self.objects is not None else default_objects()

    def object_names(self) -> list[str]:
        """The objects a scenario's nodes may name."""
        return [item.name for item in self.table_objects()]


class ScenarioHeader(BaseModel):
    """Everything in a scenario file but the trees, which the node parser reads with its own checks."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str = Field(min_length=1, description="the scenario's name")
    description: str = ""
    tick_rate_hz: float = Field(20.0, gt=0, le=1000, description="how often the tree is ticked [Hz]")
    max_sim_time_s: float = Field(600.0, gt=0, description="the run fails when it takes longer [s, robot clock]")
    seed: int = Field(0, description="random seed of the run (the command line may override it)")
    blackboard: dict[str, Any] = Field(default_factory=dict, description="initial blackboard values")
    include: list[str] = Field(default_factory=list, description="files whose subtrees this file may use")
    subtrees: dict[str, Any] = Field(default_factory=dict, description="named trees, used with `subtree: name`")
    world: WorldConfig = Field(default_factory=WorldConfig)
    skills: SkillsConfig = Field(default_factory=SkillsConfig)
    optional_parts: list[OptionalPart] = Field(
        default_factory=list,
        description="parts the run goes on without when they fail (face: an expression the face cannot show is "
        "skipped); the fault is an incident either way",
    )
    tree: Any = Field(description="the behaviour tree")


class LibraryHeader(BaseModel):
    """An included file: subtrees only (and its own includes)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    include: list[str] = Field(default_factory=list)
    subtrees: dict[str, Any] = Field(default_factory=dict)


@dataclass(frozen=True)
class Where:
    source: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.source}:{self.line}:{self.column}"


@dataclass
class NodeDef:
    """One checked node: its spec, validated parameters, children, and where it was written."""

    spec: NodeSpec
    params: NodeParams
    children: list[NodeDef]
    label: str
    where: Where
    field_path: str
    source_map: SourceMap | None = None  # the file the node was written in, for a parameter's own position
    data_path: tuple[Hashable, ...] = ()  # the node's path in that file (its type key last)
    optional_parts: frozenset[str] = frozenset()  # the scenario's `optional_parts`, handed to the built node

    def issue(self, parameter: str, message: str) -> ConfigIssue:
        """A problem with one parameter, at the line it was written on (the node's own, for a shorthand)."""
        if self.source_map is None:
            return ConfigIssue(self.where.source, self.where.line, self.where.column, self.field_path, message)
        return self.source_map.issue((*self.data_path, parameter), message)

    def walk(self) -> Iterator[NodeDef]:
        yield self
        for child in self.children:
            yield from child.walk()


@dataclass
class Scenario:
    header: ScenarioHeader
    root: NodeDef
    path: Path | None
    sha256: str
    files: list[str] = field(default_factory=list)
    warnings: list[ConfigIssue] = field(default_factory=list)  # what may be a mistake but does not stop a run

    @property
    def name(self) -> str:
        return self.header.scenario

    def nodes(self) -> Iterator[NodeDef]:
        return self.root.walk()


@dataclass
class _SubtreeSource:
    data: Any
    source_map: SourceMap
    path: tuple[Hashable, ...]
    folder: Path


class _Parser:
    def __init__(self, registry: NodeRegistry) -> None:
        self.registry = registry
        self.issues: list[ConfigIssue] = []
        self.subtrees: dict[str, _SubtreeSource] = {}
        self.used: set[str] = set()
        self.files: list[str] = []
        self.loaded: set[Path] = set()

    # --- files and includes -----------------------------------------------------------------------------------
    def add_library(self, data: Any, source_map: SourceMap, folder: Path, include_stack: tuple[Path, ...]) -> None:
        """Register the subtrees of a document, after those of the files it includes."""
        for index, name in enumerate(data.get("include", []) if isinstance(data, dict) else []):
            self._include(str(name), folder, source_map, ("include", index), include_stack)
        subtrees = data.get("subtrees", {}) if isinstance(data, dict) else {}
        if not isinstance(subtrees, dict):
            return
        for name, tree in subtrees.items():
            if not isinstance(name, str) or not name:
                continue
            if name in self.subtrees:
                self.issues.append(source_map.issue(("subtrees", name), f"subtree {name!r} is defined twice"))
                continue
            self.subtrees[name] = _SubtreeSource(tree, source_map, ("subtrees", name), folder)

    def _include(
        self, name: str, folder: Path, source_map: SourceMap, at: tuple[Hashable, ...], stack: tuple[Path, ...]
    ) -> None:
        """Read an included file: only inside the including file's folder tree, and never echo a file that is not
        a scenario library (its name and line only)."""
        if Path(name).is_absolute():
            message = f"included file {name!r} is an absolute path; name a file in or below this file's folder"
            self.issues.append(source_map.issue(at, message))
            return
        home = folder.resolve()
        path = (home / name).resolve()
        if not path.is_relative_to(home):
            message = f"included file {name!r} is outside this file's folder; name a file in or below it"
            self.issues.append(source_map.issue(at, message))
            return
        if path in stack:
            chain = " -> ".join(item.name for item in (*stack[stack.index(path) :], path))
            self.issues.append(source_map.issue(at, f"the file includes itself ({chain})"))
            return
        if not path.exists():
            self.issues.append(source_map.issue(at, f"included file {name!r} does not exist (looked in {folder})"))
            return
        if path in self.loaded:  # two libraries including one file (a diamond) read it once
            return
        if len(self.loaded) >= MAX_INCLUDED_FILES:
            message = f"more than {MAX_INCLUDED_FILES} included files; is an include repeated by mistake?"
            self.issues.append(source_map.issue(at, message))
            return
        self.loaded.add(path)
        shown = str(_shown_name(source_map.source_name, name))
        try:  # the loader's messages never quote a file, so they can be shown for any file
            document = load_yaml_data(path, source_name=shown)
        except ConfigFileError as error:
            self.issues.extend(error.issues)
            return
        except ConfigError as error:  # refused whole (a device, a pipe, too large): said at the include
            self.issues.append(source_map.issue(at, f"included file {name!r}: {error.message}"))
            return
        if not isinstance(document.data, dict):  # a mapping of other keys is named by the loader, unquoted
            message = f"included file {name!r} is not a scenario library (a mapping with `subtrees:`)"
            self.issues.append(ConfigIssue(shown, 1, 1, "", message))
            return
        try:
            model_from_data(document.data, LibraryHeader, document.source_map)
        except ConfigFileError as error:
            self.issues.extend(error.issues)
            return
        self.files.append(str(path))
        self.add_library(document.data, document.source_map, path.parent, (*stack, path))

    # --- nodes ------------------------------------------------------------------------------------------------
    def node(
        self, data: Any, source_map: SourceMap, path: tuple[Hashable, ...], using: tuple[str, ...]
    ) -> NodeDef | None:
        label = data.get(NAME_KEY) if isinstance(data, dict) and len(data) == 2 else None
        types = [key for key in data if key != NAME_KEY] if isinstance(data, dict) and label is not None else []
        if isinstance(label, str) and len(types) == 1:  # `name:` beside the type labels the node
            data = {types[0]: data[types[0]]}
        elif not isinstance(data, dict) or len(data) != 1:
            got = f"keys {', '.join(map(str, data))}" if isinstance(data, dict) else _kind(data)
            hint = " (is a child indented too far?)" if isinstance(data, dict) and len(data) > 1 else ""
            message = f"a node is a mapping with one key, its type (and optionally `name:`); got {got}{hint}"
            self.issues.append(source_map.issue(path, message))
            return None
        ((node_type, value),) = data.items()
        node_path = (*path, node_type)
        line, column = source_map.locate(node_path)[1]
        where = Where(source_map.source_name, line, column)
        if node_type == SUBTREE:
            return self._subtree(value, source_map, node_path, using)
        if not isinstance(node_type, str) or node_type not in self.registry:
            hint = suggestion(str(node_type), [*self.registry.names(), SUBTREE]) or "; `nicol-app nodes` lists them"
            self.issues.append(source_map.issue(node_path, f"unknown node {node_type!r}{hint}"))
            return None
        spec = self.registry.get(node_type)
        params_data, children_data = self._split(spec, value, source_map, node_path)
        if params_data is None:
            return None
        children: list[NodeDef] = []
        for child_value, child_path in children_data:
            child = self.node(child_value, source_map, child_path, using)
            if child is not None:
                children.append(child)
        try:
            params = model_from_data(params_data, spec.params, source_map.within(node_path))
        except ConfigFileError as error:
            self.issues.extend(error.issues)
            return None
        if len(children) != len(children_data):
            return None
        if isinstance(label, str):
            params = params.model_copy(update={"name": label})
        label = params.name or _default_label(spec, params)
        return NodeDef(spec, params, children, label, where, source_map.field_name(node_path), source_map, node_path)

    def _split(
        self, spec: NodeSpec, value: Any, source_map: SourceMap, path: tuple[Hashable, ...]
    ) -> tuple[dict[str, Any] | None, list[tuple[Any, tuple[Hashable, ...]]]]:
        """Parameters apart from child nodes, with the shorthand forms expanded."""
        if spec.child_fields == ("children",) and isinstance(value, list):
            if not value:
                self.issues.append(source_map.issue(path, f"{spec.name} needs a non-empty list of children"))
                return None, []
            return {}, [(item, (*path, index)) for index, item in enumerate(value)]
        if value is None:
            value = {}
        if not isinstance(value, dict):
            if spec.shorthand is None:
                self.issues.append(
                    source_map.issue(path, f"{spec.name} takes a mapping of parameters, got {_kind(value)}")
                )
                return None, []
            value = {spec.shorthand: value}  # reported at the node's own position: the value sits there
        params = {key: item for key, item in value.items() if key not in spec.child_fields}
        children: list[tuple[Any, tuple[Hashable, ...]]] = []
        for child_field in spec.child_fields:
            if child_field not in value and child_field in spec.optional_children:
                continue
            if child_field not in value:
                self.issues.append(source_map.issue(path, f"{spec.name} needs `{child_field}:` (a node)"))
                return None, []
            item = value[child_field]
            if child_field == "children":
                if not isinstance(item, list) or not item:
                    self.issues.append(
                        source_map.issue((*path, child_field), f"{spec.name} needs a non-empty list of children")
                    )
                    return None, []
                children.extend((child, (*path, child_field, index)) for index, child in enumerate(item))
            else:
                children.append((item, (*path, child_field)))
        return params, children

    def _subtree(
        self, value: Any, source_map: SourceMap, path: tuple[Hashable, ...], using: tuple[str, ...]
    ) -> NodeDef | None:
        name = value.get("use") if isinstance(value, dict) else value
        if not isinstance(name, str):
            self.issues.append(source_map.issue(path, "subtree takes a name (`subtree: greet` or `{use: greet}`)"))
            return None
        source = self.subtrees.get(name)
        if source is None:
            known = ", ".join(sorted(self.subtrees)) or "none defined"
            hint = suggestion(name, sorted(self.subtrees))
            self.issues.append(source_map.issue(path, f"unknown subtree {name!r}{hint} (known: {known})"))
            return None
        if name in using:
            chain = " -> ".join((*using[using.index(name) :], name))
            self.issues.append(source_map.issue(path, f"subtree {name!r} uses itself ({chain})"))
            return None
        if len(using) >= MAX_SUBTREE_DEPTH:
            self.issues.append(source_map.issue(path, f"subtrees nest deeper than {MAX_SUBTREE_DEPTH}"))
            return None
        self.used.add(name)
        node = self.node(source.data, source.source_map, source.path, (*using, name))
        if node is not None and node.params.name is None:
            node.label = name
        return node


def _shown_name(including: str, name: str) -> Path:
    """How an included file is named in messages: beside the file that includes it, as that one is named."""
    return Path(including).parent / name if including else Path(name)


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return {str: "text", int: "a number", float: "a number", bool: "true/false", list: "a list"}.get(
        type(value), type(value).__name__
    )


def _default_label(spec: NodeSpec, params: NodeParams) -> str:
    if spec.shorthand is not None:
        value = getattr(params, spec.shorthand)
        text = f"{value!r}" if isinstance(value, str) else str(value)
        return f"{spec.name} {text if len(text) <= 40 else text[:37] + '...'}"
    return spec.name


def check_blackboard(root: NodeDef, initial_keys: Sequence[str]) -> list[ConfigIssue]:
    """Keys read before any node writes them, in the order the tree runs its nodes."""
    written = set(initial_keys)
    issues: list[ConfigIssue] = []
    for node in root.walk():
        for key in node.spec.reads(node.params):
            if key not in written:
                message = f"blackboard key {key!r} is read here before any node writes it"
                issues.append(
                    ConfigIssue(node.where.source, node.where.line, node.where.column, node.field_path, message)
                )
        written.update(node.spec.writes(node.params))
    return issues


def check_blackboard_values(root: NodeDef, header: ScenarioHeader, source_map: SourceMap) -> list[ConfigIssue]:
    """The header's starting values against every read of them, and each value a `set` writes from the file
    against the reads after it: a value no parameter reading it can take is refused at the value's line."""
    objects = header.world.object_names()
    starting = {key: value for key, value in header.blackboard.items() if _valid_key(key)}
    issues = []
    for problem in start_value_problems(root, starting, objects, source_map.source_name):
        line, column = source_map.value_position(("blackboard", problem.key))
        issues.append(
            ConfigIssue(
                source_map.source_name,
                line,
                column,
                source_map.field_name(("blackboard", problem.key)),
                problem.message,
            )
        )
    issues.extend(
        problem.writer.issue(problem.parameter, problem.message) for problem in written_value_problems(root, objects)
    )
    return issues


def override_problems(scenario: Scenario, overrides: Mapping[str, Any], shown_from: str | None) -> list[ValueProblem]:
    """Values given for a scenario's starting keys (a study condition's, `run --set`): an unknown key with the
    nearest known one, each value against every read of it, and else of the kind the scenario's own value is
    (a flag for a flag: a comparison such as `check` takes anything). `shown_from` names the file the problems are
    reported in (None: the command line)."""
    starting = scenario.header.blackboard
    problems = []
    for key in overrides:
        if key not in starting:
            listed = ", ".join(starting) or "none"
            message = (
                f"{scenario.name} has no blackboard key {key!r} (its keys: {listed}){suggestion(key, list(starting))}"
            )
            problems.append(ValueProblem(key, message))
    known = {key: value for key, value in overrides.items() if key in starting}
    misused = start_value_problems(scenario.root, known, scenario.header.world.object_names(), shown_from)
    problems.extend(misused)
    for key, value in known.items():
        kind = value_kind(starting[key])
        if key not in {problem.key for problem in misused} and starting[key] is not None and value_kind(value) != kind:
            problems.append(ValueProblem(key, f"{scenario.name} holds {kind} in {key!r}, not {value_kind(value)}"))
    return problems


def value_kind(value: Any) -> str:
    """A blackboard value's kind as a person names it: an override must be of the scenario's kind."""
    if isinstance(value, bool):
        return "a flag (true / false)"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return "null" if value is None else type(value).__name__


def check_names(
    nodes: Iterable[NodeDef], world: WorldConfig, vision_pipeline: str = DESCRIBE_PIPELINE
) -> list[ConfigIssue]:
    """Names the parameter models cannot judge alone: objects against the scenario's world (every field marked
    `world_object`), and, for a `vision_object` field of a node whose pipeline is a learned one (its `pipeline:` or
    the scenario's `skills.vision_pipeline`), against what the shipped models know. A `$key` waits for the run."""
    objects = world.object_names()
    issues: list[ConfigIssue] = []
    for node in nodes:
        for name, info in type(node.params).model_fields.items():
            given = getattr(node.params, name)
            values = [given] if isinstance(given, str) else list(given) if isinstance(given, list | tuple) else []
            for value in values:
                if not isinstance(value, str) or BLACKBOARD_REF.match(value):
                    continue
                if field_marker(info, WORLD_OBJECT) and value not in objects:
                    listed = ", ".join(objects) or "none"
                    hint = suggestion(value, objects)
                    issues.append(node.issue(name, f"no object {value!r} in the world{hint} (world.objects: {listed})"))
                elif field_marker(info, VISION_OBJECT) and value not in vision_objects():
                    pipeline = getattr(node.params, "pipeline", None) or vision_pipeline
                    if pipeline in LEARNED_PIPELINES:
                        known = ", ".join(vision_objects())
                        message = f"the {pipeline} pipeline's models know only {known}, not {value!r}"
                        issues.append(node.issue(name, f"{message} (use pipeline: describe)"))
    return issues


def vision_objects() -> tuple[str, ...]:
    """The objects the shipped vision models were trained on (read from the locator, loaded only when asked)."""
    from nicol.skills.vision.locate import KNOWN_OBJECTS

    return tuple(KNOWN_OBJECTS)


def required_capabilities(node: NodeDef) -> frozenset[str]:
    found: frozenset[str] = frozenset()
    for part in node.walk():
        found |= part.spec.requires
    return found


def chosen_branch(node: NodeDef, capabilities: frozenset[str] | None) -> NodeDef:
    """For `if_capable`: its child when the backend can run all of it (or no backend is chosen), else `otherwise`."""
    child, otherwise = node.children
    if capabilities is None or required_capabilities(child) <= capabilities:
        return child
    return otherwise


def _runnable(node: NodeDef, capabilities: frozenset[str]) -> Iterator[NodeDef]:
    """The nodes that will run on a backend: only the chosen branch of each `if_capable`."""
    if node.spec.name == IF_CAPABLE:
        yield from _runnable(chosen_branch(node, capabilities), capabilities)
        return
    yield node
    for child in node.children:
        yield from _runnable(child, capabilities)


def check_backend(root: NodeDef, backend: str, capabilities: frozenset[str]) -> list[ConfigIssue]:
    issues = []
    for node in _runnable(root, capabilities):
        missing = sorted(node.spec.requires - capabilities)
        if missing:
            message = f"node {node.spec.name!r} needs {', '.join(missing)}, which the {backend} backend lacks"
            issues.append(ConfigIssue(node.where.source, node.where.line, node.where.column, node.field_path, message))
    return issues


def load_scenario(
    path: Path,
    *,
    registry: NodeRegistry | None = None,
    backend: str | None = None,
    capabilities: frozenset[str] | None = None,
) -> Scenario:
    """Read and check a scenario file; every problem found is listed in one ConfigFileError."""
    registry = registry or default_registry()
    document = load_yaml_data(path)
    if not (isinstance(document.data, dict) and ({"scenario", "tree"} & set(document.data))):
        message = "not a scenario file (a mapping with `scenario:` and `tree:`)"  # its content is never echoed
        raise ConfigFileError([ConfigIssue(document.source_map.source_name, 1, 1, "", message)])
    try:
        header = model_from_data(document.data, ScenarioHeader, document.source_map)
    except ConfigFileError as error:
        raise ConfigFileError([_with_pipeline_hint(issue, document.data) for issue in error.issues]) from None
    parser = _Parser(registry)
    parser.add_library(document.data, document.source_map, path.parent, (path.resolve(),))
    root = parser.node(document.data["tree"], document.source_map, ("tree",), ())
    spare: list[NodeDef] = []
    for name in sorted(set(parser.subtrees) - parser.used):  # check what no tree uses yet, too
        unused = parser._subtree(name, document.source_map, ("subtrees", name), ())
        if unused is not None:
            spare.append(unused)
    issues = list(parser.issues)
    nodes = [node for part in spare for node in part.walk()]
    if root is not None:
        nodes[:0] = root.walk()
    issues.extend(check_names(_unique_nodes(nodes), header.world, header.skills.vision_pipeline))
    issues.extend(check_objects(_unique_nodes(nodes), header.world.objects, document.source_map))
    if root is not None:
        for name in header.blackboard:
            if not _valid_key(name):
                issues.append(document.source_map.issue(("blackboard", name), f"{name!r} is not a valid key"))
        issues.extend(check_blackboard(root, list(header.blackboard)))
        issues.extend(check_blackboard_values(root, header, document.source_map))
        if backend is not None and capabilities is not None:
            issues.extend(check_backend(root, backend, capabilities))
    if issues:
        issues.sort(
            key=lambda issue: (issue.source != document.source_map.source_name, issue.source, issue.line, issue.column)
        )
        raise ConfigFileError(_unique(issues))
    assert root is not None
    for node in root.walk():
        node.optional_parts = frozenset(header.optional_parts)
    warnings = person_script_warnings(header.world.person, root.walk(), header.blackboard, document.source_map)
    return Scenario(header, root, path, document.sha256, [str(path.resolve()), *parser.files], warnings)


def _with_pipeline_hint(issue: ConfigIssue, data: Any) -> ConfigIssue:
    """`skills.vision_pipeline: cnnn` answered like a node's `pipeline:`: with the nearest name."""
    skills = data.get("skills") if isinstance(data, dict) else None
    value = skills.get("vision_pipeline") if isinstance(skills, dict) else None
    if issue.field != "skills.vision_pipeline" or not isinstance(value, str):
        return issue
    known = ", ".join(LOCATE_PIPELINES)
    message = f"unknown vision pipeline {value!r}{suggestion(value, LOCATE_PIPELINES)} (known: {known})"
    return ConfigIssue(issue.source, issue.line, issue.column, issue.field, message)


def _unique_nodes(nodes: Iterable[NodeDef]) -> Iterator[NodeDef]:
    """Each node written once: a subtree used twice is checked once."""
    seen: set[tuple[str, int, int]] = set()
    for node in nodes:
        spot = (node.where.source, node.where.line, node.where.column)
        if spot not in seen:
            seen.add(spot)
            yield node


def _valid_key(key: str) -> bool:
    return KEY_REGEX.fullmatch(key) is not None


def _unique(issues: list[ConfigIssue]) -> list[ConfigIssue]:
    seen: set[ConfigIssue] = set()
    result = []
    for issue in issues:
        if issue not in seen:
            seen.add(issue)
            result.append(issue)
    return result


def build_tree(node: NodeDef, capabilities: frozenset[str] | None = None) -> py_trees.behaviour.Behaviour:
    """The py_trees behaviour for a checked node, children first; cheap (no robot), so a tree can be drawn.

    With a backend's capabilities, each `if_capable` becomes the branch that backend can run.
    """
    if node.spec.name == IF_CAPABLE:
        return build_tree(chosen_branch(node, capabilities), capabilities)
    children = [build_tree(child, capabilities) for child in node.children]
    built = node.spec.build(node.label, node.params, children)
    if isinstance(built, ContextNode):
        built.optional_parts = node.optional_parts
    return built
