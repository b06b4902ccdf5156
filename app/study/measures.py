"""A study's own measures: the time from one named event of a trial to another, on the robot's clock.

    measures:
      - name: take_latency_s
        from: {cue: utterance, text: "Please take it.", at: start}
        to: {person: person_took}
        description: from the request starting to the person taking the cup

An event is one of six kinds, named by its key; the other keys narrow it down:

    cue: utterance | gaze | expression | motion    node, text, target, expression, motion, at (asked|start|end), outcome
    person: person_took | person_step | ...        subject (the object, or the script step's action)
    note: TEXT (that message) | true (any note)    node
    decision: open | answered | closed             node, option
    operator: say | look_at | skip | ...           node, text, target, expression, option
    status: started | succeeded | failed | ended   node (required)

Every event may say which `occurrence` counts: `first` (the default), `last` or N (the N-th). `from` is looked for
in the whole trial; `to` among the events at or after the chosen `from`. A trial where either did not happen has
no value for the measure (missing: an empty cell, counted apart), never 0.

The study file's checks (`check_measures`) refuse an event that cannot happen in any condition's tree (a node that
is not there, a node that makes no such cue, an unknown person event or expression) and warn of one that only an
operator could bring about (a text no `say` of the trees says, a note no `note` writes).
"""

from __future__ import annotations

import re
import typing
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, Literal

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from nicol.app.log_export import cue_timings
from nicol.app.operator import OPERATOR_ACTIONS as ACTIONS
from nicol.app.run_status import RunStatus
from nicol.behaviors.scenario import Scenario
from nicol.behaviors.specs import suggestion
from nicol.config.loader import ConfigIssue, SourceMap
from nicol.face import PRESET_NAMES
from nicol.hardware.interfaces import PERSON_EVENT_KINDS
from nicol.hardware.world import PersonStep

# The report's own figures (`report.py`) and the first columns of trials.csv: a measure takes none of these names.
BUILT_IN_FIGURES = (
    "duration_s",
    "handover_latency_s",
    "gaze_to_speech_lag_s",
    "utterance_onset_s",
    "gaze_onset_s",
    "expression_onset_s",
    "motion_onset_s",
)
TRIAL_COLUMNS = ("participant", "session", "trial", "condition", "status")
MEASURE_NAME = re.compile(r"^[a-z][a-z0-9_]{0,62}_s$")
MAX_MEASURES = 64

EVENT_KINDS = ("cue", "person", "note", "decision", "operator", "status")
FILTERS = ("node", "text", "target", "expression", "motion", "subject", "option", "at", "outcome")
KIND_FILTERS: dict[str, frozenset[str]] = {
    "cue": frozenset({"node", "text", "target", "expression", "motion", "at", "outcome"}),
    "person": frozenset({"subject"}),
    "note": frozenset({"node"}),
    "decision": frozenset({"node", "option"}),
    "operator": frozenset({"node", "text", "target", "expression", "option"}),
    "status": frozenset({"node"}),
}
CUE_FILTERS = {"utterance": "text", "gaze": "target", "expression": "expression", "motion": "motion"}
OPERATOR_CUES = {"say": "utterance", "look_at": "gaze", "expression": "expression"}  # what an operator can cue
OPERATOR_NODE = "operator"  # the node an operator's cues are logged under
PERSON_STEP_KINDS = frozenset({"person_step", "person_step_done"})
PERSON_STEP_ACTIONS: tuple[str, ...] = typing.get_args(PersonStep.model_fields["action"].annotation)
RUNNING = Status.RUNNING.value
# A node's status record that ends it: the tree's own outcomes, or the way the run ended (on the root).
ENDED_STATUSES = frozenset({Status.SUCCESS.value, Status.FAILURE.value}) | (
    frozenset(RunStatus) - {RunStatus.RUNNING, RunStatus.SUCCESS, RunStatus.FAILURE}
)


class EventSpec(BaseModel):
    """One event of a trial, by its kind and what narrows it down."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cue: Literal["utterance", "gaze", "expression", "motion"] | None = Field(None, description="a cue of this kind")
    person: str | None = Field(None, description="a person event (the log's `human` records)")
    note: str | Literal[True] | None = Field(None, description="a note with this message (true: any note)")
    decision: Literal["open", "answered", "closed"] | None = Field(None, description="an operator decision")
    operator: str | None = Field(None, description="an operator action (`say`, `skip`...)")
    status: Literal["started", "succeeded", "failed", "ended"] | None = Field(
        None, description="a node's status change (with `node`)"
    )
    node: str | None = Field(None, description="the node's name, as the log writes it")
    text: str | None = Field(None, description="the words said")
    target: str | None = Field(None, description="the gaze target (`person_face`...)")
    expression: str | None = Field(None, description="the expression shown")
    motion: str | None = Field(None, description="the motion (`handover`, `pick_up`...)")
    subject: str | None = Field(None, description="a person event's object or script step")
    option: str | None = Field(None, description="the option chosen")
    at: Literal["asked", "start", "end"] | None = Field(None, description="a cue's moment (default: start)")
    outcome: Literal["reached", "failed", "cancelled"] | None = Field(None, description="how a cue ended")
    occurrence: Literal["first", "last"] | int = Field("first", description="which one: first, last or the N-th")

    @field_validator("person")
    @classmethod
    def _person(cls, value: str | None) -> str | None:
        if value is not None and value not in PERSON_EVENT_KINDS:
            known = ", ".join(sorted(PERSON_EVENT_KINDS))
            raise ValueError(f"no person event {value!r}{suggestion(value, sorted(PERSON_EVENT_KINDS))} ({known})")
        return value

    @field_validator("operator")
    @classmethod
    def _operator(cls, value: str | None) -> str | None:
        if value is not None and value not in ACTIONS:
            raise ValueError(f"no operator action {value!r}{suggestion(value, list(ACTIONS))} ({', '.join(ACTIONS)})")
        return value

    @field_validator("expression")
    @classmethod
    def _expression(cls, value: str | None) -> str | None:
        if value is not None and value not in PRESET_NAMES:
            raise ValueError(f"no expression {value!r}{suggestion(value, PRESET_NAMES)} ({', '.join(PRESET_NAMES)})")
        return value

    @field_validator("occurrence", mode="before")
    @classmethod
    def _occurrence(cls, value: Any) -> Any:
        if value in ("first", "last") or (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
            return value
        raise ValueError(f"first, last or a number 1, 2, ... (the N-th), not {value!r}")

    @model_validator(mode="after")
    def _one_kind(self) -> EventSpec:
        kinds = [kind for kind in EVENT_KINDS if getattr(self, kind) is not None]
        if len(kinds) != 1:
            given = f" (given: {', '.join(kinds)})" if kinds else ""
            raise ValueError(f"an event is one of {', '.join(EVENT_KINDS)}{given}")
        taken = KIND_FILTERS[kinds[0]]
        for name in FILTERS:
            if getattr(self, name) is not None and name not in taken:
                raise ValueError(f"a {kinds[0]} event takes no {name!r} (it takes: {', '.join(sorted(taken))})")
        if self.cue is not None:
            for cue, name in CUE_FILTERS.items():
                if getattr(self, name) is not None and self.cue != cue:
                    raise ValueError(f"{name!r} narrows down a {cue} cue, not a {self.cue} cue")
        if kinds[0] == "status" and self.node is None:
            raise ValueError("a status event names its node: `node: NAME`")
        if self.person in PERSON_STEP_KINDS and self.subject is not None and self.subject not in PERSON_STEP_ACTIONS:
            raise ValueError(f"{self.person}'s subject is a script step: {', '.join(PERSON_STEP_ACTIONS)}")
        return self

    @property
    def kind(self) -> str:
        return next(kind for kind in EVENT_KINDS if getattr(self, kind) is not None)

    def describe(self) -> str:
        """The event in one line, as the study file wrote it: `cue utterance, text 'Please take it.', at start`."""
        value = getattr(self, self.kind)
        parts = [f"{self.kind} {'(any)' if value is True else value}"]
        parts += [f"{name} {getattr(self, name)!r}" for name in FILTERS if getattr(self, name) is not None]
        if self.occurrence != "first":
            parts.append(f"occurrence {self.occurrence}")
        return ", ".join(parts)


class MeasureSpec(BaseModel):
    """A measure of the study's own: the robot-clock time from one event to another, per trial [s]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="the measure's column in trials.csv: lower case, digits and _, ending in _s")
    from_: EventSpec = Field(alias="from", description="the event the time counts from")
    to: EventSpec = Field(description="the event it counts to (at or after `from`)")
    description: str = ""

    @field_validator("name")
    @classmethod
    def _name(cls, value: str) -> str:
        if not MEASURE_NAME.fullmatch(value):
            raise ValueError(
                f"{value!r} cannot name a measure: lower-case letters, digits and _, ending in _s (seconds)"
            )
        if value in BUILT_IN_FIGURES or value in TRIAL_COLUMNS:
            raise ValueError(f"{value!r} is a figure the report has already: choose another name")
        return value


# --- checks against the conditions' trees -------------------------------------------------------------------------


def check_measures(
    measures: Sequence[MeasureSpec], scenarios: Sequence[Scenario], where: SourceMap
) -> tuple[list[ConfigIssue], list[ConfigIssue]]:
    """(errors, warnings) of the measures against every condition's tree: an event no tree can make is an error,
    one only an operator could bring about a warning."""
    errors: list[ConfigIssue] = []
    warnings: list[ConfigIssue] = []
    seen: set[str] = set()
    trees = _TreeFacts(scenarios)
    for index, measure in enumerate(measures):
        if measure.name in seen:
            errors.append(where.issue(("measures", index, "name"), f"measure {measure.name!r} is named twice"))
        seen.add(measure.name)
        for end, event in (("from", measure.from_), ("to", measure.to)):
            for field, message, fatal in trees.problems(event):
                issue = where.issue(("measures", index, end, field), message)
                (errors if fatal else warnings).append(issue)
    return errors, warnings


class _TreeFacts:
    """What the conditions' trees can do: their nodes' names, the cues each makes, the words said, the notes."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.cues_of: dict[str, set[str]] = {}  # node name -> the cue kinds nodes of that name make
        self.texts: set[str] = set()
        self.notes: set[str] = set()
        for scenario in scenarios:
            for node in scenario.nodes():
                kinds = self.cues_of.setdefault(node.label, set())
                if node.spec.cue is not None:
                    kinds.add(node.spec.cue)
                if node.spec.cue == "utterance":
                    self.texts.add(str(getattr(node.params, "text", "")))
                if node.spec.name == "note":
                    self.notes.add(str(getattr(node.params, "message", "")))
        self.cue_kinds = set().union(*self.cues_of.values())

    def problems(self, event: EventSpec) -> Iterator[tuple[str, str, bool]]:
        """(field, message, is an error) for each way `event` cannot, or can only through an operator, happen."""
        kind = event.kind
        operated = kind == "cue" and event.cue in OPERATOR_CUES.values()
        if event.node is not None and not (operated and event.node == OPERATOR_NODE):
            if event.node not in self.cues_of:
                hint = suggestion(event.node, sorted(self.cues_of))
                yield "node", f"no node {event.node!r} in the conditions' trees{hint}", True
            elif kind == "cue" and event.cue not in self.cues_of[event.node]:
                yield "node", f"{event.node!r} makes no {event.cue} cue", True
        if kind == "cue" and event.cue not in self.cue_kinds:
            if operated:
                yield "cue", f"no node of the conditions' trees makes a {event.cue} cue: only an operator can", False
            else:
                yield "cue", f"no node of the conditions' trees makes a {event.cue} cue", True
        if event.text is not None and kind == "cue" and not _said(event.text, self.texts):
            yield "text", f"no `say` of the conditions' trees says {event.text!r}: only an operator's could", False
        if kind == "note" and isinstance(event.note, str) and not _said(event.note, self.notes):
            yield "note", f"no `note` of the conditions' trees writes {event.note!r}", False


def _said(text: str, texts: Iterable[str]) -> bool:
    """Whether one of the trees' texts is `text`, or may be (a text filled in from the blackboard)."""
    return any(text == known or "$" in known for known in texts)


# --- the measures of one trial's log --------------------------------------------------------------------------------


def measure_value(records: Sequence[dict[str, Any]], measure: MeasureSpec) -> float | None:
    """The measure in one trial's log [s, robot clock], or None where `from` or `to` did not happen."""
    start = _pick(event_times(records, measure.from_), measure.from_.occurrence)
    if start is None:
        return None
    end = _pick([moment for moment in event_times(records, measure.to) if moment >= start], measure.to.occurrence)
    return None if end is None else round(end - start, 6)


def _pick(moments: Sequence[float], occurrence: str | int) -> float | None:
    if not moments:
        return None
    if occurrence == "first":
        return moments[0]
    if occurrence == "last":
        return moments[-1]
    index = int(occurrence) - 1
    return moments[index] if index < len(moments) else None


def event_times(records: Sequence[dict[str, Any]], event: EventSpec) -> list[float]:
    """When each occurrence of `event` happened [s, robot clock], in order."""
    kind = event.kind
    if kind == "cue":
        moments = _cue_times(records, event)
    elif kind == "status":
        moments = _status_times(records, event)
    else:
        moments = [float(record["sim_time_s"]) for record in records if _matches(record, event)]
    return sorted(moments)


def _matches(record: dict[str, Any], event: EventSpec) -> bool:
    """A person, note, decision or operator record that is `event`."""
    kind = record.get("type")
    if not isinstance(record.get("sim_time_s"), int | float):
        return False
    if event.person is not None:
        return kind == "human" and record.get("event") == event.person and _narrowed(record, event, ("subject",))
    if event.note is not None:
        message_fits = event.note is True or record.get("message") == event.note
        return kind == "note" and message_fits and _narrowed(record, event, ("node",))
    if event.decision is not None:
        return (
            kind == "decision"
            and record.get("state") == event.decision
            and _narrowed(record, event, ("node", "option"))
        )
    return (
        kind == "operator"
        and record.get("action") == event.operator
        and "refused" not in record  # an action refused did not happen
        and _narrowed(record, event, ("node", "text", "target", "expression", "option"))
    )


def _narrowed(record: dict[str, Any], event: EventSpec, names: Sequence[str]) -> bool:
    return all(getattr(event, name) is None or record.get(name) == getattr(event, name) for name in names)


def _cue_times(records: Sequence[dict[str, Any]], event: EventSpec) -> list[float]:
    asked = {record["cue_id"]: record for record in records if record.get("type") == "cue"}
    moments: list[float] = []
    for timing in cue_timings(records):
        record = asked.get(timing.cue_id, {})
        if timing.cue != event.cue or not _narrowed(record, event, ("node", "text", "target", "expression", "motion")):
            continue
        if event.outcome is not None and timing.outcome != event.outcome:
            continue
        moment = {"asked": timing.asked_sim_s, "start": timing.started_sim_s, "end": timing.ended_sim_s}[
            event.at or "start"
        ]
        if moment is not None:  # a cue refused before it started has no start
            moments.append(moment)
    return moments


def _status_times(records: Sequence[dict[str, Any]], event: EventSpec) -> list[float]:
    """A node's status changes by its name: `started` when it becomes running, or succeeds or fails at once, from
    anything but running; `ended` when it succeeds, fails, is interrupted while running or the run ends."""
    moments: list[float] = []
    before: str | None = None
    for record in records:
        if record.get("type") != "status" or record.get("node") != event.node:
            continue
        if not isinstance(record.get("sim_time_s"), int | float):
            continue
        status = str(record.get("status"))
        if event.status == "started":
            happened = status == "started" or (status in (RUNNING, "SUCCESS", "FAILURE") and before != RUNNING)
        elif event.status == "succeeded":
            happened = status == "SUCCESS"
        elif event.status == "failed":
            happened = status == "FAILURE"
        else:
            happened = status in ENDED_STATUSES or (status == "INVALID" and before == RUNNING)
        if happened:
            moments.append(float(record["sim_time_s"]))
        before = RUNNING if status == "started" else status
    return moments
