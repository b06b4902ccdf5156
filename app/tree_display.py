"""How a scenario's tree is shown: pictures for `show` and the live view of `run --show`.

Pictures are drawn from the checked scenario, not through py_trees' `dot_tree`, which prefixes each composite
with a unicode symbol most fonts lack, adds asterisks to repeated names and titles every graph "pastafarianism".
Here every node has an id of its own (`n0`, `n1`, ...), its label stays as the file wrote it (its `name:`, or its
type and main parameter), and the scenario's name is the graph's title.

The live view prints one line per status change (robot time, node, new status, why it failed: `failure_reason`,
in the words of the node below that failed, never py_trees' own bookkeeping).
"""

from __future__ import annotations

import shutil
import subprocess
import textwrap
from pathlib import Path

import py_trees
import pydot
from py_trees.common import Status
from rich.text import Text
from rich.tree import Tree

from nicol.behaviors.failures import failure_reason
from nicol.behaviors.scenario import NodeDef, Scenario
from nicol.behaviors.skill_leaves import words_said
from nicol.config.errors import ConfigError, joined_lines

DRAWINGS = (".svg", ".png", ".dot", ".txt")
MAX_LABEL_CHARS = 48  # parameters beyond this are cut short in a picture (the file has them all)
LABEL_LINE_CHARS = 20  # a picture's labels are wrapped to lines this long, so the columns stay narrow
STATUS_WORDS = {
    Status.RUNNING: "running",
    Status.SUCCESS: "success",
    Status.FAILURE: "failure",
    Status.INVALID: "interrupted",
}
NOT_RUN_YET = "not run yet"  # a node py_trees calls INVALID that has never run
NOT_RUNNING = "not running"  # one that ran and was reset since (finished, interrupted, or its branch restarted)
STATUS_STYLES = {Status.RUNNING: "yellow", Status.SUCCESS: "green", Status.FAILURE: "red", Status.INVALID: "dim"}
# Node looks, as py_trees draws them, so a picture reads the same as its documentation.
_SHAPES = {"sequence": "box", "selector": "octagon", "parallel": "parallelogram"}
_COLOURS = {"composite": "#ffd27f", "decorator": "#eeeeee", "leaf": "#d9e8f5"}
_SELECTOR_COLOUR = "#9fe5f0"
_PARALLEL_COLOUR = "#ffe680"


# --- pictures ----------------------------------------------------------------------------------------------------
def check_drawing_suffix(out: Path) -> str:
    """The drawing format named by the file's suffix, or a ConfigError naming --out."""
    suffix = out.suffix.lower()
    if suffix not in DRAWINGS:
        raise ConfigError(
            f"cannot draw to {suffix or 'a file without a suffix'}; use {', '.join(DRAWINGS)}", field="--out"
        )
    return suffix


def _field_names(node: NodeDef) -> list[str]:
    """What each child is to its parent (`condition`, `then`, `otherwise`, ...); empty where there is no choice
    (a list of children, a decorator's one child)."""
    fields = node.spec.child_fields
    if len(fields) < 2:
        return [""] * len(node.children)
    present = [name for name in fields if name not in node.spec.optional_children]
    present += [name for name in fields if name in node.spec.optional_children]  # optional ones come last
    return present[: len(node.children)]


def _type_note(node: NodeDef) -> str:
    """The node's type, when its label (a `name:` or a subtree's name) does not already say it."""
    kind = node.spec.name
    return "" if node.label == kind or node.label.startswith(kind + " ") else kind


def display_label(node: NodeDef) -> str:
    """The label a picture shows: as the file wrote it, or, for a bare type, the type and the parameters given."""
    if node.label != node.spec.name:
        return node.label
    given = [name for name in type(node.params).model_fields if name in node.params.model_fields_set - {"name"}]
    if not given:
        return node.label
    words = []
    for name in given:
        value = getattr(node.params, name)
        words.append(f"{name}={value!r}" if isinstance(value, str) else f"{name}={value}")
    text = " ".join(words)
    return f"{node.label} {text if len(text) <= MAX_LABEL_CHARS else text[: MAX_LABEL_CHARS - 3] + '...'}"


def tree_text(scenario: Scenario) -> str:
    """The tree as indented text: one node a line, its type beside a label that does not give it."""
    lines = [scenario.name]

    def walk(node: NodeDef, prefix: str, last: bool, role: str) -> None:
        branch = "└── " if last else "├── "
        note = _type_note(node)
        role_text = f"{role}: " if role else ""
        label = joined_lines(display_label(node))
        lines.append(f"{prefix}{branch}{role_text}{label}" + (f"  ({note})" if note else ""))
        inner = prefix + ("    " if last else "│   ")
        for index, (child, child_role) in enumerate(zip(node.children, _field_names(node), strict=True)):
            walk(child, inner, index == len(node.children) - 1, child_role)

    walk(scenario.root, "", True, "")
    return "\n".join(lines) + "\n"


def _quoted(text: str) -> str:
    """A graphviz string: quotes and backslashes escaped, so labels show as written (never read as HTML)."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def _wrapped(text: str, role: str) -> str:
    """A graphviz label on lines of at most `LABEL_LINE_CHARS` (a longer word stays whole), below the node's role
    for its parent (`condition:`, `then:`) where it has one: in the node, as an edge label would double the ranks."""
    lines = textwrap.wrap(joined_lines(text), LABEL_LINE_CHARS, break_long_words=False, break_on_hyphens=False)
    return "\\n".join(_quoted(line)[1:-1] for line in [f"{role}:"] * bool(role) + (lines or [""])).join('""')


def _looks(node: NodeDef) -> dict[str, str]:
    kind = node.spec.kind
    colour = {"selector": _SELECTOR_COLOUR, "parallel": _PARALLEL_COLOUR}.get(node.spec.name, _COLOURS[kind])
    if node.spec.name in _SHAPES or kind == "composite":
        return {"shape": _SHAPES.get(node.spec.name, "box"), "style": "filled", "fillcolor": _quoted(colour)}
    return {"shape": "box", "style": '"rounded,filled"', "fillcolor": _quoted(colour)}  # narrower than an ellipse


def tree_graph(scenario: Scenario) -> pydot.Dot:
    """The tree as a graphviz graph: unique node ids, labels as written, the scenario's name as the title.

    Drawn left to right with wrapped labels: a tree is far wider (its leaves) than deep, so top-down it would be a
    strip several pages wide; this way the shipped scenarios fit a page's width (at most 2000 px)."""
    graph = pydot.Dot(
        graph_name=_quoted(scenario.name),
        graph_type="digraph",
        label=_quoted(scenario.name),
        labelloc="t",
        rankdir="LR",
        ranksep="0.15",
        nodesep="0.1",
        ordering="out",
        fontname="sans-serif",
    )
    graph.set_node_defaults(fontname="sans-serif", fontsize="10", margin=_quoted("0.06,0.04"))
    ids = (f"n{number}" for number in range(1_000_000))

    def add(node: NodeDef, role: str) -> str:
        node_id = next(ids)
        tooltip = f"{node.spec.name}, line {node.where.line}"
        drawn = pydot.Node(node_id, label=_wrapped(display_label(node), role), tooltip=_quoted(tooltip))
        for name, value in _looks(node).items():
            drawn.set(name, value)
        graph.add_node(drawn)
        for child, child_role in zip(node.children, _field_names(node), strict=True):
            graph.add_edge(pydot.Edge(node_id, add(child, child_role)))
        return node_id

    add(scenario.root, "")
    return graph


def write_drawing(scenario: Scenario, out: Path) -> None:
    """Draw the scenario's tree to `out` (.svg, .png, .dot or .txt, by its suffix)."""
    suffix = check_drawing_suffix(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".txt":
            out.write_text(tree_text(scenario), encoding="utf-8")
            return
        graph = tree_graph(scenario)
        if suffix == ".dot":
            out.write_text(graph.to_string(), encoding="utf-8")
            return
        out.write_bytes(_render(graph, suffix[1:]))
    except OSError as error:
        raise ConfigError(f"cannot write {out}: {error.strerror or error}", field="--out") from None


def _render(graph: pydot.Dot, image_format: str) -> bytes:
    """Graphviz's `dot` run on the graph's text (directly: pydot would print dot's complaints to stdout)."""
    program = shutil.which("dot")
    if program is None:
        raise ConfigError("drawing needs graphviz's `dot` (apt install graphviz)", field="--out")
    done = subprocess.run(
        [program, f"-T{image_format}"], input=graph.to_string().encode("utf-8"), capture_output=True, check=False
    )
    if done.returncode != 0:
        complaint = " ".join(done.stderr.decode("utf-8", "replace").split()) or f"exit code {done.returncode}"
        raise ConfigError(f"graphviz could not draw the tree: {complaint}", field="--out")
    return done.stdout


# --- the live view -----------------------------------------------------------------------------------------------
def status_word(status: Status, *, ran: bool) -> str:
    """A node's status as a person reads it in the console: py_trees' INVALID says only that the node is not
    running now, `ran`: whether it ever did this run."""
    if status is Status.INVALID:
        return NOT_RUNNING if ran else NOT_RUN_YET
    return STATUS_WORDS[status]


def status_line(time_s: float, node: py_trees.behaviour.Behaviour) -> str:
    """One line: robot time, the node, its new status, the words a `say` said (where its label does not show
    them: a `${key}` filled in), and why when it failed."""
    line = f"{time_s:8.2f} s  {joined_lines(node.name)}: {STATUS_WORDS[node.status]}"
    said = words_said(node)
    if said is not None and said not in node.name:
        line += f" (said {joined_lines(said)!r})"
    if node.status is Status.FAILURE:
        reason = joined_lines(failure_reason(node))
        if reason:
            line += f" ({reason})"
    return line


class StatusChanges:
    """The status changes of a tree since the last look, as lines for a log (tick by tick, no wall clock).

    Within one tick what finished comes first, children before their parents, then what started, parents first:
    the order a person reads "this ended, so that began".
    """

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        self.root = root
        self._last: dict[int, Status] = {}

    def lines(self, time_s: float) -> list[str]:
        ended: list[str] = []
        started: list[tuple[int, str]] = []
        for node in self.root.iterate():  # children before parents
            before = self._last.get(id(node), Status.INVALID)
            if node.status is before:
                continue
            self._last[id(node)] = node.status
            if node.status is Status.RUNNING:
                started.append((_depth(node), status_line(time_s, node)))
            elif node.status is not Status.INVALID or before is Status.RUNNING:
                ended.append(status_line(time_s, node))  # (a finished node reset for its next run is no news)
        started.sort(key=lambda item: item[0])  # stable: siblings keep their order
        return ended + [line for _, line in started]


def _depth(node: py_trees.behaviour.Behaviour) -> int:
    depth = 0
    while node.parent is not None:
        node, depth = node.parent, depth + 1
    return depth


def live_tree(root: py_trees.behaviour.Behaviour, title: str) -> Tree:
    """The tree for a terminal, bounded: only what runs is opened; finished and waiting branches stay one line."""
    view = Tree(Text(title, style="bold"))

    def add(parent: Tree, node: py_trees.behaviour.Behaviour) -> None:
        text = Text(node.name)
        if node.status is not Status.INVALID:
            text.append(f"  {STATUS_WORDS[node.status]}", style=STATUS_STYLES[node.status])
        branch = parent.add(text)
        if node.status is Status.RUNNING:
            for child in node.children:
                add(branch, child)

    add(view, root)
    return view
