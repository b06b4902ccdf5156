"""The tick runner, and `ScenarioRun`: load a scenario, build the robot, tick the tree, record what happened.

One tick, as in DESIGN.md: tick the tree once (leaves read state and send commands), then advance the robot's
clock by one period (the sim steps its physics; the real robot waits for the next period). Nothing else moves
time, so a test can drive a scenario one tick at a time and look at statuses, the blackboard, cues and human
events in between:

    with ScenarioRun(Path("scenarios/handover.yaml"), seed=3) as run:
        run.tick_until(lambda r: r.blackboard.get("object_position") is not None)
        summary = run.run()

A run is study-grade: the log is written from the first instant (a set-up that fails still leaves a header and
a summary saying why), every wall time counts from one start instant, each incident (`INCIDENT_KINDS`, e-stops,
stops) is recorded as it happens and listed in the summary, an engaged e-stop or a stop request (SIGTERM,
SIGHUP: `stop_on_signals`) ends the run at the next safe point, and a failed run names the node whose failure
made the root fail.
"""

from __future__ import annotations

import itertools
import re
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import ValidationError

from nicol.app.backends import BackendOptions, backend_named
from nicol.app.operator import NodeView, OperatorRequest, OperatorView, check_applies, parse_request, running_node
from nicol.app.study_log import StudyFields, StudyLog, refuse_existing_log, world_objects
from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext, ScenarioEvent
from nicol.behaviors.failures import failure_cause
from nicol.behaviors.leaf import CueTiming
from nicol.behaviors.operator_nodes import OperatorError, open_decision
from nicol.behaviors.registry import NodeRegistry, default_registry
from nicol.behaviors.scenario import Scenario, WorldConfig, build_tree, load_scenario
from nicol.behaviors.skill_leaves import LookAtParams, TargetError, gaze_target
from nicol.config.errors import ConfigError, NicolError
from nicol.face.presets import PRESET_NAMES
from nicol.hardware.interfaces import INCIDENT_KINDS, Robot, RobotEvent
from nicol.hardware.sim.config import CamerasConfig
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.toolbox import Skills, SkillsConfig

HUMAN_EVENT_PREFIX = "person_"
HUMAN_EVENT_KINDS = frozenset({"pulled"})
RUN_OUTPUT_FILES = "*.wav"  # what a run leaves in its output folder: one WAV per utterance
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))
SETUP_FAILED = "setup_failed"


def utc_now() -> datetime:
    return datetime.now(UTC)


def one_line(error: BaseException) -> str:
    """An error's message on one line (its first), or its type when it has none."""
    if isinstance(error, KeyboardInterrupt):
        return "stopped by Ctrl-C"
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


@dataclass(frozen=True)
class Incident:
    """Something that went wrong in the world or with the robot (`INCIDENT_KINDS`), or a stop of the run."""

    sim_time_s: float
    kind: str
    subject: str
    detail: str = ""


@dataclass(frozen=True)
class RunSummary:
    scenario: str
    status: str  # success, failure, timeout, stopped, estop, log_failed, error, setup_failed
    reason: str
    ticks: int
    sim_time_s: float
    wall_time_s: float  # since the run's start instant (the study log header's started_utc), as every record
    setup_wall_time_s: float = 0.0  # the part of wall_time_s before the first tick (connect, loading models)
    cues: dict[str, int] = field(default_factory=dict)
    human_events: int = 0
    failed_node: str | None = None  # the node whose failure made the root fail (label)
    incidents: tuple[Incident, ...] = ()

    @property
    def exit_code(self) -> int:
        if self.status == SETUP_FAILED:
            return 2
        return 0 if self.status == "success" else 1

    @property
    def real_time_factor(self) -> float:
        """Sim time over the wall time spent ticking (set-up left out)."""
        ticking_s = self.wall_time_s - self.setup_wall_time_s
        return self.sim_time_s / ticking_s if ticking_s > 0 else float("inf")

    def as_dict(self) -> dict[str, Any]:
        factor = self.real_time_factor
        return {**asdict(self), "real_time_factor": round(factor, 2) if factor != float("inf") else None}


def skills_with(base: SkillsConfig, overrides: dict[str, Any]) -> SkillsConfig:
    """The scenario's skill settings with a study condition's overrides, checked as the file's are."""
    if not overrides:
        return base
    try:
        return SkillsConfig.model_validate({**base.model_dump(), **overrides})
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        raise ConfigError(str(first["msg"]), field=f"skills.{where}") from None


# --- output folders ----------------------------------------------------------------------------------------------
def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "scenario"


def fresh_output_dir(root: Path, scenario: str, started_utc: datetime) -> Path:
    """A folder of the run's own under `root`: `<scenario>-<UTC time>`, `-2`, `-3`... created exclusively."""
    base = f"{_slug(scenario)}-{started_utc.astimezone(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    try:
        root.mkdir(parents=True, exist_ok=True)
        for number in itertools.count(1):
            folder = root / (base if number == 1 else f"{base}-{number}")
            try:
                folder.mkdir()
            except FileExistsError:
                continue
            return folder
    except OSError as error:
        raise ConfigError(
            f"cannot make the run's output folder: {error.strerror or error}", source=str(root), field="--out-dir"
        ) from None
    raise AssertionError("unreachable")  # pragma: no cover


def claim_output_dir(folder: Path, *, overwrite: bool) -> Path:
    """An explicit output folder: refused when it holds an earlier run's files, unless `overwrite` removes them."""
    try:
        if folder.exists() and not folder.is_dir():
            raise ConfigError("is a file, not a folder", source=str(folder), field="--out-dir")
        earlier = sorted(folder.glob(RUN_OUTPUT_FILES)) if folder.is_dir() else []
        if earlier and not overwrite:
            raise ConfigError(
                f"already holds an earlier run's files ({earlier[0].name}, ...); leave --out-dir out for a fresh "
                "folder, choose another, or pass --overwrite to replace them",
                source=str(folder),
                field="--out-dir",
            )
        for path in earlier:
            path.unlink()
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(
            f"cannot use the output folder: {error.strerror or error}", source=str(folder), field="--out-dir"
        ) from None
    return folder


# --- signals -----------------------------------------------------------------------------------------------------
@contextmanager
def stop_on_signals(run: ScenarioRun, signals: Sequence[int] = STOP_SIGNALS) -> Iterator[None]:
    """While inside, SIGTERM and SIGHUP stop `run` as Ctrl-C does; the old handlers come back afterwards.

    The handler only asks for the stop; the run acts on it at its next safe point (before or after a tree tick),
    so a signal never cuts a bus transfer, a log line or the disconnect in half.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request(number: int, frame: FrameType | None) -> None:
        run.request_stop(f"stopped by {signal.Signals(number).name}")

    previous = {number: signal.signal(number, request) for number in signals}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)  # None: set outside Python


class ScenarioRun:
    """One run of one scenario on one backend; a context manager that always leaves the robot safe."""

    def __init__(
        self,
        path: Path,
        *,
        backend: str = "sim",
        seed: int | None = None,
        blackboard: dict[str, Any] | None = None,
        world: WorldConfig | None = None,
        cameras: CamerasConfig | None = None,
        robot_config: Path | None = None,
        output_dir: Path | None = None,
        output_root: Path | None = None,
        log_path: Path | None = None,
        overwrite: bool = False,
        study: StudyFields | None = None,
        skills: dict[str, Any] | None = None,
        header_extra: dict[str, Any] | None = None,
        executor: Executor | None = None,
        registry: NodeRegistry | None = None,
        wall_clock: Callable[[], float] = time.perf_counter,
        utc_clock: Callable[[], datetime] = utc_now,
    ) -> None:
        """`output_dir`: the folder for speech WAVs (refused when it holds an earlier run's, unless `overwrite`);
        `output_root`: make a fresh folder of the run's own under it instead. `log_path`: the study log (an
        existing file is refused unless `overwrite`). `blackboard` and `skills` override the header's (a study's
        condition); `header_extra` adds fields to the log header. `wall_clock` (seconds) and `utc_clock` are
        injected."""
        if output_dir is not None and output_root is not None:
            raise ValueError("give output_dir or output_root, not both")
        self.backend = backend_named(backend)
        self.scenario: Scenario = load_scenario(
            path, registry=registry or default_registry(), backend=backend, capabilities=self.backend.capabilities
        )
        header = self.scenario.header
        self.seed = header.seed if seed is None else seed
        self.period_s = 1.0 / header.tick_rate_hz
        self._world = world or header.world
        self._robot_config = robot_config
        self._cameras = cameras
        self._output_dir_asked = output_dir
        self._output_root = output_root
        self.output_dir: Path | None = None  # where this run's WAVs go, once started
        self._initial_blackboard = {**header.blackboard, **(blackboard or {})}
        self._blackboard_overrides = dict(blackboard or {})
        self.skills_config = skills_with(header.skills, skills or {})
        self._header_extra = dict(header_extra or {})
        self._executor = executor
        self._wall_clock = wall_clock
        self._utc_clock = utc_clock
        self._log_path = log_path
        self._overwrite = overwrite
        self._study = study or StudyFields()
        self._robot: Robot | None = None
        self._log: StudyLog | None = None
        self.ticks = 0
        self.status = Status.INVALID
        self.reason = ""
        self.failed_node: str | None = None
        self._stopped = ""
        self._stop_request = ""
        self._stopping = False
        self._log_failure_seen = False
        self.log_failure: str | None = None  # why the study log could not be written, if it could not
        self.started_utc: datetime | None = None
        self._wall_origin_s = 0.0
        self._setup_wall_s = 0.0
        self._last_statuses: dict[int, Status] = {}
        self._end_sim_time_s = 0.0
        self._final: RunSummary | None = None
        self.incidents: list[Incident] = []
        self.events = EventRecord(self._sim_now_s)
        self.paused = False  # operator pause: the tree does not tick (on the sim the robot's clock stops too)
        self._operator_cues: list[CueTiming] = []  # what the operator started, polled once per tick
        self._node_table: list[tuple[str, Behaviour, int]] | None = None

    # --- lifecycle -----------------------------------------------------------------------------------------
    def start(self) -> ScenarioRun:
        """Refuse occupied outputs, open the log, connect the robot and set the tree up.

        Refusals (an existing log, an output folder holding an earlier run's files) come before anything is
        built or written. Once the log is open, a failing set-up still ends it with a `setup_failed` summary,
        the robot is disconnected and the error goes on to the caller.
        """
        self._wall_origin_s = self._wall_clock()
        self.started_utc = self._utc_clock().astimezone(UTC)
        if self._log_path is not None:
            refuse_existing_log(self._log_path, overwrite=self._overwrite)
        if self._output_root is not None:
            self.output_dir = fresh_output_dir(self._output_root, self.scenario.name, self.started_utc)
        elif self._output_dir_asked is not None:
            self.output_dir = claim_output_dir(self._output_dir_asked, overwrite=self._overwrite)
        if self._log_path is not None:
            self._log = StudyLog(self._log_path, self.wall_time_s, overwrite=self._overwrite)
            self._write_header(self._log, self.started_utc)
            log = self._log
            self.events.listen(lambda event: log.event(event, tick=self.ticks))
        built: Robot | None = None
        try:
            built = self.backend.build(self._backend_options())
            built.connect()
            self._robot, built = built, None
            self._write_world(self._robot)
            self._set_up(self._robot)
        except BaseException as error:
            self._end(SETUP_FAILED, one_line(error))
            try:
                if built is not None:  # connect failed part way: let the backend close what it opened
                    built.disconnect()
            except Exception:  # the connect error is the one to report
                pass
            finally:
                self.close()
            raise
        return self

    def _backend_options(self) -> BackendOptions:
        return BackendOptions(
            seed=self.seed,
            world=self._world,
            robot_config=self._robot_config,
            output_dir=self.output_dir,
            cameras=self._cameras,
        )

    def _write_header(self, log: StudyLog, started_utc: datetime) -> None:
        log.header(
            scenario=self.scenario.name,
            scenario_file=str(self.scenario.path),
            scenario_sha256=self.scenario.sha256,
            seed=self.seed,
            backend=self.backend.name,
            study=self._study,
            started_utc=started_utc,
            extra={
                "tick_rate_hz": self.scenario.header.tick_rate_hz,
                "output_dir": None if self.output_dir is None else str(self.output_dir),
                "blackboard_overrides": self._blackboard_overrides,
                "skills": self.skills_config.model_dump(),
                **self._header_extra,
            },
        )

    def _write_world(self, robot: Robot) -> None:
        """The `world` record right after the header: each declared object and where it truly stands at the start.

        A scenario that declares no objects has the simulator's default ones, on every backend.
        """
        if self._log is None:
            return
        self._log.world(world_objects(self._world.table_objects(), robot.object_states()), sim_time_s=self._sim_now_s())

    def _set_up(self, robot: Robot) -> None:
        robot.subscribe(self._robot_event)
        self.blackboard = Blackboard(self._initial_blackboard)
        rng = np.random.default_rng(self.seed)
        objects = self._world.table_objects()
        self.skills = Skills(robot, rng, self._executor, self.skills_config, objects=objects)
        self.context = ScenarioContext(robot, self.skills, self.blackboard, self.events, self.backend.capabilities)
        self.root = build_tree(self.scenario.root, self.backend.capabilities)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tree.setup(context=self.context)  # slow one-time work (loading models) happens here, before ticking
        self._setup_wall_s = self.wall_time_s()
        self.events.record("status", node=self.root.name, status="started")

    @property
    def robot(self) -> Robot:
        if self._robot is None:
            raise NicolError("the run has not started: call start() or use `with ScenarioRun(...)`")
        return self._robot

    def __enter__(self) -> ScenarioRun:
        return self.start()

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close(error)

    def close(self, error: BaseException | None = None) -> None:
        """Stop whatever still runs, disconnect (arms hold, speech stops), then write the summary through to the
        disk and close the log; safe to call twice. `error`: what ended the run early (status `error`, or
        `stopped` for Ctrl-C), so the summary says why."""
        if self._final is not None:
            return
        if error is not None and not self.done:
            if isinstance(error, KeyboardInterrupt):
                self._end("stopped", "stopped by Ctrl-C")
            else:
                self._end("error", one_line(error))
        robot, self._robot = self._robot, None
        try:
            if robot is not None:
                try:
                    self._end_sim_time_s = robot.clock.now_s()
                    self._interrupt_tree()
                    for cue in self._operator_cues:  # what the operator started ends with the run
                        cue.update(ending=True)
                    self._operator_cues = []
                finally:
                    robot.disconnect()
        finally:
            self._final = self.summary()
            log, self._log = self._log, None
            if log is not None:
                log.footer(self._final.as_dict())
                log.close()
                self.log_failure = log.failure

    # --- ticking -----------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.status in (Status.SUCCESS, Status.FAILURE) or bool(self._stopped)

    @property
    def sim_time_s(self) -> float:
        return self.robot.clock.now_s()

    def wall_time_s(self) -> float:
        """Wall seconds since the run's start instant: the one origin of every wall time it records."""
        return self._wall_clock() - self._wall_origin_s

    def request_stop(self, reason: str) -> None:
        """Ask for a stop at the next safe point (a signal handler calls this; the first reason wins)."""
        if not self._stop_request:
            self._stop_request = reason

    def tick(self) -> Status:
        """One tick of the tree, then one period of robot time; a stop request, an engaged e-stop or a log that
        cannot be written ends the run before the tree ticks again."""
        if self.done or self._stop_if_asked():
            return self.status
        if self.paused:
            self._hold_paused()
            return self.status
        self.tree.tick()
        self._poll_operator_cues()
        self._record_status_changes()
        self.ticks += 1  # records written during tree tick k (0-based) carry tick k; the clock's advance k + 1
        if self._stop_if_asked():
            return self.status
        self.robot.clock.advance(self.period_s)
        self.status = self.root.status
        if self.status is Status.FAILURE:
            blamed = failure_cause(self.root)
            self.failed_node = blamed.name
            self.reason = f"{blamed.name}: {blamed.feedback_message or 'failed'}"
        elif self.status is Status.RUNNING and self.sim_time_s > self.scenario.header.max_sim_time_s:
            self.stop(f"took longer than max_sim_time_s = {self.scenario.header.max_sim_time_s:g} s", kind="timeout")
        return self.status

    def tick_until(self, condition: Callable[[ScenarioRun], bool], max_ticks: int = 100_000) -> bool:
        """Tick until `condition(run)` holds or the run ends; True when the condition held."""
        for _ in range(max_ticks):
            if condition(self):
                return True
            if self.done:
                return False
            self.tick()
        return condition(self)

    def run(self, max_ticks: int | None = None, on_tick: Callable[[ScenarioRun], None] | None = None) -> RunSummary:
        """Tick to the end (success, failure, timeout); Ctrl-C stops the robot at once and ends the run."""
        try:
            while not self.done and (max_ticks is None or self.ticks < max_ticks):
                self.tick()
                if on_tick is not None:
                    on_tick(self)
            self._stop_if_asked()
        except KeyboardInterrupt:
            self.stop("stopped by Ctrl-C", kind="stopped")
        return self.summary()

    def stop(self, reason: str, *, kind: str = "stopped") -> None:
        """E-stop: every part holds where it is, the tree is interrupted, the run ends with `reason`."""
        self._end(kind, reason, estop_reported=kind == "estop")
        if self._robot is not None:
            self._stopping = True  # the e-stop this latches is this stop, already one incident
            try:
                self._robot.stop_all(reason)
            finally:
                self._stopping = False
                self._interrupt_tree()

    def _end(self, kind: str, reason: str, *, estop_reported: bool = False) -> None:
        """Mark the run ended (before acting on the robot, so a fault while stopping cannot hide why it ended)."""
        self._stopped = kind
        self.reason = reason
        self.status = Status.FAILURE
        if not (estop_reported and any(incident.kind == "estop" for incident in self.incidents)):
            self._record_incident(kind, "run", reason)
        root = getattr(self, "root", None)
        self.events.record("status", node=self.scenario.name if root is None else root.name, status=kind, reason=reason)

    def _stop_if_asked(self) -> bool:
        """Stop now when a stop was asked for, the e-stop is engaged or the log failed; True when stopped."""
        if self.done:
            return True
        if self._stop_request:
            self.stop(self._stop_request, kind="stopped")
        elif (estop := self._robot.estop_reason() if self._robot is not None else None) is not None:
            self.stop(f"e-stop: {estop}", kind="estop")
        elif self._log is not None and self._log.failure is not None and not self._log_failure_seen:
            self._log_failure_seen = True
            self.stop(f"the study log cannot be written: {self._log.failure}", kind="log_failed")
        return self.done

    def summary(self) -> RunSummary:
        """The run so far; once closed, the summary that was written to the study log."""
        if self._final is not None:
            return self._final
        status = self._stopped or {Status.SUCCESS: "success", Status.FAILURE: "failure"}.get(self.status, "running")
        cues = Counter(str(event.fields.get("cue", "cue")) for event in self.events.of_kind("cue"))
        human = len(self.events.of_kind("human"))
        return RunSummary(
            scenario=self.scenario.name,
            status=status,
            reason=self.reason,
            ticks=self.ticks,
            sim_time_s=round(self._sim_now_s(), 6),
            wall_time_s=round(self.wall_time_s(), 6),
            setup_wall_time_s=round(self._setup_wall_s, 6),
            cues=dict(sorted(cues.items())),
            human_events=human,
            failed_node=self.failed_node if status == "failure" else None,
            incidents=tuple(self.incidents),
        )

    # --- what the test API reads ---------------------------------------------------------------------------
    def cues(self, cue: str | None = None) -> list[ScenarioEvent]:
        return [event for event in self.events.of_kind("cue") if cue is None or event.fields.get("cue") == cue]

    def human_events(self) -> list[ScenarioEvent]:
        return self.events.of_kind("human")

    def node(self, label: str) -> py_trees.behaviour.Behaviour:
        """The first node with this label (the `name:` given in the file, or the node's default label)."""
        for node in self.root.iterate():
            if node.name == label:
                return node
        raise KeyError(f"no node labelled {label!r}")

    # --- operator actions (the console, scripts and tests) -----------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether the robot is still connected (false before start and once the run has closed)."""
        return self._robot is not None

    @property
    def simulated_clock(self) -> bool:
        """Whether the run's clock moves only when stepped (the simulator), so a pause stops the robot's time."""
        return self.backend.name == "sim"

    def operator(self, request: Mapping[str, Any]) -> dict[str, Any]:
        """Apply one operator action now (call it between ticks, in the run's thread); every one is recorded as an
        `operator` event with its arguments, the tick and what it changed (or why it was refused).

        `request` is `{"action": "pause" | "resume" | "stop" | "estop" | "succeed" | "fail" | "skip" | "say" |
        "expression" | "look_at" | "choose", "node" | "text" | "expression" | "target" | "option": ...}`;
        OperatorError (one line) for an action that does not apply now.
        """
        try:
            parsed = parse_request(request)
            view = self.operator_view()
            check_applies(parsed, view)
            changed = self._apply_operator(parsed, view)
        except OperatorError as error:
            action = request.get("action") if isinstance(request, Mapping) else None
            self.events.record("operator", action=str(action), tick=self.ticks, refused=str(error))
            raise
        self.events.record("operator", **parsed.as_fields(), tick=self.ticks, changed=changed)
        return {"ok": True, "action": parsed.action, "changed": changed}

    def pause(self) -> dict[str, Any]:
        return self.operator({"action": "pause"})

    def resume(self) -> dict[str, Any]:
        return self.operator({"action": "resume"})

    def choose(self, option: str) -> dict[str, Any]:
        """Answer the open `ask_operator` decision; the node takes it at its next tick."""
        return self.operator({"action": "choose", "option": option})

    def force(self, node: str, action: str = "succeed") -> dict[str, Any]:
        """`succeed`, `fail` or `skip` the running leaf `node` (an id such as n12, or a label)."""
        return self.operator({"action": action, "node": node})

    def node_table(self) -> list[tuple[str, Behaviour, int]]:
        """Every node of the tree in file order with its id (`n0` is the root) and depth."""
        if self._node_table is None:
            table: list[tuple[str, Behaviour, int]] = []

            def walk(node: Behaviour, depth: int) -> None:
                table.append((f"n{len(table)}", node, depth))
                for child in node.children:
                    walk(child, depth + 1)

            walk(self.root, 0)
            self._node_table = table
        return self._node_table

    def operator_view(self) -> OperatorView:
        nodes = [
            NodeView(node_id, node.name, node.status.name, not node.children) for node_id, node, _ in self.node_table()
        ]
        decision = open_decision(self.root)
        return OperatorView(
            done=self.done or self._robot is None,
            paused=self.paused,
            nodes=nodes,
            decision_options=None if decision is None else decision.options,
            expressions=PRESET_NAMES,
        )

    def _apply_operator(self, request: OperatorRequest, view: OperatorView) -> str:
        """Do what the operator asked (checked against `view`, the run now); the answer says what it changed."""
        action, argument = request.action, request.argument
        if action == "pause":
            self.paused = True
            if not self.simulated_clock:  # real time goes on: the arms and head hold where they are
                for arm in self.robot.arms.values():
                    arm.stop()
                self.robot.head.stop()
            return f"paused at {self.sim_time_s:.2f} s"
        if action == "resume":
            self.paused = False
            return f"resumed at {self.sim_time_s:.2f} s"
        if action == "stop":
            self.request_stop("stopped by the operator")
            return "the run stops at the next safe point"
        if action == "estop":
            self.robot.stop_all("operator e-stop")
            return "e-stop engaged: every part holds"
        if action in ("succeed", "fail", "skip"):
            return self._force_node(running_node(view, str(argument)).id, action)
        if action == "choose":
            decision = open_decision(self.root)
            if decision is None:
                raise OperatorError("no decision is waiting for an answer")
            decision.answer(str(argument))
            return f"{decision.name}: {argument}"
        return self._operator_cue(action, argument)

    def _force_node(self, node_id: str, action: str) -> str:
        """The leaf stops what it drives and returns the forced status at its next tick (skip: success, its
        effect not had: what it drives is stopped and nothing it would write is written)."""
        node = next(node for found_id, node, _ in self.node_table() if found_id == node_id)
        status = Status.FAILURE if action == "fail" else Status.SUCCESS
        how = {"succeed": "succeeded", "fail": "failed", "skip": "skipped"}[action]
        running = getattr(node, "action", None)
        if isinstance(running, SkillAction) and not running.done:
            running.cancel(f"{how} by the operator")
        message = f"{how} by the operator"

        def forced() -> Status:
            delattr(node, "update")  # its own update again for its next activation
            node.feedback_message = message
            return status

        setattr(node, "update", forced)  # noqa: B010 (the instance's update, once)
        return f"{node.name} ({node_id}) {how}"

    def _operator_cue(self, action: str, argument: Any) -> str:
        social = self.skills.social
        started: SkillAction[Any]
        if action == "say":
            started, cue = social.say(str(argument)), {"cue": "utterance", "text": str(argument)}
        elif action == "expression":
            started, cue = social.show_expression(str(argument), 4), {"cue": "expression", "expression": argument}
        else:
            try:
                target = LookAtParams.model_validate({"target": argument}).target
                started = social.look_at(gaze_target(self.skills, target))
            except (ValueError, TargetError) as error:
                lines = str(error).splitlines()
                raise OperatorError(f"look_at: {lines[-1].strip() if lines else 'bad target'}") from None
            shown = target if isinstance(target, str) else str([round(float(v), 3) for v in target])
            cue = {"cue": "gaze", "target": shown}
        if started.status is SkillStatus.FAILED:
            raise OperatorError(f"{action}: {' '.join(started.reason.split())}")
        self._operator_cues.append(CueTiming.record(self.events, "operator", cue, started, source="operator"))
        return f"{cue['cue']} started"

    def _poll_operator_cues(self) -> None:
        """Poll what the operator started and record its timing, as a leaf does for the tree's cues."""
        still: list[CueTiming] = []
        for cue in self._operator_cues:
            cue.action.poll()
            if not cue.update():
                still.append(cue)
        self._operator_cues = still

    def _hold_paused(self) -> None:
        """A paused tick: the tree waits; a real robot's clock still runs its control ticks (the parts hold)."""
        if not self.simulated_clock:
            self.robot.clock.advance(self.period_s)

    # --- internals ---------------------------------------------------------------------------------------
    def _sim_now_s(self) -> float:
        return self._robot.clock.now_s() if self._robot is not None else self._end_sim_time_s

    def _robot_event(self, event: RobotEvent) -> None:
        human = event.kind.startswith(HUMAN_EVENT_PREFIX) or event.kind in HUMAN_EVENT_KINDS
        self.events.record("human" if human else "world", event=event.kind, subject=event.subject, detail=event.detail)
        if event.kind in INCIDENT_KINDS and not (event.kind == "estop" and self._stopping):
            self._record_incident(event.kind, event.subject, event.detail)

    def _record_incident(self, kind: str, subject: str, detail: str) -> None:
        incident = Incident(round(self._sim_now_s(), 6), kind, subject, detail)
        self.incidents.append(incident)
        self.events.record("incident", incident=kind, subject=subject, detail=detail)

    def _interrupt_tree(self) -> None:
        tree = getattr(self, "tree", None)  # absent when the set-up failed before the tree was built
        if tree is not None and tree.root.status is Status.RUNNING:
            tree.interrupt()

    def _record_status_changes(self) -> None:
        for node in self.root.iterate():
            before = self._last_statuses.get(id(node), Status.INVALID)
            if node.status is not before:
                self._last_statuses[id(node)] = node.status
                self.events.record("status", node=node.name, status=node.status.value, message=node.feedback_message)
