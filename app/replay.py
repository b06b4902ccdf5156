"""`nicol-app replay LOG`: run a logged trial again on the simulator with the same seed and the logged inputs, and
say whether the tree decided the same, tick for tick, or where it first did not.

What a run decides on comes from outside the tree: the person, what perception answered, what an operator did.
A replay feeds each back at its logged tick through one *input feeder* per log record kind (`FEEDERS`):

- `perception` (locate's answer: object, found, position_m, confidence, pipeline, candidates, reason): the leaf's
  locate still looks (the head moves as it did), but the action answers what the log says, at the logged tick.
- `human` (person_step, pulled, ...): on a simulator log with the same seed the scripted person does it all again,
  so the events are compared, not fed; a log from another backend has its person's steps replayed by the
  simulated person at their ticks (its own script is switched off), a `pulled` as a grab and a pull.
- `operator` (what the operator at the console did: forced a node, chose an option, said a text, ...): done again
  through `operator.apply_operator` before the tick it was logged at. Pauses are left out (a paused simulator does not
  tick, so they change no decision), and so are refused actions (they changed nothing).

Each feeder is an `InputFeeder`: `attach` once the run has started, then `before_tick` before each tree tick.

What is compared, in order: every `status` change (node, status), `cue`, `cue_started`, `cue_ended`, `human`
(unless fed) and `perception` record without its times; on a simulator log also the tick each came at
(another backend's motions take their own time on the simulator, so only the order of decisions is compared there).
A replay never touches a motor: it runs on the simulator (or on the bus emulators for an emulated log), whatever
the log's backend was.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from nicol.app.operator import OPERATOR_ARGUMENTS, apply_operator
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import LogError, read_records
from nicol.behaviors.context import ScenarioEvent
from nicol.behaviors.operator_nodes import OperatorError
from nicol.behaviors.scenario import load_scenario
from nicol.skills.action import SkillAction

if TYPE_CHECKING:
    from nicol.skills.vision.locate import Location

COMPARED_KINDS = ("status", "cue", "cue_started", "cue_ended", "human", "perception", "operator")
UNCOMPARED_FIELDS = frozenset(
    {"type", "tick", "sim_time_s", "wall_time_s", "message", "reason", "candidates", "cue_id", "said"}
)
NOT_REPLAYED_ACTIONS = frozenset({"pause", "resume"})  # a paused simulator does not tick: no decision changes
PERSON_ACTIONS = ("reach_handover", "grab", "pull", "withdraw", "release")
PULL_DISTANCE_M = 0.25  # a logged pull does not say how far; the scripts' usual distance


@dataclass(frozen=True)
class Step:
    """One compared decision: the tick it came at (None where ticks are not compared), the node, what it was."""

    tick: int | None
    node: str
    what: str


def steps_of(records: Iterable[dict[str, Any]], *, with_ticks: bool, fed: Iterable[str] = ()) -> list[Step]:
    """The compared decisions of a log's records; `fed`: kinds fed to the replay rather than reproduced by it."""
    kinds = set(COMPARED_KINDS) - set(fed)
    steps: list[Step] = []
    for record in records:
        kind = record.get("type")
        if kind not in kinds or (kind == "operator" and not replayed_operator_action(record)):
            continue
        rest = {key: value for key, value in record.items() if key not in UNCOMPARED_FIELDS and key != "node"}
        node = str(record.get("node", record.get("subject", "")))
        tick = record.get("tick") if with_ticks else None
        steps.append(Step(tick if isinstance(tick, int) else None, node, f"{kind} {json.dumps(rest, sort_keys=True)}"))
    return steps


@dataclass(frozen=True)
class Divergence:
    tick: int | None
    node: str
    logged: str
    now: str

    def __str__(self) -> str:
        where = f"at tick {self.tick}" if self.tick is not None else "in the order of decisions"
        return f"diverged {where}, node {self.node!r}: logged {self.logged}; now {self.now}"


def first_divergence(logged: list[Step], now: list[Step]) -> Divergence | None:
    for index in range(max(len(logged), len(now))):
        before = logged[index] if index < len(logged) else None
        after = now[index] if index < len(now) else None
        if before == after:
            continue
        ticks = [_tick(step) for step in (before, after) if step is not None]
        first = before if before is not None else after
        assert first is not None
        return Divergence(
            min(ticks) if min(ticks) != _NO_TICK else None,
            first.node,
            _describe(before, "nothing (the run had ended)"),
            _describe(after, "nothing (the run ended)"),
        )
    return None


_NO_TICK = 1 << 62


def _tick(step: Step) -> int:
    return step.tick if step.tick is not None else _NO_TICK


def _describe(step: Step | None, absent: str) -> str:
    if step is None:
        return absent
    at = f" at tick {step.tick}" if step.tick is not None else ""
    return f"{step.node}: {step.what}{at}"


# --- input feeders -------------------------------------------------------------------------------------------------
class InputFeeder(Protocol):
    """Feeds one kind of logged input back into a replay; `fed` counts the inputs it fed back so far."""

    fed: int

    def attach(self, run: ScenarioRun) -> None:
        """Once the run has started (robot, skills and tree built), before its first tick."""

    def before_tick(self, run: ScenarioRun, tick: int) -> None:
        """Before tree tick `tick` (0-based): what the log says came in by then."""


class FedLocateAction(SkillAction["Location"]):
    """Locate as it ran, answering the logged answer: done once the looking is and the logged tick has come."""

    def __init__(self, looking: SkillAction[Location], record: dict[str, Any], tick_now: Callable[[], int]) -> None:
        super().__init__(f"replayed {looking.description}")
        self._looking = looking
        self._record = record
        self._tick_now = tick_now
        self._step()

    def _step(self) -> None:
        self._looking.poll()
        self._set_progress(self._looking.progress)
        tick = self._record.get("tick")
        if not self._looking.done or (isinstance(tick, int) and self._tick_now() < tick):
            return
        from nicol.skills.vision.locate import Location  # torch: only once a locate ran

        record = self._record
        if record.get("found") and isinstance(record.get("position_m"), list):
            x_m, y_m = (float(value) for value in record["position_m"][:2])
            candidates = tuple(
                (float(x), float(y), float(c))
                for x, y, c in record.get("candidates") or []
                if isinstance(x, float | int)
            )
            self._succeed(
                Location(
                    str(record.get("object")),
                    x_m,
                    y_m,
                    float(record.get("confidence", 0.0)),
                    record.get("pipeline", "describe"),
                    candidates=candidates,
                )
            )
        else:
            self._fail(str(record.get("reason") or "not found (as logged)"))

    def _on_cancel(self) -> None:
        self._looking.cancel(self._reason)


@dataclass
class PerceptionFeeder:
    """Locate's logged answers, in order per object."""

    records: list[dict[str, Any]]
    _run: ScenarioRun | None = None
    fed: int = 0
    unlogged: int = 0  # locates the log has no answer for (a changed tree asked more): vision answered

    def attach(self, run: ScenarioRun) -> None:
        self._run = run
        run.skills.locate_answers = self

    def before_tick(self, run: ScenarioRun, tick: int) -> None:
        pass

    def _tick_now(self) -> int:
        return self._run.ticks if self._run is not None else 0

    def answer(self, object_name: str, looking: SkillAction[Location]) -> SkillAction[Location]:
        for index, record in enumerate(self.records):
            if record.get("object") == object_name:
                del self.records[index]
                self.fed += 1
                return FedLocateAction(looking, record, self._tick_now)
        self.unlogged += 1
        return looking


@dataclass
class PersonFeeder:
    """The person's logged steps, done by the simulated person at their ticks (logs from another backend)."""

    records: list[dict[str, Any]]
    active: bool = False
    fed: int = 0
    _person: Any = None
    _logs_steps: bool = False  # the log has the person's steps: a `pulled` is then one of them, not fed again

    def attach(self, run: ScenarioRun) -> None:
        self._person = getattr(run.robot, "person", None) if self.active else None
        self._logs_steps = any(record.get("event") == "person_step" for record in self.records)

    def before_tick(self, run: ScenarioRun, tick: int) -> None:
        person = self._person
        if person is None:
            return
        while self.records and int(self.records[0].get("tick", 0)) <= tick:
            record = self.records.pop(0)
            event, subject = record.get("event"), record.get("subject")
            if event == "person_step" and subject in PERSON_ACTIONS:
                if subject == "pull":
                    person.pull(PULL_DISTANCE_M)
                else:
                    getattr(person, str(subject))()
                self.fed += 1
            elif event == "pulled" and not self._logs_steps:
                person.grab()
                person.pull(PULL_DISTANCE_M)
                self.fed += 1


def replayed_operator_action(record: dict[str, Any]) -> bool:
    """Whether a logged operator action is done again (and compared): one that changed something other than time."""
    return "refused" not in record and record.get("action") not in NOT_REPLAYED_ACTIONS


@dataclass
class OperatorFeeder:
    """The operator's logged actions, done again before the tick each was applied at."""

    records: list[dict[str, Any]]
    fed: int = 0

    def attach(self, run: ScenarioRun) -> None:
        self.records = [record for record in self.records if replayed_operator_action(record)]

    def before_tick(self, run: ScenarioRun, tick: int) -> None:
        while self.records and int(self.records[0].get("tick", 0)) <= tick and not run.done:
            record = self.records.pop(0)
            request = {"action": record.get("action")}
            request.update({name: record[name] for name in OPERATOR_ARGUMENTS if name in record})
            self.fed += 1
            with contextlib.suppress(OperatorError):  # a changed tree (--against) may not offer it: it is logged
                apply_operator(run, request)


FeederFactory = Callable[[list[dict[str, Any]], dict[str, Any], str], InputFeeder]
"""Makes a record kind's feeder from that kind's logged records, the log's header and the replay's backend."""
FEEDERS: dict[str, FeederFactory] = {
    "perception": lambda records, header, backend: PerceptionFeeder(records),
    "human": lambda records, header, backend: PersonFeeder(records, active=feeds_person(header, backend)),
    "operator": lambda records, header, backend: OperatorFeeder(records),
}


def feeds_person(header: dict[str, Any], backend: str) -> bool:
    """Whether the replay plays the logged person's steps: a log from another backend replayed on the simulator
    (the scripted person of a simulator log, and of an emulated one, the simulator's too, do it all again)."""
    return backend == "sim" and header.get("backend", "sim") != "sim"


# What each feeder's inputs are called in a replay's summary line.
FED_WORDS = {"perception": "perception answer", "human": "person step", "operator": "operator action"}


# --- replay --------------------------------------------------------------------------------------------------------
@dataclass
class ReplayResult:
    log: Path
    scenario: Path
    identical: bool
    divergence: Divergence | None
    compared: int  # the logged records compared with the replay's (status changes, cues, ...: `COMPARED_KINDS`)
    ticks: int
    status: str
    against: bool = False
    notes: list[str] = field(default_factory=list)
    fed: dict[str, int] = field(default_factory=dict)  # per record kind, the logged inputs fed back

    def line(self) -> str:
        """`log.jsonl: identical (110 records compared over 80 ticks, success; 1 operator action fed back)`."""
        if self.identical:
            what = "the changed tree decides" if self.against else "identical"
            tail = " the same" if self.against else ""
            compared = f"{self.compared} record{'' if self.compared == 1 else 's'} compared"
            fed = [
                f"{count} {FED_WORDS.get(kind, kind)}{'' if count == 1 else 's'}"
                for kind, count in self.fed.items()
                if count
            ]
            fed_text = f"; {', '.join(fed)} fed back" if fed else ""
            return f"{self.log}: {what}{tail} ({compared} over {self.ticks} ticks, {self.status}{fed_text})"
        return f"{self.log}: {self.divergence}"


def replay_log(
    log: Path,
    *,
    against: Path | None = None,
    scenario: Path | None = None,
    backend: str | None = None,
    make_run: Callable[..., ScenarioRun] = ScenarioRun,
) -> ReplayResult:
    """Replay `log`; `against`: a changed scenario's decisions on the same inputs; `scenario`: where the logged
    scenario file is now, when it moved (its SHA-256 must still match)."""
    records = read_records(log)
    header = records[0]
    logged_backend = str(header.get("backend", "sim"))
    chosen_backend = backend or ("emulated" if logged_backend == "emulated" else "sim")
    if chosen_backend == "real":
        raise LogError("a replay never drives the real robot: use --backend sim or emulated", field="--backend")
    path = against or scenario or logged_scenario(header, log)
    loaded = load_scenario(path)
    if against is None and loaded.sha256 != header.get("scenario_sha256"):
        raise LogError(
            f"{path} has changed since the log was written (SHA-256 {loaded.sha256[:12]}..., logged "
            f"{str(header.get('scenario_sha256'))[:12]}...); pass --against {path} to see a changed tree's decisions",
            source=str(log),
        )
    with_ticks = logged_backend == chosen_backend
    feeders = [
        factory([r for r in records if r.get("type") == kind], header, chosen_backend)
        for kind, factory in FEEDERS.items()
    ]
    world = None
    if feeds_person(header, chosen_backend) and loaded.header.world.person is not None:
        person = loaded.header.world.person.model_copy(update={"script": []})
        world = loaded.header.world.model_copy(update={"person": person})
    skills = header.get("skills") if isinstance(header.get("skills"), dict) else None
    overrides = header.get("blackboard_overrides") if isinstance(header.get("blackboard_overrides"), dict) else None
    now: list[tuple[int, ScenarioEvent]] = []
    with tempfile.TemporaryDirectory(prefix="nicol-replay-") as scratch:
        run = make_run(
            path,
            backend=chosen_backend,
            seed=int(header.get("seed", 0)),
            blackboard=overrides,
            skills=skills,
            world=world,
            output_dir=Path(scratch),
        )
        run.events.listen(lambda event: now.append((run.ticks, event)))
        with run:
            for feeder in feeders:
                feeder.attach(run)
            while not run.done:
                for feeder in feeders:
                    feeder.before_tick(run, run.ticks)
                run.tick()
        summary = run.summary()
    replayed = [{"type": event.kind, "tick": tick, **_plain(event.fields)} for tick, event in now]
    fed = ("human",) if feeds_person(header, chosen_backend) else ()  # fed, not reproduced: not compared
    logged_steps = steps_of(records, with_ticks=with_ticks, fed=fed)
    now_steps = steps_of(replayed, with_ticks=with_ticks, fed=fed)
    divergence = first_divergence(logged_steps, now_steps)
    notes = []
    if not with_ticks:
        notes.append(
            f"a {logged_backend} log on the {chosen_backend}: the order of decisions is compared, not their "
            "ticks (motions take their own time here)"
        )
    for feeder in feeders:
        if isinstance(feeder, PerceptionFeeder) and feeder.unlogged:
            notes.append(f"{feeder.unlogged} locate(s) had no logged answer: vision answered")
    return ReplayResult(
        log,
        path,
        divergence is None,
        divergence,
        len(logged_steps),
        summary.ticks,
        summary.status,
        against is not None,
        notes,
        {kind: feeder.fed for kind, feeder in zip(FEEDERS, feeders, strict=True)},
    )


def logged_scenario(header: dict[str, Any], log: Path) -> Path:
    """Where the logged scenario file is now, from any folder: its absolute path as logged, else the logged path
    from the current folder or from the log's own folder or one above it (a run writes its log below the folder
    it ran in, and logs older than `scenario_file_absolute` hold the path as given there)."""
    given = str(header.get("scenario_file", ""))
    absolute = str(header.get("scenario_file_absolute") or "")
    candidates = [Path(absolute)] if absolute else []
    if given:
        relative = Path(given)
        candidates.append(relative)
        if not relative.is_absolute():
            candidates.extend(folder / relative for folder in log.resolve().parents)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise LogError(
        f"the logged scenario {given or absolute!r} is not there (looked from here, beside the log and above it); "
        "give its place with --scenario",
        source=str(log),
    )


def _plain(fields: dict[str, Any]) -> dict[str, Any]:
    """Event fields as the log holds them (through JSON), so logged and replayed records compare alike."""
    result: dict[str, Any] = json.loads(json.dumps(fields, default=str))
    return result
