"""The study log of an HRI experiment run: one JSON object per line, a header first, then every event.

The header says exactly what ran (scenario file, as given and absolute, and its SHA-256, the version, seed,
backend), for whom (participant, session, condition) and when (`started_utc`), so a log can be matched to its data
years later.
Once the robot is connected a `world` record follows it: every declared object, its shape, size and colours, and
its true pose as the backend knows it at the start (`pose_source` "backend"; "declared" where the backend does not
know the object, the real robot for one: then the position is the declared table x, y and z is null).
Each record carries sim time (the robot's clock) and wall time since that one start instant; the summary too.

A log is never lost: an existing file is never replaced unless asked (`overwrite`), the file is opened with
exclusive creation so two runs cannot write into one, it is created with its header (flushed) as one step that
Ctrl-C cannot split, and the summary is flushed and fsync'd. A record that
cannot be written never raises into the tick loop: the first failure is kept in `failure` for the runner,
which stops the run and says why.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from datetime import datetime
from importlib import metadata
from pathlib import Path
from typing import IO, Any

from nicol.behaviors.context import ScenarioEvent
from nicol.config.errors import ConfigError
from nicol.config.files import read_bounded_text
from nicol.hardware.interfaces import ObjectState
from nicol.hardware.interrupts import interrupts_deferred
from nicol.hardware.world import ObjectConfig

LOG_FORMAT_VERSION = 2
MAX_LOG_BYTES = 512 * 1024 * 1024


@dataclass(frozen=True)
class StudyFields:
    """Who and what the run was for; free text from the command line."""

    participant: str | None = None
    session: str | None = None
    condition: str | None = None


def package_version() -> str:
    try:
        return metadata.version("nicol-app")
    except metadata.PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class StudyTrial:
    """Which trial of which study a run is: the header's `study` block, which `study run` fills."""

    name: str
    file: str
    sha256: str
    design: str
    trial: int
    trials: int


@dataclass(frozen=True)
class LogHeader:
    """The header record: its fields are the header's, in the order they are written (after `type` and
    `log_format`); `study` only for a study's trial, then the study's own `log_fields`."""

    started_utc: datetime
    scenario: str
    scenario_file: str  # as the run was given it (relative to where it ran, maybe)
    scenario_file_absolute: str  # the same file from anywhere: what a replay from another folder reads
    scenario_sha256: str
    version: str
    seed: int
    backend: str
    participant: str | None
    session: str | None
    condition: str | None
    tick_rate_hz: float
    output_dir: str | None
    blackboard_overrides: dict[str, Any]
    skills: dict[str, Any]
    study: StudyTrial | None = None
    log_fields: dict[str, Any] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        record: dict[str, Any] = {"type": "header", "log_format": LOG_FORMAT_VERSION}
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == "started_utc":
                record[item.name] = value.isoformat(timespec="microseconds")
            elif item.name == "study":
                if value is not None:
                    record[item.name] = asdict(value)
            elif item.name != "log_fields":
                record[item.name] = value
        return {**record, **self.log_fields}


# What a header holds besides a study's log fields (which may not shadow one of these, nor a field every other
# record carries: `RECORD_FIELDS`).
HEADER_FIELDS = ("type", "log_format", *(item.name for item in fields(LogHeader) if item.name != "log_fields"))
RECORD_FIELDS = ("tick", "sim_time_s", "wall_time_s")


def refuse_existing_log(path: Path, *, overwrite: bool) -> None:
    """Refuse a log path that already holds a file (unless `overwrite`), before anything is built."""
    if overwrite:
        return
    if path.exists() or path.is_symlink():
        raise ConfigError(
            "the study log already exists; choose another --log or pass --overwrite to replace it", source=str(path)
        )


def _line(record: dict[str, Any]) -> str:
    return json.dumps(record, default=str) + "\n"


def event_record(event: ScenarioEvent, wall_time_s: float, tick: int | None = None) -> dict[str, Any]:
    """An event as the log writes it (the console streams the same records)."""
    return {
        "type": event.kind,
        **({} if tick is None else {"tick": tick}),
        "sim_time_s": round(event.sim_time_s, 6),
        "wall_time_s": round(wall_time_s, 6),
        **event.fields,
    }


class StudyLog:
    """One run's log file. `wall_time_s` gives seconds since the run's start instant (the one origin)."""

    def __init__(
        self, path: Path, wall_time_s: Callable[[], float], header: LogHeader, *, overwrite: bool = False
    ) -> None:
        """Create the log and write its header as one step that Ctrl-C cannot split: a log that exists has its
        header (an empty one would block the next run on its path without saying what it was)."""
        refuse_existing_log(path, overwrite=overwrite)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ConfigError(f"cannot write the study log: {error.strerror or error}", source=str(path)) from None
        self.path = path
        self._wall_time_s = wall_time_s
        self.failure: str | None = None  # the first write that failed, in one line
        self._closed = False
        first_line = _line(header.record())
        with interrupts_deferred():
            try:
                self._file: IO[str] = path.open("w" if overwrite else "x", encoding="utf-8")
            except FileExistsError:
                raise ConfigError(
                    "the study log already exists; choose another --log or pass --overwrite to replace it",
                    source=str(path),
                ) from None
            except OSError as error:
                raise ConfigError(f"cannot write the study log: {error.strerror or error}", source=str(path)) from None
            self._write_line(first_line, sync=False)

    def world(self, objects: list[dict[str, Any]], *, sim_time_s: float) -> None:
        """Where each declared object truly is when the run starts (`world_objects` makes the entries)."""
        self._write(
            {
                "type": "world",
                "sim_time_s": round(sim_time_s, 6),
                "wall_time_s": round(self._wall_time_s(), 6),
                "objects": objects,
            }
        )

    def event(self, event: ScenarioEvent, *, tick: int | None = None) -> None:
        """One event; `tick`: the tree tick it belongs to (records of tick k were written during the tree's k-th
        tick, counted from 0, or during the clock's advance just before it)."""
        self._write(event_record(event, self._wall_time_s(), tick))

    def footer(self, summary: dict[str, Any]) -> None:
        """The summary, written through to the disk: a crash after this line loses nothing."""
        self._write({"type": "summary", **summary}, sync=True)

    def _write(self, record: dict[str, Any], *, sync: bool = False) -> None:
        try:
            line = _line(record)
        except (ValueError, TypeError) as error:
            self._failed(error)
            return
        self._write_line(line, sync=sync)

    def _write_line(self, line: str, *, sync: bool) -> None:
        try:
            self._file.write(line)
            self._file.flush()
            if sync:
                os.fsync(self._file.fileno())
        except (OSError, ValueError) as error:
            self._failed(error)

    def _failed(self, error: Exception) -> None:
        if self.failure is None:
            reason = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
            self.failure = f"{self.path}: {reason or type(error).__name__}"

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        except OSError as error:
            if self.failure is None:
                self.failure = f"{self.path}: {error.strerror or error}"


def world_objects(declared: Sequence[ObjectConfig], states: Mapping[str, ObjectState]) -> list[dict[str, Any]]:
    """One `world` record entry per declared object: the declaration, and the backend's pose where it has one.

    Yaw is the declared one: the backend places each object at its declared yaw and reports no orientation.
    """
    entries: list[dict[str, Any]] = []
    for item in declared:
        size: dict[str, Any] = (
            {"radius_m": item.radius_m, "height_m": item.height_m}
            if item.shape == "cylinder"
            else {"size_m": list(item.size_m or ())}
        )
        state = states.get(item.name)
        x_m, y_m = item.position_xy_m
        entries.append(
            {
                "name": item.name,
                "shape": item.shape,
                "size": size,
                "colours": {"top_rgb": list(item.top_colour_rgb), "bottom_rgb": list(item.bottom_colour_rgb)},
                "mass_kg": item.mass_kg,
                "position_m": [x_m, y_m, None] if state is None else [round(v, 6) for v in state.position_m],
                "yaw_rad": item.yaw_rad,
                "pose_source": "declared" if state is None else "backend",
                "upright": None if state is None else state.upright,
                "on_table": None if state is None else state.on_table,
                "held_by": None if state is None else state.held_by,
            }
        )
    return entries


class LogError(ConfigError):
    """A study log that cannot be read or replayed: one line naming the file."""


def read_records(path: Path) -> list[dict[str, Any]]:
    """Every record of a study log, at most `MAX_LOG_BYTES`: the one reader of logs (replay, exports, reports).

    A line that is not a JSON object is an error naming its line, but for the last one (a run cut off mid-line:
    the lines before it stand); a log whose first record is not a header is refused.
    """
    text = read_bounded_text(path, MAX_LOG_BYTES, what="a study log")
    lines = text.splitlines()
    records: list[dict[str, Any]] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except ValueError:
            if number == len(lines):
                break
            raise LogError("not a JSON object", source=str(path), line=number) from None
        if not isinstance(record, dict):
            raise LogError("not a JSON object", source=str(path), line=number)
        records.append(record)
    if not records or records[0].get("type") != "header":
        raise LogError("not a study log (its first line is not a header)", source=str(path))
    return records


def read_log(path: Path) -> list[dict[str, Any]]:
    """Every record of a study log, for analysis and tests (`read_records`)."""
    return read_records(path)
