"""The thread-safe bridge between a run (its own thread, ticking the tree) and the console server (another).

The run side, between ticks: `after_tick(run)` applies the operator actions the server handed over, publishes a state
snapshot at a bounded rate (plain values built on the tick, as the tree may not be read from another thread; the
JSON text is made off the tick) and renders a camera picture only while a page is looking at it, at a few frames
per second. Log records go out to the stream's clients in batches, and are built only while one listens (the
timeline's few kinds are always kept, for a page that connects late). The server side never touches the tree: it
reads the last snapshot, checks an operator request against it (4xx at once when it does not apply) and hands the
rest to the run with a future that the run completes with its answer, after the state that shows the change is
published. The console's own refusals go to the run the same way, so the run's thread writes them to the study log
(the log is written from that one thread only); the tick never waits for the server.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from nicol.app.operator import (
    OperatorRequest,
    OperatorView,
    apply_operator,
    check_applies,
    operator_view,
    parse_request,
)
from nicol.app.study_log import event_record
from nicol.app.tree_display import status_word
from nicol.behaviors.context import ScenarioEvent
from nicol.behaviors.operator_nodes import OperatorError, decision_view, open_decision
from nicol.behaviors.skill_leaves import PERSON_TARGET_NAMES, words_said
from nicol.face.frame import FaceFrame
from nicol.face.presets import PRESET_NAMES
from nicol.hardware.arrays import jsonable
from nicol.hardware.interfaces import Camera

if TYPE_CHECKING:
    from nicol.app.runner import ScenarioRun

STATE_INTERVAL_S = 0.1  # the snapshot is taken at most ten times a second (wall)
FRAME_INTERVAL_S = 0.5  # each camera a page looks at is rendered at most twice a second (wall)
RECORD_INTERVAL_S = 0.05  # records go out in batches, at most twenty a second (wall)
PREVIEW_WIDTH_PX = 240  # a simulated camera renders the console's picture this wide (a full eye frame: ~0.2 s)
FRAME_WANTED_S = 2.0  # a camera counts as looked at for this long after its last request
RECENT_RECORDS = 300  # records a page that connects late is sent first
CLIENT_QUEUE = 1000  # messages a slow client may fall behind before it is sent a fresh state instead
SHOWN_CAMERAS = ("left_eye", "right_eye", "overview")
TIMELINE_KINDS = frozenset({"cue", "human", "operator", "decision", "incident", "note"})
MAX_VALUE_CHARS = 200  # a page is sent values cut: texts this long, lists of 50, floats to 4 digits
MAX_VALUE_ITEMS = 50
VALUE_DIGITS = 4
ANSWER_TIMEOUT_S = 5.0  # how long a request waits for the run to take it before it is withdrawn (wall)
MAX_BACKLOG = 10_000  # requests and refusals waiting for the run; beyond, refused and counted in one record
MAX_ACTION_CHARS = 40  # a refused request's action, as the log records it


class RunBusyError(OperatorError):
    """The run is not taking requests now (too many wait): the console answers 503."""


@dataclass(frozen=True)
class _Waiting:
    """A request checked against the last state; the run completes `answer` when it has applied or refused it."""

    request: OperatorRequest
    answer: Future[dict[str, Any]]


@dataclass(frozen=True)
class _Refused:
    """A request the console refused before the run saw it, for the run to record in its log."""

    action: str
    reason: str


_Answers = list[tuple[Future[dict[str, Any]], dict[str, Any] | BaseException]]  # the run's answers to hand back


def action_of(request: Any) -> str:
    """A request's action as the log records it, also for a malformed one (the run's own refusals do the same)."""
    action = request.get("action") if isinstance(request, Mapping) else None
    return str(action)[:MAX_ACTION_CHARS]


def _shown(value: Any) -> Any:
    """A blackboard value as a page is sent it (arrays as lists, long lists and texts cut, floats rounded)."""
    return jsonable(value, float_digits=VALUE_DIGITS, max_items=MAX_VALUE_ITEMS, max_text_chars=MAX_VALUE_CHARS)


@dataclass
class _Client:
    loop: asyncio.AbstractEventLoop
    messages: asyncio.Queue[dict[str, Any]]
    behind: bool = False


@dataclass
class Frame:
    number: int
    picture: np.ndarray


@dataclass
class _Snapshot:
    state: dict[str, Any] = field(default_factory=dict)
    view: OperatorView = field(default_factory=lambda: OperatorView(done=True, paused=False))
    face: FaceFrame | None = None


class ConsoleBridge:
    def __init__(
        self,
        *,
        wall_clock: Callable[[], float] = time.monotonic,
        pace: float | None = None,
        answer_timeout_s: float = ANSWER_TIMEOUT_S,
    ) -> None:
        self._wall_clock = wall_clock
        self.answer_timeout_s = answer_timeout_s
        self._lock = threading.Lock()
        self._snapshot = _Snapshot()
        self._inbox: queue.Queue[_Waiting | _Refused] = queue.Queue()
        self._unrecorded = 0  # refusals made while the backlog was full, recorded as one record
        self.action_arrived = threading.Event()
        self._clients: list[_Client] = []
        self._recent: deque[dict[str, Any]] = deque(maxlen=RECENT_RECORDS)
        self._last_failure: dict[str, Any] | None = None
        self._last_state_s = -float("inf")
        self._last_records_s = -float("inf")
        self._pending: list[dict[str, Any]] = []
        self._previews: dict[str, Camera] = {}
        self._frames: dict[str, Frame] = {}
        self._frame_numbers = 0
        self._wanted: dict[str, float] = {}
        self._rendered_s: dict[str, float] = {}
        self.camera_names: tuple[str, ...] = ()
        self.pace = pace
        self._wall_time_s: Callable[[], float] = lambda: 0.0
        self.ended = False

    # --- the run's side (its own thread, between ticks) -------------------------------------------------------
    def attach(self, run: ScenarioRun) -> None:
        """Listen to the run's records; call after the run has started."""
        self._wall_time_s = run.wall_time_s
        self.camera_names = tuple(name for name in SHOWN_CAMERAS if name in run.robot.cameras)
        for event in run.events.events:
            self._on_event(event)
        run.events.listen(self._on_event)
        self.publish(run, force=True)

    def after_tick(self, run: ScenarioRun) -> None:
        """Apply the operator's requests and record the console's refusals, publish the state, then answer each
        request (its answer is seen with the state it made) and render any wanted picture; never waits."""
        answers: _Answers = []
        try:
            applied = self.apply_actions(run, answers)
            self.flush_records(force=applied or run.done)
            self.publish(run, force=applied or run.done)
        finally:
            _settle(answers)
        self._render_wanted(run)

    def apply_actions(self, run: ScenarioRun, answers: _Answers) -> bool:
        """Take everything handed over since the last tick, in order; the answers to give are added to `answers`."""
        handled = False
        self.action_arrived.clear()
        while True:
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                break
            handled = True
            if isinstance(item, _Refused):
                run.events.record("operator", action=item.action, tick=run.ticks, refused=item.reason)
            elif not item.answer.set_running_or_notify_cancel():  # the console gave up waiting: never applied
                reason = f"withdrawn: the run did not take it within {self.answer_timeout_s:g} s"
                run.events.record("operator", action=item.request.action, tick=run.ticks, refused=reason)
            else:
                try:
                    answers.append((item.answer, apply_operator(run, item.request.as_fields())))
                except OperatorError as error:  # refused now (the run moved on): recorded by the run
                    answers.append((item.answer, error))
                except BaseException as error:  # a fault of the run's: it ends the run, the console says so
                    answers.append((item.answer, error))
                    raise
        with self._lock:
            unrecorded, self._unrecorded = self._unrecorded, 0
        if unrecorded:
            reason = f"{unrecorded} requests refused while {MAX_BACKLOG} waited for the run (not recorded one by one)"
            run.events.record("operator", action="None", tick=run.ticks, refused=reason)
        return handled

    def publish(self, run: ScenarioRun, *, force: bool = False) -> None:
        now_s = self._wall_clock()
        if not force and now_s - self._last_state_s < STATE_INTERVAL_S:
            return
        self._last_state_s = now_s
        state = self._state_of(run)
        view = operator_view(run)
        face = run.robot.face.current if run.connected else self._snapshot.face
        with self._lock:
            self._snapshot = _Snapshot(state, view, face)
            clients = list(self._clients)
        for client in clients:
            self._send(client, {"type": "state", "state": state})

    def flush_records(self, *, force: bool = False) -> None:
        """Send the records written since the last batch to every client, as one message."""
        now_s = self._wall_clock()
        if not force and now_s - self._last_records_s < RECORD_INTERVAL_S:
            return
        self._last_records_s = now_s
        with self._lock:
            batch, self._pending = self._pending, []
            clients = list(self._clients)
        if batch:
            for client in clients:
                self._send(client, {"type": "records", "records": batch})

    def end(self, run: ScenarioRun) -> None:
        """The run is over: what was handed over is recorded (a request refused by the run, as it has ended), the
        last records and state go out, then every stream is told so and closed. Later requests are refused at
        once, unrecorded: the log is finished."""
        with self._lock:
            self.ended = True
        answers: _Answers = []
        try:
            self.apply_actions(run, answers)
        finally:
            _settle(answers)
        self.flush_records(force=True)
        self.publish(run, force=True)
        self.ended = True
        with self._lock:
            clients = list(self._clients)
        for client in clients:
            self._send(client, {"type": "end"})

    def _state_of(self, run: ScenarioRun) -> dict[str, Any]:
        live = run.live
        nodes = [
            {
                "id": node_id,
                "label": node.name,
                "status": node.status.name,
                "shown": status_word(node.status, ran=run.has_run(node)),
                "depth": depth,
                "kind": type(node).__name__,
                "message": node.feedback_message if node.status.name != "INVALID" else "",
                **({} if (said := words_said(node)) is None else {"said": said}),
            }
            for node_id, node, depth in ([] if live is None else live.nodes)
        ]
        incidents = run.incidents
        connected = run.connected
        return {
            "scenario": run.scenario.name,
            "backend": run.backend.name,
            "status": run.summary().status if run.done else ("paused" if run.paused else "running"),
            "reason": run.reason,
            "sim_time_s": round(run.sim_time_s if connected else run.summary().sim_time_s, 3),
            "wall_time_s": round(run.wall_time_s(), 3),
            "ticks": run.ticks,
            "paused": run.paused,
            "pace": self.pace,
            "nodes": nodes,
            "running_path": [node["id"] for node in nodes if node["status"] == "RUNNING"],
            "last_failure": self._last_failure,
            "blackboard": {} if live is None else _shown(live.blackboard.snapshot()),
            "decision": None if live is None else decision_view(open_decision(live.root)),
            "safety": {
                "estop": run.robot.estop_reason() if connected else None,
                "clipped": sum(1 for incident in incidents if incident.kind == "clipped"),
                "bus_faults": sum(1 for incident in incidents if incident.kind in ("bus_fault", "bus_error")),
                "incidents": [
                    {"sim_time_s": item.sim_time_s, "kind": item.kind, "subject": item.subject, "detail": item.detail}
                    for item in incidents[-20:]
                ],
            },
            "cameras": list(self.camera_names),
            "expressions": list(PRESET_NAMES),
            "gaze_targets": list(PERSON_TARGET_NAMES),
        }

    def _on_event(self, event: ScenarioEvent) -> None:
        """Keep a timeline record for late pages and queue every record while a page listens (none built else)."""
        if event.kind == "status" and event.fields.get("status") == "FAILURE":
            self._last_failure = {  # a composite's own message is py_trees' bookkeeping: the failing leaf's words
                "node": event.fields.get("node"),
                "reason": event.fields.get("reason") or event.fields.get("message", ""),
                "sim_time_s": round(event.sim_time_s, 6),
            }
        timeline = event.kind in TIMELINE_KINDS
        with self._lock:
            if not (timeline or self._clients):
                return
            record = event_record(event, self._wall_time_s())
            if timeline:
                self._recent.append(record)
            if self._clients:
                self._pending.append(record)

    def _render_wanted(self, run: ScenarioRun) -> None:
        """At most one picture per tick, each wanted camera at most every FRAME_INTERVAL_S."""
        now_s = self._wall_clock()
        with self._lock:
            wanted = [name for name, until_s in self._wanted.items() if until_s >= now_s]
        due = [name for name in wanted if now_s - self._rendered_s.get(name, -float("inf")) >= FRAME_INTERVAL_S]
        if not due or not run.connected:
            return
        name = min(due, key=lambda item: self._rendered_s.get(item, -float("inf")))
        self._rendered_s[name] = now_s
        camera = run.robot.cameras[name]
        picture = self._preview(name, camera).capture()
        with self._lock:
            self._frame_numbers += 1
            self._frames[name] = Frame(self._frame_numbers, picture)

    def _preview(self, name: str, camera: Camera) -> Camera:
        """The camera at the console's size, made once (a simulated one renders fewer pixels, the same view)."""
        found = self._previews.get(name)
        if found is None:
            found = self._previews[name] = camera.preview(PREVIEW_WIDTH_PX)
        return found

    # --- the server's side ---------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        with self._lock:
            return self._snapshot.state

    def face(self) -> FaceFrame | None:
        with self._lock:
            return self._snapshot.face

    def recent_records(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self._recent)

    def submit(self, request: Any) -> Future[dict[str, Any]]:
        """Check a request against the last state and hand it to the run; the future brings the run's answer.
        OperatorError (one line) when it does not apply, handed to the run's log as well; RunBusyError when too many
        wait for the run."""
        if self.ended:
            raise OperatorError("the run has ended")
        try:
            parsed = parse_request(request)
            with self._lock:
                view = self._snapshot.view
            check_applies(parsed, view)
        except OperatorError as error:
            self.refuse(action_of(request), str(error))
            raise
        answer: Future[dict[str, Any]] = Future()
        if not self._hand(_Waiting(parsed, answer)):
            if self.ended:
                raise OperatorError("the run has ended")
            raise RunBusyError(f"the run is not taking requests now ({MAX_BACKLOG} wait): try again")
        return answer

    def refuse(self, action: str, reason: str) -> None:
        """Hand a refusal the console made to the run, which records it (once the run has ended: not recorded)."""
        self._hand(_Refused(action[:MAX_ACTION_CHARS], reason))

    def _hand(self, item: _Waiting | _Refused) -> bool:
        """Give an item to the run's thread; False when the run has ended or too many wait (a refusal is counted)."""
        with self._lock:
            if self.ended:
                return False
            if self._inbox.qsize() >= MAX_BACKLOG:
                self._unrecorded += 1
                return False
            self._inbox.put(item)
        self.action_arrived.set()
        return True

    def frame(self, camera: str) -> Frame | None:
        """The last picture of a camera, and a note that a page wants the next ones."""
        with self._lock:
            self._wanted[camera] = self._wall_clock() + FRAME_WANTED_S
            return self._frames.get(camera)

    def subscribe(self, loop: asyncio.AbstractEventLoop) -> asyncio.Queue[dict[str, Any]]:
        messages: asyncio.Queue[dict[str, Any]] = asyncio.Queue(CLIENT_QUEUE)
        with self._lock:
            self._clients.append(_Client(loop, messages))
        return messages

    def unsubscribe(self, messages: asyncio.Queue[dict[str, Any]]) -> None:
        with self._lock:
            self._clients = [client for client in self._clients if client.messages is not messages]

    def _send(self, client: _Client, message: dict[str, Any]) -> None:
        """Hand a message to a client's loop; a client too far behind misses records (a fresh state follows)."""

        def put() -> None:
            if client.messages.full():
                client.behind = True
                return
            if client.behind and message["type"] == "records":
                return
            client.behind = False
            client.messages.put_nowait(message)

        with contextlib.suppress(RuntimeError):  # its loop has closed
            client.loop.call_soon_threadsafe(put)


def _settle(answers: _Answers) -> None:
    """Complete each request's future with the run's answer or refusal (the console's handler is waiting)."""
    for answer, outcome in answers:
        if isinstance(outcome, BaseException):
            answer.set_exception(outcome)
        else:
            answer.set_result(outcome)
