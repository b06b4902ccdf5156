"""The body's errors, under the project's root exception (`nicol.config.errors`); each carries what a caller needs
to explain the failure."""

from __future__ import annotations

from nicol.config.errors import NicolError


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
