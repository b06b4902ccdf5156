"""The tick runner, and `ScenarioRun`: load a scenario, build the robot, tick the tree, record what happened.

One tick, as docs/architecture.md describes it: tick the tree once (leaves read state and send commands), then
advance the robot's clock by one period (the sim steps its physics; the real robot waits for the next period).
Nothing else moves time, so a test can drive a scenario one tick at a time and look at statuses, the blackboard,
cues and human events in between:

    with ScenarioRun(Path("scenarios/handover.yaml"), seed=3) as run:
        run.tick_until(lambda r: r.blackboard.get("object_position") is not None)
        summary = run.run()

A run is study-grade: the log is written from the first instant (a set-up that fails still leaves a header and
a summary saying why), every wall time counts from one start instant, each incident (`INCIDENT_KINDS`, e-stops,
stops) is recorded as it happens and listed in the summary, an engaged e-stop or a stop request (SIGTERM,
SIGHUP: `run_signals.stop_on_signals`) ends the run at the next safe point, and a failed run names the node whose
failure made the root fail. The parts that exist only once the set-up succeeded are one `LiveRun` (`run.live`);
the operator's actions are `operator.apply_operator`'s, the output folders `run_output`'s.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from nicol.app.backends import backend_named
from nicol.app.operator import OperatorCues, OperatorView, TreeRow, apply_operator, node_table, operator_view
from nicol.app.pause_points import pause_at
from nicol.app.run_output import remove_if_empty
from nicol.app.run_setup import LiveRun, RunOptions, skills_with
from nicol.app.run_status import TREE_OUTCOMES, RunStatus
from nicol.app.run_summary import Incident, RunSummary
from nicol.app.study_log import StudyFields, StudyLog, StudyTrial, refuse_existing_log, world_objects
from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext, ScenarioEvent
from nicol.behaviors.failures import failure_cause, failure_reason
from nicol.behaviors.registry import NodeRegistry, default_registry
from nicol.behaviors.scenario import Scenario, WorldConfig, build_tree, load_scenario
from nicol.behaviors.skill_leaves import words_said
from nicol.config.errors import NicolError, one_line
from nicol.hardware.interfaces import INCIDENT_KINDS, Robot, RobotEvent
from nicol.hardware.interrupts import interrupts_deferred
from nicol.hardware.sim.config import CamerasConfig
from nicol.skills.toolbox import Skills

HUMAN_EVENT_PREFIX = "person_"
HUMAN_EVENT_KINDS = frozenset({"pulled"})


def utc_now() -> datetime:
    return datetime.now(UTC)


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
        trial: StudyTrial | None = None,
        log_fields: Mapping[str, Any] | None = None,
        skills: dict[str, Any] | None = None,
        executor: Executor | None = None,
        registry: NodeRegistry | None = None,
        wall_clock: Callable[[], float] = time.perf_counter,
        utc_clock: Callable[[], datetime] = utc_now,
    ) -> None:
        """`output_dir`: the folder for speech WAVs (refused when it holds an earlier run's, unless `overwrite`);
        `output_root`: make a fresh folder of the run's own under it instead. `log_path`: the study log (an
        existing file is refused unless `overwrite`). `blackboard` and `skills` override the header's (a study's
        condition); `trial` and `log_fields` (a study's) go into the log header. `wall_clock` (seconds) and
        `utc_clock` are injected."""
        if output_dir is not None and output_root is not None:
            raise ValueError("give output_dir or output_root, not both")
        self.backend = backend_named(backend)
        self.scenario: Scenario = load_scenario(
            path, registry=registry or default_registry(), backend=backend, capabilities=self.backend.capabilities
        )
        header = self.scenario.header
        self.seed = header.seed if seed is None else seed
        self.period_s = 1.0 / header.tick_rate_hz
        self._initial_blackboard = {**header.blackboard, **(blackboard or {})}
        self.skills_config = skills_with(header.skills, skills or {})
        self._asked = RunOptions(
            world=world or header.world,
            cameras=cameras,
            robot_config=robot_config,
            output_dir=output_dir,
            output_root=output_root,
            log_path=log_path,
            overwrite=overwrite,
            study=study or StudyFields(),
            trial=trial,
            log_fields=dict(log_fields or {}),
            blackboard_overrides=dict(blackboard or {}),
            executor=executor,
        )
        self.output_dir: Path | None = None  # where this run's WAVs go, once started
        self._wall_clock = wall_clock
        self._utc_clock = utc_clock
        self._robot: Robot | None = None  # connected, from connect to close
        self._log: StudyLog | None = None
        self.live: LiveRun | None = None  # once the set-up succeeded
        self.ticks = 0
        self.status = Status.INVALID
        self.reason = ""
        self.failed_node: str | None = None
        self._stopped: RunStatus | None = None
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
        self.operator_cues = OperatorCues(self.events)  # what the operator started, polled once per tick

    # --- lifecycle -----------------------------------------------------------------------------------------
    def start(self) -> ScenarioRun:
        """Refuse occupied outputs, open the log, connect the robot and set the tree up.

        Refusals (an existing log, an output folder holding an earlier run's files) come before anything is
        built or written. Once the log is open, a failing set-up still ends it with a `setup_failed` summary
        (`stopped` for Ctrl-C), the robot is disconnected and the error goes on to the caller.
        """
        self._wall_origin_s = self._wall_clock()
        self.started_utc = self._utc_clock().astimezone(UTC)
        asked = self._asked
        if asked.log_path is not None:
            refuse_existing_log(asked.log_path, overwrite=asked.overwrite)
        outputs_open = False
        built: Robot | None = None
        tree: py_trees.trees.BehaviourTree | None = None
        try:
            with interrupts_deferred():  # Ctrl-C waits: the output folder and the log with its header, or neither
                self._open_outputs(self.started_utc)
                outputs_open = True
            pause_at("log_created")
            built = self.backend.build(asked.backend_options(self.seed, self.output_dir))
            pause_at("connecting")
            built.connect()
            self._robot, built = built, None
            robot = self._robot
            if self._log is not None:  # each declared object and where it truly stands at the start
                objects = world_objects(asked.world.table_objects(), robot.object_states())
                self._log.world(objects, sim_time_s=self._sim_now_s())
            robot.subscribe(self._robot_event)
            blackboard = Blackboard(self._initial_blackboard)
            rng = np.random.default_rng(self.seed)
            skills = Skills(robot, rng, asked.executor, self.skills_config, objects=asked.world.table_objects())
            context = ScenarioContext(robot, skills, blackboard, self.events, self.backend.capabilities)
            tree = py_trees.trees.BehaviourTree(build_tree(self.scenario.root, self.backend.capabilities))
            tree.setup(context=context)  # slow one-time work (loading models) happens here, before ticking
            self.live = LiveRun(robot, blackboard, skills, context, tree, node_table(tree.root))
        except BaseException as error:
            if not outputs_open:  # refused (an occupied folder, a log that cannot be made): nothing else was made
                self._discard_empty_output_dir()
                raise
            status = RunStatus.STOPPED if isinstance(error, KeyboardInterrupt) else RunStatus.SETUP_FAILED
            self._end(status, one_line(error), node=None if tree is None else tree.root.name)
            try:
                if built is not None:  # connect failed part way: let the backend close what it opened
                    built.disconnect()
            except Exception:  # the connect error is the one to report
                pass
            finally:
                self.close()
            raise
        self._setup_wall_s = self.wall_time_s()
        self.events.record("status", node=self.live.root.name, status="started")
        return self

    def _open_outputs(self, started_utc: datetime) -> None:
        """Make or claim the output folder, then create the log with its header (a log refused: no folder left)."""
        asked = self._asked
        self.output_dir = asked.claim_output_dir(self.scenario.name, started_utc)
        if asked.log_path is None:
            return
        header = asked.log_header(
            self.scenario, self.seed, self.backend.name, started_utc, self.output_dir, self.skills_config
        )
        try:
            self._log = log = StudyLog(asked.log_path, self.wall_time_s, header, overwrite=asked.overwrite)
        except BaseException:
            self._discard_empty_output_dir()
            raise
        self.events.listen(lambda event: log.event(event, tick=self.ticks))

    def _discard_empty_output_dir(self) -> None:
        """Remove the fresh output folder made for this run while nothing is in it (never one the user named)."""
        if self._asked.output_root is not None and self.output_dir is not None:
            remove_if_empty(self.output_dir)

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
        pause_at("closing")
        if error is not None and not self.done:
            if isinstance(error, KeyboardInterrupt):
                self._end(RunStatus.STOPPED, one_line(error))
            else:
                self._end(RunStatus.ERROR, one_line(error))
        robot, self._robot = self._robot, None
        try:
            if robot is not None:
                try:
                    self._end_sim_time_s = robot.clock.now_s()
                    self._interrupt_tree()
                    self.operator_cues.end()
                finally:
                    robot.disconnect()
        finally:
            self._final = self.summary()
            log, self._log = self._log, None
            if log is not None:
                log.footer(self._final.as_dict())
                log.close()
                self.log_failure = log.failure
            if self._final.status not in TREE_OUTCOMES:  # ended early: a fresh folder it never wrote in goes
                self._discard_empty_output_dir()

    # --- the live parts (NicolError before the set-up succeeded) ------------------------------------------------
    @property
    def parts(self) -> LiveRun:
        if self.live is None:
            raise NicolError("the run has not started: call start() or use `with ScenarioRun(...)`")
        return self.live

    @property
    def robot(self) -> Robot:
        """The connected robot (from the connect, before the set-up is done, until the run closes)."""
        if self._robot is None:
            raise NicolError("the run has not started: call start() or use `with ScenarioRun(...)`")
        return self._robot

    @property
    def blackboard(self) -> Blackboard:
        return self.parts.blackboard

    @property
    def skills(self) -> Skills:
        return self.parts.skills

    @property
    def tree(self) -> py_trees.trees.BehaviourTree:
        return self.parts.tree

    @property
    def root(self) -> Behaviour:
        return self.parts.root

    # --- ticking -----------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.status in (Status.SUCCESS, Status.FAILURE) or self._stopped is not None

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
        if self.paused:  # the tree waits; a real robot's clock still runs its control ticks (the parts hold)
            if not self.simulated_clock:
                self.robot.clock.advance(self.period_s)
            return self.status
        live = self.parts
        live.tree.tick()
        self.operator_cues.poll()
        self._record_status_changes(live.root)
        self.ticks += 1  # records written during tree tick k (0-based) carry tick k; the clock's advance k + 1
        if self._stop_if_asked():
            return self.status
        self.robot.clock.advance(self.period_s)
        self.status = live.root.status
        if self.status is Status.FAILURE:
            blamed = failure_cause(live.root)
            self.failed_node = blamed.name
            self.reason = f"{blamed.name}: {blamed.feedback_message or 'failed'}"
        elif self.status is Status.RUNNING and self.sim_time_s > self.scenario.header.max_sim_time_s:
            limit_s = self.scenario.header.max_sim_time_s
            self.stop(f"took longer than max_sim_time_s = {limit_s:g} s", kind=RunStatus.TIMEOUT)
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
            self.stop("stopped by Ctrl-C", kind=RunStatus.STOPPED)
        return self.summary()

    def stop(self, reason: str, *, kind: RunStatus | str = RunStatus.STOPPED) -> None:
        """E-stop: every part holds where it is, the tree is interrupted, the run ends with `reason`."""
        status = RunStatus(kind)
        self._end(status, reason, estop_reported=status is RunStatus.ESTOP)
        if self._robot is not None:
            self._stopping = True  # the e-stop this latches is this stop, already one incident
            try:
                self._robot.stop_all(reason)
            finally:
                self._stopping = False
                self._interrupt_tree()

    def _end(self, kind: RunStatus, reason: str, *, estop_reported: bool = False, node: str | None = None) -> None:
        """Mark the run ended (before acting on the robot, so a fault while stopping cannot hide why it ended);
        `node`: the root's name when the tree was built but not set up."""
        self._stopped = kind
        self.reason = reason
        self.status = Status.FAILURE
        if not (estop_reported and any(incident.kind == RunStatus.ESTOP for incident in self.incidents)):
            self._record_incident(kind, "run", reason)
        if node is None:
            node = self.scenario.name if self.live is None else self.live.root.name
        self.events.record("status", node=node, status=kind, reason=reason)

    def _stop_if_asked(self) -> bool:
        """Stop now when a stop was asked for, the e-stop is engaged or the log failed; True when stopped."""
        if self.done:
            return True
        if self._stop_request:
            self.stop(self._stop_request, kind=RunStatus.STOPPED)
        elif (estop := self._robot.estop_reason() if self._robot is not None else None) is not None:
            self.stop(f"e-stop: {estop}", kind=RunStatus.ESTOP)
        elif self._log is not None and self._log.failure is not None and not self._log_failure_seen:
            self._log_failure_seen = True
            self.stop(f"the study log cannot be written: {self._log.failure}", kind=RunStatus.LOG_FAILED)
        return self.done

    def summary(self) -> RunSummary:
        """The run so far; once closed, the summary that was written to the study log."""
        if self._final is not None:
            return self._final
        outcome = {Status.SUCCESS: RunStatus.SUCCESS, Status.FAILURE: RunStatus.FAILURE}
        status = self._stopped or outcome.get(self.status, RunStatus.RUNNING)
        cues = Counter(str(event.fields.get("cue", "cue")) for event in self.events.of_kind("cue"))
        return RunSummary(
            scenario=self.scenario.name,
            status=status,
            reason=self.reason,
            ticks=self.ticks,
            sim_time_s=round(self._sim_now_s(), 6),
            wall_time_s=round(self.wall_time_s(), 6),
            setup_wall_time_s=round(self._setup_wall_s, 6),
            cues=dict(sorted(cues.items())),
            human_events=len(self.events.of_kind("human")),
            failed_node=self.failed_node if status is RunStatus.FAILURE else None,
            incidents=tuple(self.incidents),
        )

    # --- what the test API reads ---------------------------------------------------------------------------
    def cues(self, cue: str | None = None) -> list[ScenarioEvent]:
        return [event for event in self.events.of_kind("cue") if cue is None or event.fields.get("cue") == cue]

    def human_events(self) -> list[ScenarioEvent]:
        return self.events.of_kind("human")

    def node(self, label: str) -> Behaviour:
        """The first node with this label (the `name:` given in the file, or the node's default label)."""
        for node in self.root.iterate():
            if node.name == label:
                return node
        raise KeyError(f"no node labelled {label!r}")

    def node_table(self) -> tuple[TreeRow, ...]:
        """Every node of the tree in file order with its id (`n0` is the root) and depth."""
        return self.parts.nodes

    # --- operator actions (the console, scripts and tests): `operator.OPERATOR_ACTIONS` ----------------------
    @property
    def connected(self) -> bool:
        """Whether the robot is still connected (false before start and once the run has closed)."""
        return self._robot is not None

    @property
    def simulated_clock(self) -> bool:
        """Whether the run's clock moves only when stepped (the simulator), so a pause stops the robot's time."""
        return self.backend.name == "sim"

    def operator(self, request: Mapping[str, Any]) -> dict[str, Any]:
        """Apply one operator action now, between ticks (`operator.apply_operator`); OperatorError when it does
        not apply."""
        return apply_operator(self, request)

    def operator_view(self) -> OperatorView:
        return operator_view(self)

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

    def has_run(self, node: Behaviour) -> bool:
        """Whether the node of this run's tree has run (its status has changed since the run began)."""
        return id(node) in self._last_statuses

    # --- internals ---------------------------------------------------------------------------------------
    def _sim_now_s(self) -> float:
        return self._robot.clock.now_s() if self._robot is not None else self._end_sim_time_s

    def _robot_event(self, event: RobotEvent) -> None:
        human = event.kind.startswith(HUMAN_EVENT_PREFIX) or event.kind in HUMAN_EVENT_KINDS
        self.events.record("human" if human else "world", event=event.kind, subject=event.subject, detail=event.detail)
        if event.kind in INCIDENT_KINDS and not (event.kind == "estop" and self._stopping):
            self._record_incident(event.kind, event.subject, event.detail)

    def _record_incident(self, kind: str, subject: str, detail: str) -> None:
        self.incidents.append(Incident(round(self._sim_now_s(), 6), str(kind), subject, detail))
        self.events.record("incident", incident=kind, subject=subject, detail=detail)

    def _interrupt_tree(self) -> None:
        if self.live is not None and self.live.root.status is Status.RUNNING:
            self.live.tree.interrupt()

    def _record_status_changes(self, root: Behaviour) -> None:
        for node in root.iterate():
            before = self._last_statuses.get(id(node), Status.INVALID)
            if node.status is not before:
                self._last_statuses[id(node)] = node.status
                self.events.record("status", node=node.name, **status_fields(node))


def status_fields(node: Behaviour) -> dict[str, Any]:
    """A status record's fields besides the node: its status and feedback, why it failed in the failing leaf's words
    (`reason`, where that says more than its own feedback: a sequence's is py_trees' bookkeeping) and, for a `say`
    node that ran, the words it said (`said`: its label keeps the text as written, `${key}` and all)."""
    fields: dict[str, Any] = {"status": node.status.value, "message": node.feedback_message}
    if node.status is Status.FAILURE:
        reason = failure_reason(node)
        if reason and reason != node.feedback_message:
            fields["reason"] = reason
    said = words_said(node)
    if said is not None:
        fields["said"] = said
    return fields
