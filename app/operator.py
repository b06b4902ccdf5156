"""Operator actions (Wizard-of-Oz): what a person at the console, a script or a test may do to a run.

One table, `OPERATOR_ACTIONS`, says for each action the argument it needs, when it applies and what it does. A
request is a JSON object `{"action": ..., ...}`: `parse_request` checks its shape (the action is known, its argument
is there and is text), `check_applies` checks it against what the run is doing now (an `OperatorView`: paused or
not, the running nodes, the open decision), so the console answers 4xx at once against the run's last published
state and queues the rest. `apply_operator` is the one way an action is done on a run (the console's queue,
`ScenarioRun.operator`, a replay): checked against the run now, applied between ticks in the run's thread, and
recorded as an `operator` event with its tick and what it changed, or why it was refused. Everything raises
`OperatorError` with one line.

The node table (`node_table`: every node with its id, `n0` the root, and depth) is what the operator names nodes by.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from nicol.behaviors.context import EventRecord
from nicol.behaviors.leaf import CueTiming, Forcible
from nicol.behaviors.operator_nodes import OperatorError, open_decision
from nicol.behaviors.skill_leaves import LookAtParams, TargetError, gaze_target
from nicol.config.errors import joined_lines
from nicol.face.presets import PRESET_NAMES
from nicol.skills.action import SkillAction, SkillStatus

if TYPE_CHECKING:
    from nicol.app.runner import ScenarioRun

MAX_TEXT_CHARS = 500
EXPRESSION_MORPH_STEPS = 4  # an expression the operator shows morphs in over this many ticks


# --- the node table ------------------------------------------------------------------------------------------------
class TreeRow(NamedTuple):
    id: str  # n0 is the root, then every node in file order
    node: Behaviour
    depth: int


def node_table(root: Behaviour) -> tuple[TreeRow, ...]:
    """Every node of the tree in file order with its id and depth."""
    rows: list[TreeRow] = []

    def walk(node: Behaviour, depth: int) -> None:
        rows.append(TreeRow(f"n{len(rows)}", node, depth))
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return tuple(rows)


# --- requests and what the checks see --------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatorRequest:
    action: str
    argument: Any = None  # the node, text, expression, target (a name or a point) or option

    def as_fields(self) -> dict[str, Any]:
        name = OPERATOR_ACTIONS[self.action].argument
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


Check = Callable[[OperatorRequest, OperatorView], None]
Apply = Callable[["ScenarioRun", OperatorRequest, OperatorView], str]


def operator_view(run: ScenarioRun) -> OperatorView:
    """The run now, as the checks see it (a run not started, or closed, has ended for the operator)."""
    live = run.live
    if live is None:
        return OperatorView(done=True, paused=run.paused, expressions=PRESET_NAMES)
    nodes = [NodeView(row.id, row.node.name, row.node.status.name, not row.node.children) for row in live.nodes]
    decision = open_decision(live.root)
    return OperatorView(
        done=run.done or not run.connected,
        paused=run.paused,
        nodes=nodes,
        decision_options=None if decision is None else decision.options,
        expressions=PRESET_NAMES,
    )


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


# --- the checks ------------------------------------------------------------------------------------------------------
def _applies_always(request: OperatorRequest, view: OperatorView) -> None:
    pass


def _check_pause(request: OperatorRequest, view: OperatorView) -> None:
    if view.paused:
        raise OperatorError("the run is paused already")


def _check_resume(request: OperatorRequest, view: OperatorView) -> None:
    if not view.paused:
        raise OperatorError("the run is not paused")


def _check_forced(request: OperatorRequest, view: OperatorView) -> None:
    running_node(view, str(request.argument))


def _check_expression(request: OperatorRequest, view: OperatorView) -> None:
    if view.expressions and request.argument not in view.expressions:
        raise OperatorError(f"unknown expression {request.argument!r} (known: {', '.join(view.expressions)})")


def _check_choice(request: OperatorRequest, view: OperatorView) -> None:
    if view.decision_options is None:
        raise OperatorError("no decision is waiting for an answer")
    if request.argument not in view.decision_options:
        raise OperatorError(f"{request.argument!r} is not an option ({', '.join(view.decision_options)})")


# --- the effects -----------------------------------------------------------------------------------------------------
def _pause(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    run.paused = True
    if not run.simulated_clock:  # real time goes on: the arms and head hold where they are
        for arm in run.robot.arms.values():
            arm.stop()
        run.robot.head.stop()
    return f"paused at {run.sim_time_s:.2f} s"


def _resume(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    run.paused = False
    return f"resumed at {run.sim_time_s:.2f} s"


def _stop(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    run.request_stop("stopped by the operator")
    return "the run stops at the next safe point"


def _estop(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    run.robot.stop_all("operator e-stop")
    return "e-stop engaged: every part holds"


def _forcing(status: Status, how: str) -> Apply:
    """Force the running leaf: it stops what it drives and answers `status` at its next tick (skip: success, its
    effect not had: what it drives is stopped and nothing it would write is written)."""

    def apply(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
        row = running_node(view, str(request.argument))
        node = next(found.node for found in run.node_table() if found.id == row.id)
        if not isinstance(node, Forcible):
            raise OperatorError(f"{row.label!r} cannot be forced (not a scenario leaf)")
        node.force(status, f"{how} by the operator")
        return f"{node.name} ({row.id}) {how}"

    return apply


def _choose(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    decision = open_decision(run.root)
    if decision is None:
        raise OperatorError("no decision is waiting for an answer")
    decision.answer(str(request.argument))
    return f"{decision.name}: {request.argument}"


def _say(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    text = str(request.argument)
    return run.operator_cues.start(request.action, run.skills.social.say(text), {"cue": "utterance", "text": text})


def _expression(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    name = str(request.argument)
    started = run.skills.social.show_expression(name, EXPRESSION_MORPH_STEPS)
    return run.operator_cues.start(request.action, started, {"cue": "expression", "expression": request.argument})


def _look_at(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
    try:
        target = LookAtParams.model_validate({"target": request.argument}).target
        started = run.skills.social.look_at(gaze_target(run.skills, target))
    except (ValueError, TargetError) as error:
        lines = str(error).splitlines()
        raise OperatorError(f"look_at: {lines[-1].strip() if lines else 'bad target'}") from None
    shown = target if isinstance(target, str) else str([round(float(v), 3) for v in target])
    return run.operator_cues.start(request.action, started, {"cue": "gaze", "target": shown})


class OperatorCues:
    """What the operator started (speech, an expression, a gaze), timed as a leaf times the tree's cues."""

    def __init__(self, events: EventRecord) -> None:
        self._events = events
        self._running: list[CueTiming] = []

    def start(self, action: str, started: SkillAction[Any], cue: dict[str, Any]) -> str:
        """Record the cue and time it from now on; OperatorError when the skill refused it at once."""
        if started.status is SkillStatus.FAILED:
            raise OperatorError(f"{action}: {joined_lines(started.reason)}")
        self._running.append(CueTiming.record(self._events, "operator", cue, started, source="operator"))
        return f"{cue['cue']} started"

    def poll(self) -> None:
        """Once a tick: poll each and record its timing; those that ended are dropped."""
        still: list[CueTiming] = []
        for cue in self._running:
            cue.action.poll()
            if not cue.update():
                still.append(cue)
        self._running = still

    def end(self) -> None:
        """The run ends: what the operator started ends with it."""
        for cue in self._running:
            cue.update(ending=True)
        self._running = []


# --- the table -------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatorAction:
    argument: str | None  # the request field it needs (None: none)
    check: Check  # OperatorError when it does not apply to the run now (a run that has ended takes none)
    apply: Apply  # do it on the run, between ticks; the answer says what it changed


OPERATOR_ACTIONS: dict[str, OperatorAction] = {
    "pause": OperatorAction(None, _check_pause, _pause),
    "resume": OperatorAction(None, _check_resume, _resume),
    "stop": OperatorAction(None, _applies_always, _stop),
    "estop": OperatorAction(None, _applies_always, _estop),
    "succeed": OperatorAction("node", _check_forced, _forcing(Status.SUCCESS, "succeeded")),
    "fail": OperatorAction("node", _check_forced, _forcing(Status.FAILURE, "failed")),
    "skip": OperatorAction("node", _check_forced, _forcing(Status.SUCCESS, "skipped")),
    "say": OperatorAction("text", _applies_always, _say),
    "expression": OperatorAction("expression", _check_expression, _expression),
    "look_at": OperatorAction("target", _applies_always, _look_at),
    "choose": OperatorAction("option", _check_choice, _choose),
}
OPERATOR_ARGUMENTS = tuple(dict.fromkeys(a.argument for a in OPERATOR_ACTIONS.values() if a.argument is not None))


def parse_request(request: Any) -> OperatorRequest:
    """The request's action and argument, or OperatorError saying what is wrong with it."""
    if not isinstance(request, Mapping):
        raise OperatorError('an operator request is a JSON object {"action": ...}')
    action = request.get("action")
    if not isinstance(action, str) or action not in OPERATOR_ACTIONS:
        raise OperatorError(f"unknown action {str(action)[:40]!r} (actions: {', '.join(OPERATOR_ACTIONS)})")
    name = OPERATOR_ACTIONS[action].argument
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


def check_applies(request: OperatorRequest, view: OperatorView) -> None:
    """OperatorError when the action does not apply to the run now."""
    if view.done:
        raise OperatorError("the run has ended")
    OPERATOR_ACTIONS[request.action].check(request, view)


def apply_operator(run: ScenarioRun, request: Any) -> dict[str, Any]:
    """Apply one operator action now (call it between ticks, in the run's thread); every one is recorded as an
    `operator` event with its arguments, the tick and what it changed (or why it was refused).

    `request` is `{"action": one of OPERATOR_ACTIONS, its argument ("node", "text", ...): ...}`; OperatorError (one
    line) for a request that is malformed or does not apply now.
    """
    try:
        parsed = parse_request(request)
        view = operator_view(run)
        check_applies(parsed, view)
        changed = OPERATOR_ACTIONS[parsed.action].apply(run, parsed, view)
    except OperatorError as error:
        action = request.get("action") if isinstance(request, Mapping) else None
        run.events.record("operator", action=str(action), tick=run.ticks, refused=str(error))
        raise
    run.events.record("operator", **parsed.as_fields(), tick=run.ticks, changed=changed)
    return {"ok": True, "action": parsed.action, "changed": changed}
