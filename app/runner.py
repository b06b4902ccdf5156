"""The tick runner, and `ScenarioRun`: load a scenario, build the robot, tick the tree, record what happened.

One tick, as in DESIGN.md: tick the tree once (leaves read state and send commands), then advance the robot's
clock by one period (the sim steps its physics; the real robot waits for the next period). Nothing else moves
time, so a test can drive a scenario one tick at a time and look at statuses, the blackboard, cues and human
events in between:

    with ScenarioRun(Path("scenarios/handover.yaml"), seed=3) as run:
        run.tick_until(lambda r: r.blackboard.get("object_position") is not None)
        summary = run.run()
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from nicol.app.backends import BackendOptions, backend_named
from nicol.app.study_log import StudyFields, StudyLog
from nicol.behaviors.context import Blackboard, EventRecord, ScenarioContext, ScenarioEvent
from nicol.behaviors.registry import NodeRegistry, default_registry
from nicol.behaviors.scenario import Scenario, WorldConfig, build_tree, load_scenario
from nicol.hardware.errors import NicolError
from nicol.hardware.interfaces import Robot, RobotEvent
from nicol.hardware.sim.config import CamerasConfig
from nicol.skills.toolbox import Skills

HUMAN_EVENT_PREFIX = "person_"
HUMAN_EVENT_KINDS = frozenset({"pulled"})


@dataclass(frozen=True)
class RunSummary:
    scenario: str
    status: str  # success, failure, timeout, stopped
    reason: str
    ticks: int
    sim_time_s: float
    wall_time_s: float
    cues: dict[str, int] = field(default_factory=dict)
    human_events: int = 0

    @property
    def exit_code(self) -> int:
        return 0 if self.status == "success" else 1

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "real_time_factor": round(self.real_time_factor, 2)}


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
        log_path: Path | None = None,
        study: StudyFields | None = None,
        executor: Executor | None = None,
        registry: NodeRegistry | None = None,
        wall_clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.backend = backend_named(backend)
        self.scenario: Scenario = load_scenario(
            path, registry=registry or default_registry(), backend=backend, capabilities=self.backend.capabilities
        )
        header = self.scenario.header
        self.seed = header.seed if seed is None else seed
        self.period_s = 1.0 / header.tick_rate_hz
        self._options = BackendOptions(
            seed=self.seed,
            world=world or header.world,
            robot_config=robot_config,
            output_dir=output_dir,
            cameras=cameras,
        )
        self._initial_blackboard = {**header.blackboard, **(blackboard or {})}
        self._executor = executor
        self._wall_clock = wall_clock
        self._log_path = log_path
        self._study = study or StudyFields()
        self._robot: Robot | None = None
        self._log: StudyLog | None = None
        self.ticks = 0
        self.status = Status.INVALID
        self.reason = ""
        self._stopped = ""
        self._wall_start_s = 0.0
        self._last_statuses: dict[int, Status] = {}
        self._end_sim_time_s = 0.0

    # --- lifecycle -----------------------------------------------------------------------------------------
    def start(self) -> ScenarioRun:
        """Open the study log, connect the robot and set the tree up; on any failure the robot is disconnected."""
        log = StudyLog(self._log_path, self._wall_clock) if self._log_path is not None else None
        robot = self.backend.build(self._options)
        try:
            robot.connect()
        except BaseException:
            if log is not None:
                log.close()
            raise
        self._robot = robot
        self._log = log
        try:
            self._set_up(robot)
        except BaseException:
            self._disconnect()
            raise
        return self

    def _set_up(self, robot: Robot) -> None:
        self.events = EventRecord(robot.clock.now_s)
        if self._log is not None:
            self._log.header(
                scenario=self.scenario.name,
                scenario_file=str(self.scenario.path),
                scenario_sha256=self.scenario.sha256,
                seed=self.seed,
                backend=self.backend.name,
                study=self._study,
                extra={"tick_rate_hz": self.scenario.header.tick_rate_hz},
            )
            self.events.listen(self._log.event)
        robot.subscribe(self._robot_event)
        self.blackboard = Blackboard(self._initial_blackboard)
        rng = np.random.default_rng(self.seed)
        self.skills = Skills(robot, rng, self._executor, self.scenario.header.skills)
        self.context = ScenarioContext(robot, self.skills, self.blackboard, self.events, self.backend.capabilities)
        self.root = build_tree(self.scenario.root, self.backend.capabilities)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.tree.setup(context=self.context)  # slow one-time work (loading models) happens here, before timing
        self._wall_start_s = self._wall_clock()
        self.events.record("status", node=self.root.name, status="started")

    def _disconnect(self, *, with_summary: bool = False) -> None:
        """Leave the robot safe and the log closed (with the run's summary when it ran), whatever was built."""
        robot, self._robot = self._robot, None
        try:
            if robot is not None:
                robot.disconnect()
        finally:
            if self._log is not None:
                if with_summary:
                    self._log.footer(self.summary().as_dict())
                self._log.close()
                self._log = None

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
        self.close()

    def close(self) -> None:
        """Stop whatever still runs and disconnect (arms hold, speech stops); safe to call twice."""
        robot = self._robot
        if robot is None:
            return
        self._end_sim_time_s = robot.clock.now_s()
        try:
            if self.tree.root.status is Status.RUNNING:
                self.tree.interrupt()
        finally:
            self._disconnect(with_summary=True)

    # --- ticking -----------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.status in (Status.SUCCESS, Status.FAILURE) or bool(self._stopped)

    @property
    def sim_time_s(self) -> float:
        return self.robot.clock.now_s()

    def tick(self) -> Status:
        """One tick of the tree, then one period of robot time."""
        if self.done:
            return self.status
        self.tree.tick()
        self.ticks += 1
        self._record_status_changes()
        self.robot.clock.advance(self.period_s)
        self.status = self.root.status
        if self.status is Status.FAILURE:
            self.reason = self._failure_reason()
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
        except KeyboardInterrupt:
            self.stop("stopped by Ctrl-C", kind="stopped")
        return self.summary()

    def stop(self, reason: str, *, kind: str = "stopped") -> None:
        """E-stop: every part holds where it is, the tree is interrupted, the run ends with `reason`."""
        if self._robot is not None:
            self._robot.stop_all()
            if self.tree.root.status is Status.RUNNING:
                self.tree.interrupt()
        self._stopped = kind
        self.reason = reason
        self.status = Status.FAILURE
        self.events.record("status", node=self.root.name, status=kind, reason=reason)

    def summary(self) -> RunSummary:
        status = self._stopped or {Status.SUCCESS: "success", Status.FAILURE: "failure"}.get(self.status, "running")
        cues = Counter(str(event.fields.get("cue", "cue")) for event in self.events.of_kind("cue"))
        human = len(self.events.of_kind("human"))
        sim_time_s = self._end_sim_time_s if self._robot is None else self.sim_time_s
        return RunSummary(
            scenario=self.scenario.name,
            status=status,
            reason=self.reason,
            ticks=self.ticks,
            sim_time_s=round(sim_time_s, 6),
            wall_time_s=round(self._wall_clock() - self._wall_start_s, 6),
            cues=dict(sorted(cues.items())),
            human_events=human,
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

    # --- internals ---------------------------------------------------------------------------------------
    def _robot_event(self, event: RobotEvent) -> None:
        human = event.kind.startswith(HUMAN_EVENT_PREFIX) or event.kind in HUMAN_EVENT_KINDS
        self.events.record("human" if human else "world", event=event.kind, subject=event.subject, detail=event.detail)

    def _record_status_changes(self) -> None:
        for node in self.root.iterate():
            before = self._last_statuses.get(id(node), Status.INVALID)
            if node.status is not before:
                self._last_statuses[id(node)] = node.status
                self.events.record("status", node=node.name, status=node.status.value, message=node.feedback_message)

    def _failure_reason(self) -> str:
        """The deepest failed node's message: why the tree failed, in the words of the node that failed."""
        reason = ""
        for node in self.root.iterate():
            if node.status is Status.FAILURE and not node.children and node.feedback_message:
                reason = f"{node.name}: {node.feedback_message}"
        return reason or f"{self.root.name} failed"
