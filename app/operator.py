"""Operator actions (Wizard-of-Oz): what a person at the console may do to a run, checked before it is applied.

A request is a JSON object `{"action": ..., ...}`. `parse_request` checks its shape (the action is known, its
arguments are there and are text); `check_applies` checks it against what the run is doing now (an `OperatorView`:
paused or not, the running nodes, the open decision), so the console answers 4xx at once for an action that does
not apply and the run applies the rest between ticks, in its own thread. Both raise `OperatorError` with one line.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from nicol.behaviors.operator_nodes import OperatorError

# action -> the argument it needs (None: none)
ACTIONS: dict[str, str | None] = {
    "pause": None,
    "resume": None,
    "stop": None,
    "estop": None,
    "succeed": "node",
    "fail": "node",
    "skip": "node",
    "say": "text",
    "expression": "expression",
    "look_at": "target",
    "choose": "option",
}
FORCING_ACTIONS = ("succeed", "fail", "skip")
MAX_TEXT_CHARS = 500


@dataclass(frozen=True)
class OperatorRequest:
    action: str
    argument: Any = None  # the node, text, expression, target (a name or a point) or option

    def as_fields(self) -> dict[str, Any]:
        name = ACTIONS[self.action]
        return {"action": self.action} if name is None else {"action": self.action, name: self.argument}


@dataclass(frozen=True)
class NodeView:
    id: str
    label: str
    status: str
    leaf: bool


@dataclass(frozen=True)
class OperatorView:
    """What the checks need to know of a run, taken from the run itself or from its last published state."""

    done: bool
    paused: bool
    nodes: Sequence[NodeView] = ()
    decision_options: Sequence[str] | None = None
    expressions: Sequence[str] = field(default_factory=tuple)


def parse_request(request: Any) -> OperatorRequest:
    """The request's action and argument, or OperatorError saying what is wrong with it."""
    if not isinstance(request, Mapping):
        raise OperatorError('an operator request is a JSON object {"action": ...}')
    action = request.get("action")
    if not isinstance(action, str) or action not in ACTIONS:
        raise OperatorError(f"unknown action {str(action)[:40]!r} (actions: {', '.join(ACTIONS)})")
    name = ACTIONS[action]
    if name is None:
        return OperatorRequest(action)
    if name not in request:
        raise OperatorError(f"{action} needs {name!r}")
    value = request[name]
    if name == "target" and isinstance(value, list | tuple):
        if len(value) not in (2, 3) or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            raise OperatorError("look_at: a target is a name or a point [x, y, z] or table [x, y] [m]")
        return OperatorRequest(action, [float(v) for v in value])
    if not isinstance(value, str) or not value.strip():
        raise OperatorError(f"{action}: {name} is a non-empty text")
    if len(value) > MAX_TEXT_CHARS:
        raise OperatorError(f"{action}: {name} is longer than {MAX_TEXT_CHARS} characters")
    return OperatorRequest(action, value.strip())


def running_node(view: OperatorView, wanted: str) -> NodeView:
    """The running leaf named by id, or by label among the running nodes (labels repeat; ids do not)."""
    by_id = [node for node in view.nodes if node.id == wanted]
    candidates = by_id or [node for node in view.nodes if node.label == wanted]
    if not candidates:
        raise OperatorError(f"no node {wanted!r} in the tree")
    running = [node for node in candidates if node.status == "RUNNING"]
    if not running:
        raise OperatorError(f"{wanted!r} is not running ({candidates[0].status.lower()})")
    leaves = [node for node in running if node.leaf]
    if not leaves:
        raise OperatorError(f"{wanted!r} is not a leaf: succeed, fail or skip the running leaf under it")
    return leaves[0]


def check_applies(request: OperatorRequest, view: OperatorView) -> None:
    """OperatorError when the action does not apply to the run now."""
    if view.done:
        raise OperatorError("the run has ended")
    action = request.action
    if action == "pause" and view.paused:
        raise OperatorError("the run is paused already")
    if action == "resume" and not view.paused:
        raise OperatorError("the run is not paused")
    if action in FORCING_ACTIONS:
        running_node(view, str(request.argument))
    if action == "expression" and view.expressions and request.argument not in view.expressions:
        raise OperatorError(f"unknown expression {request.argument!r} (known: {', '.join(view.expressions)})")
    if action == "choose":
        if view.decision_options is None:
            raise OperatorError("no decision is waiting for an answer")
        if request.argument not in view.decision_options:
            raise OperatorError(f"{request.argument!r} is not an option ({', '.join(view.decision_options)})")
