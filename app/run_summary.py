"""What a run leaves: its `RunSummary` (the study log's last record, the command's table) and its incidents."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from nicol.app.run_status import RunStatus, run_exit_code
from nicol.hardware.interfaces import RobotEvent


@dataclass(frozen=True)
class Incident(RobotEvent):
    """A robot event the run lists (`INCIDENT_KINDS`), or a stop of the run (subject `run`, kind the run's status);
    `time_s` is the run's clock when it was recorded, `sim_time_s` in the log and the summary."""

    @property
    def sim_time_s(self) -> float:
        return self.time_s

    def as_dict(self) -> dict[str, Any]:
        return {"sim_time_s": self.time_s, "kind": self.kind, "subject": self.subject, "detail": self.detail}


@dataclass(frozen=True)
class RunSummary:
    scenario: str
    status: RunStatus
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
        return run_exit_code(RunStatus(self.status), self.reason)

    @property
    def real_time_factor(self) -> float:
        """Sim time over the wall time spent ticking (set-up left out)."""
        ticking_s = self.wall_time_s - self.setup_wall_time_s
        return self.sim_time_s / ticking_s if ticking_s > 0 else float("inf")

    def as_dict(self) -> dict[str, Any]:
        factor = self.real_time_factor
        return {
            **asdict(self),
            "incidents": tuple(incident.as_dict() for incident in self.incidents),
            "real_time_factor": round(factor, 2) if factor != float("inf") else None,
        }
