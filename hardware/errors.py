"""One root exception for the project; subclasses carry the data a caller needs to explain the failure."""

from __future__ import annotations


class NicolError(Exception):
    """Root of every error the project raises on purpose (a user's mistake or an expected failure)."""


class ConfigError(NicolError):
    """Configuration that cannot be used: the message names the file, line and field."""

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None, field: str | None = None):
        self.message = message  # without the place, for a caller that names the place itself
        self.source = source
        self.line = line
        self.field = field
        where = ""
        if source is not None:
            where = f"{source}:{line}: " if line is not None else f"{source}: "
        what = f"{field}: " if field else ""
        super().__init__(f"{where}{what}{message}")


class ModelError(NicolError):
    """The kinematics table or a frame / joint name is inconsistent with the robot model."""


class CommandError(NicolError):
    """A command a part cannot carry out (unknown joint, wrong number of values, part not connected)."""


class SimulationError(NicolError):
    """The simulator could not do what was asked (a body could not be loaded, a camera is unknown)."""


def require_positive(name: str, value: float) -> None:
    """A driver's argument that must be above zero (a timeout, a gap): a programming mistake, so a ValueError."""
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value}")


def require_non_negative(name: str, value: float) -> None:
    """A driver's argument that may be zero but not below (retries, a wait): a ValueError otherwise."""
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value}")
