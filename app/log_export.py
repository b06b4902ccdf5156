"""Study logs for analysis: CSV (one row per record, pandas-ready) and ELAN (.eaf, one tier per modality).

Both read the records as the log holds them; a cue's timing is joined from its `cue` (asked), `cue_started` and
`cue_ended` records by `cue_id` (`cue_timings`), so a cue row or annotation carries all three on both clocks.
Decisions (an `ask_operator` from its question to the answer, the operator's or the default after its timeout),
waits (a `wait`, or a `timeout` giving its child a window) and notes (a `note` node's line) have tiers of their own.
ELAN times are milliseconds on the wall clock counted from the log's `started_utc` (the one origin of every wall
time in a log), so the tiers line up with a video of the session: `video_start_utc` shifts them onto a video
that started at another instant.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from nicol.app.study_log import read_records
from nicol.config.errors import ConfigError

CSV_COLUMNS = (
    "log",
    "study",
    "participant",
    "session",
    "condition",
    "trial",
    "record",
    "type",
    "tick",
    "sim_time_s",
    "wall_time_s",
    "utc",
    "node",
    "status",
    "cue_id",
    "cue",
    "value",
    "event",
    "subject",
    "outcome",
    "started_sim_s",
    "started_wall_s",
    "ended_sim_s",
    "ended_wall_s",
    "detail",
)
_IN_COLUMNS = frozenset(CSV_COLUMNS) | {"text", "target", "expression", "motion"}
ELAN_TIERS = (
    "utterances",
    "gaze",
    "expressions",
    "motions",
    "person",
    "operator",
    "decisions",
    "waits",
    "notes",
    "tree",
)
CUE_TIERS = {"utterance": "utterances", "gaze": "gaze", "expression": "expressions", "motion": "motions"}
POINT_EVENT_MS = 100  # an instantaneous event (a person grabbing, an operator's action) as an annotation this long
MIN_ANNOTATION_MS = 1


class ExportError(ConfigError):
    """An export that cannot be written: one line naming the file."""


@dataclass(frozen=True)
class CueTiming:
    """One cue and when it was asked, started and ended, on the robot's clock and the wall clock [s]."""

    cue_id: int
    cue: str
    node: str
    value: str
    asked_sim_s: float
    asked_wall_s: float
    started_sim_s: float | None
    started_wall_s: float | None
    ended_sim_s: float | None
    ended_wall_s: float | None
    outcome: str | None


def cue_value(record: dict[str, Any]) -> str:
    """What a cue was: the words, the gaze target, the expression, the motion (and its arm and object)."""
    kind = record.get("cue")
    if kind == "utterance":
        return str(record.get("text", ""))
    if kind == "gaze":
        return str(record.get("target", "")) + (" (follow)" if record.get("follow") else "")
    if kind == "expression":
        return str(record.get("expression", ""))
    parts = [str(record.get(key)) for key in ("motion", "arm", "object", "target") if record.get(key) is not None]
    return " ".join(parts)


def cue_timings(records: Iterable[dict[str, Any]]) -> list[CueTiming]:
    started: dict[int, dict[str, Any]] = {}
    ended: dict[int, dict[str, Any]] = {}
    asked: list[dict[str, Any]] = []
    for record in records:
        kind = record.get("type")
        cue_id = record.get("cue_id")
        if not isinstance(cue_id, int):
            continue
        if kind == "cue":
            asked.append(record)
        elif kind == "cue_started":
            started.setdefault(cue_id, record)
        elif kind == "cue_ended":
            ended.setdefault(cue_id, record)
    timings: list[CueTiming] = []
    for record in asked:
        cue_id = int(record["cue_id"])
        begin, end = started.get(cue_id), ended.get(cue_id)
        timings.append(
            CueTiming(
                cue_id,
                str(record.get("cue")),
                str(record.get("node", "")),
                cue_value(record),
                float(record.get("sim_time_s", 0.0)),
                float(record.get("wall_time_s", 0.0)),
                None if begin is None else float(begin["sim_time_s"]),
                None if begin is None else float(begin["wall_time_s"]),
                None if end is None else float(end["sim_time_s"]),
                None if end is None else float(end["wall_time_s"]),
                None if end is None else str(end.get("outcome")),
            )
        )
    return timings


def _started_utc(header: dict[str, Any], log: Path) -> datetime:
    try:
        return datetime.fromisoformat(str(header.get("started_utc")))
    except ValueError:
        raise ExportError("the header has no valid started_utc", source=str(log)) from None


def csv_rows(log: Path, records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    header = records[0]
    origin = _started_utc(header, log)
    found = header.get("study")
    study: dict[str, Any] = found if isinstance(found, dict) else {}
    timing = {item.cue_id: item for item in cue_timings(records)}
    rows: list[dict[str, Any]] = []
    for number, record in enumerate(records, start=1):
        wall = record.get("wall_time_s")
        cue_id = record.get("cue_id")
        cue = timing.get(cue_id) if isinstance(cue_id, int) and record.get("type") == "cue" else None
        kind = record.get("type")
        detail = {key: value for key, value in record.items() if key not in _IN_COLUMNS}
        rows.append(
            {
                "log": str(log),
                "study": study.get("name"),
                "participant": header.get("participant"),
                "session": header.get("session"),
                "condition": header.get("condition"),
                "trial": study.get("trial"),
                "record": number,
                "type": kind,
                "tick": record.get("tick"),
                "sim_time_s": record.get("sim_time_s"),
                "wall_time_s": wall,
                "utc": (origin + timedelta(seconds=float(wall))).isoformat() if isinstance(wall, int | float) else None,
                "node": record.get("node"),
                "status": record.get("status"),
                "cue_id": cue_id,
                "cue": record.get("cue"),
                "value": cue_value(record) if kind == "cue" else None,
                "event": record.get("event"),
                "subject": record.get("subject"),
                "outcome": record.get("outcome"),
                "started_sim_s": None if cue is None else cue.started_sim_s,
                "started_wall_s": None if cue is None else cue.started_wall_s,
                "ended_sim_s": None if cue is None else cue.ended_sim_s,
                "ended_wall_s": None if cue is None else cue.ended_wall_s,
                "detail": json.dumps(detail, sort_keys=True) if detail else "",
            }
        )
    return rows


def _claim(out: Path, overwrite: bool) -> None:
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise ExportError("already exists; choose another --out or pass --overwrite", source=str(out))
    if out.exists() and not out.is_file():
        raise ExportError("is not a file", source=str(out))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ExportError(f"cannot make the folder: {error.strerror or error}", source=str(out)) from None


def _write_atomically(out: Path, write: Any) -> None:
    """Write through a temporary file beside `out`, renamed over it only once complete."""
    try:
        with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as scratch:
            path = Path(scratch) / out.name  # not there yet: a writer that keeps backups of old files keeps none
            write(path)
            os.replace(path, out)
    except OSError as error:
        raise ExportError(f"cannot write: {error.strerror or error}", source=str(out)) from None


def export_csv(logs: Sequence[Path], out: Path, *, overwrite: bool = False) -> int:
    """One row per record of every log, in `CSV_COLUMNS`; returns the number of rows."""
    _claim(out, overwrite)
    rows = [row for log in logs for row in csv_rows(log, read_records(log))]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    _write_atomically(out, lambda path: path.write_text(text.getvalue(), encoding="utf-8"))
    return len(rows)


@dataclass(frozen=True)
class Annotation:
    tier: str
    start_ms: int
    end_ms: int
    value: str


def elan_annotations(
    log: Path, records: Sequence[dict[str, Any]], offset_s: float = 0.0, *, clock: str = "wall"
) -> list[Annotation]:
    """Every annotation of a log's ELAN export; `offset_s` is added to each time (the video's start). `clock`:
    wall (what a video of the session shows) or sim (the robot's clock: a simulator runs faster than real time)."""
    by_sim = clock == "sim"
    sim_of_wall = _sim_of_wall(records) if by_sim else {}

    def ms(wall_s: float) -> int:
        at_s = sim_of_wall.get(wall_s, wall_s) if by_sim else wall_s
        return max(0, round((at_s + offset_s) * 1000))

    annotations: list[Annotation] = []
    for cue in cue_timings(records):
        tier = CUE_TIERS.get(cue.cue, "motions")
        start = cue.started_wall_s if cue.started_wall_s is not None else cue.asked_wall_s
        end = cue.ended_wall_s if cue.ended_wall_s is not None else start
        value = cue.value + ("" if cue.outcome in (None, "reached") else f" [{cue.outcome}]")
        annotations.append(Annotation(tier, ms(start), max(ms(end), ms(start) + MIN_ANNOTATION_MS), value))
    open_steps: dict[str, float] = {}
    for record in records:
        kind, wall = record.get("type"), record.get("wall_time_s")
        if not isinstance(wall, int | float):
            continue
        if kind == "human":
            event, subject = str(record.get("event")), str(record.get("subject", ""))
            if event == "person_step":
                open_steps[subject] = float(wall)
            elif event == "person_step_done" and subject in open_steps:
                begin = open_steps.pop(subject)
                annotations.append(
                    Annotation("person", ms(begin), max(ms(wall), ms(begin) + MIN_ANNOTATION_MS), subject)
                )
            else:
                annotations.append(Annotation("person", ms(wall), ms(wall) + POINT_EVENT_MS, f"{event} {subject}"))
        elif kind == "operator":
            action = str(record.get("action", "operator"))
            annotations.append(Annotation("operator", ms(wall), ms(wall) + POINT_EVENT_MS, action))
        elif kind == "note":
            annotations.append(Annotation("notes", ms(wall), ms(wall) + POINT_EVENT_MS, str(record.get("message", ""))))
    annotations.extend(_spans(records, ms))
    annotations.extend(_tree_status(records, ms))
    return annotations


def _spans(records: Sequence[dict[str, Any]], ms: Any) -> list[Annotation]:
    """Decisions from their question to their answer and waits from start to end, by node; one the log ends
    before closing runs to the log's last moment."""
    opened: dict[tuple[str, str], tuple[float, dict[str, Any]]] = {}
    spans: list[Annotation] = []

    def add(tier: str, begin: float, end: float, value: str) -> None:
        spans.append(Annotation(tier, ms(begin), max(ms(end), ms(begin) + MIN_ANNOTATION_MS), value))

    last_wall = 0.0
    for record in records:
        kind, wall, node = record.get("type"), record.get("wall_time_s"), str(record.get("node", ""))
        if not isinstance(wall, int | float):
            continue
        last_wall = float(wall)
        if kind not in ("decision", "wait"):
            continue
        if record.get("state") in ("open", "started"):
            opened[(str(kind), node)] = (float(wall), record)
        elif (str(kind), node) in opened:
            begin, start = opened.pop((str(kind), node))
            if kind == "decision":
                add("decisions", begin, float(wall), _decision_text(start, record))
            else:
                add("waits", begin, float(wall), _wait_text(start, record))
    for (kind, _), (begin, start) in opened.items():
        if kind == "decision":
            add("decisions", begin, last_wall, _decision_text(start, None))
        else:
            add("waits", begin, last_wall, _wait_text(start, None))
    return spans


def _decision_text(asked: dict[str, Any], answered: dict[str, Any] | None) -> str:
    question = str(asked.get("question", asked.get("node", "")))
    if answered is None:
        return f"{question} → no answer (log ends)"
    if answered.get("state") != "answered":
        reason = answered.get("reason")
        return f"{question} → closed" + (f": {reason}" if reason else "")
    option = answered.get("option")
    if answered.get("source") == "default":
        return f"{question} → {option} (nobody answered in {float(asked.get('timeout_s', 0.0)):g} s: default)"
    return f"{question} → {option} (operator)"


def _wait_text(started: dict[str, Any], ended: dict[str, Any] | None) -> str:
    duration = f"{float(started.get('duration_s', 0.0)):g} s"
    outcome = "(log ends)" if ended is None else str(ended.get("outcome", ""))
    if started.get("waits_for", "time") == "time":
        return f"wait {duration}" + ("" if outcome == "elapsed" else f" → {outcome}")
    return f"up to {duration} for {started.get('waits_for')} → {outcome}"


def _sim_of_wall(records: Sequence[dict[str, Any]]) -> dict[float, float]:
    """Each record's wall time mapped to its sim time (every annotation is made from one record's times)."""
    pairs: dict[float, float] = {}
    for record in records:
        wall, sim = record.get("wall_time_s"), record.get("sim_time_s")
        if isinstance(wall, int | float) and isinstance(sim, int | float):
            pairs.setdefault(float(wall), float(sim))
    return pairs


def _tree_status(records: Sequence[dict[str, Any]], ms: Any) -> list[Annotation]:
    """The root's status over time: running from the first tick to how it ended."""
    statuses = [record for record in records if record.get("type") == "status"]
    if not statuses:
        return []
    root = statuses[0].get("node")
    start = float(statuses[0].get("wall_time_s", 0.0))
    summary = records[-1] if records[-1].get("type") == "summary" else None
    end = float(statuses[-1].get("wall_time_s", start))
    outcome = str(summary.get("status")) if summary is not None else "cut off"
    return [Annotation("tree", ms(start), max(ms(end), ms(start) + MIN_ANNOTATION_MS), f"{root}: {outcome}")]


def export_elan(
    log: Path,
    out: Path,
    *,
    video_start_utc: datetime | None = None,
    video: Path | None = None,
    clock: str = "wall",
    overwrite: bool = False,
) -> int:
    """Write an EAF with one tier per modality; returns the number of annotations."""
    import pympi

    _claim(out, overwrite)
    records = read_records(log)
    origin = _started_utc(records[0], log)
    offset_s = 0.0
    if video_start_utc is not None:
        if video_start_utc.tzinfo is None:
            raise ExportError(
                "give the video's start with its time zone (for example 2026-05-04T10:00:00+00:00)",
                field="--video-start",
            )
        offset_s = (origin - video_start_utc).total_seconds()
    annotations = elan_annotations(log, records, offset_s, clock=clock)
    eaf = pympi.Elan.Eaf(author="nicol-app")
    eaf.remove_tier("default")
    eaf.header["TIME_UNITS"] = "milliseconds"  # the schema's default, written out for readers that want it said
    for tier in ELAN_TIERS:
        eaf.add_tier(tier)
    for item in annotations:
        eaf.add_annotation(item.tier, item.start_ms, item.end_ms, item.value)
    eaf.add_property("nicol_log", str(log))
    eaf.add_property("started_utc", origin.isoformat())
    eaf.add_property("time_offset_s", f"{offset_s:.6f}")
    eaf.add_property("clock", clock)
    if video is not None:
        eaf.add_linked_file(str(video.resolve()), relpath=video.name, mimetype=_mimetype(video))
    _write_atomically(out, lambda path: eaf.to_file(str(path)))
    return len(annotations)


def _mimetype(video: Path) -> str:
    return {
        ".mp4": "video/mp4",
        ".mov": "video/quicktime",
        ".wav": "audio/x-wav",
        ".mpg": "video/mpeg",
        ".avi": "video/x-msvideo",
    }.get(video.suffix.lower(), "video/mp4")
