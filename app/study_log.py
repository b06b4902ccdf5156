"""The study log of an HRI experiment run: one JSON object per line, a header first, then every event.

The header says exactly what ran (scenario file and its SHA-256, the version, seed, backend) and for whom
(participant, session, condition), so a log can be matched to its data years later. Each event carries sim time
(the robot's clock) and wall time since the start.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import IO, Any

from nicol.behaviors.context import ScenarioEvent
from nicol.hardware.errors import ConfigError

LOG_FORMAT_VERSION = 1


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


class StudyLog:
    def __init__(self, path: Path, wall_clock: Callable[[], float]) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] = path.open("w", encoding="utf-8")
        except OSError as error:
            raise ConfigError(f"cannot write the study log: {error.strerror or error}", source=str(path)) from None
        self.path = path
        self._wall_clock = wall_clock
        self._wall_start_s = wall_clock()

    def header(self, *, scenario: str, scenario_file: str, scenario_sha256: str, seed: int, backend: str,
               study: StudyFields, extra: dict[str, Any] | None = None) -> None:  # fmt: skip
        self._write(
            {
                "type": "header",
                "log_format": LOG_FORMAT_VERSION,
                "scenario": scenario,
                "scenario_file": scenario_file,
                "scenario_sha256": scenario_sha256,
                "version": package_version(),
                "seed": seed,
                "backend": backend,
                "participant": study.participant,
                "session": study.session,
                "condition": study.condition,
                **(extra or {}),
            }
        )

    def event(self, event: ScenarioEvent) -> None:
        self._write(
            {
                "type": event.kind,
                "sim_time_s": round(event.sim_time_s, 6),
                "wall_time_s": round(self._wall_clock() - self._wall_start_s, 6),
                **event.fields,
            }
        )

    def footer(self, summary: dict[str, Any]) -> None:
        self._write({"type": "summary", **summary})

    def _write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record, default=str) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_log(path: Path) -> list[dict[str, Any]]:
    """Every record of a study log, for analysis and tests."""
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
