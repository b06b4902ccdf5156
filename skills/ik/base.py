"""One interface for every IK solver: `solve(target, seed=None, budget_s=...) -> IKResult`.

A solver is built for one arm; targets are world-frame poses of that arm's tool frame (`r_tool0` / `l_tool0`).
Joint limits are hard: a result's joints are always within them. Solvers register under a name through
`register_solver`, which refuses a duplicate, so the CLI and the benchmark find them without string switches.
A solver's budget runs on the clock it is built with: the wall clock, or a `StepClock` that makes it a count of
search steps (the same on any machine and under any load).
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from nicol.config.errors import ConfigError, NicolError
from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side

WallClock = Callable[[], float]  # seconds for a solver's time budget; time.perf_counter unless a test injects one

# The paper's success criterion for a grasp.
PAPER_POSITION_TOLERANCE_M = 0.010
PAPER_ORIENTATION_TOLERANCE_DEG = 20.0
# TRAC-IK's default tolerance, the strict criterion of the benchmark.
STRICT_TOLERANCE = 1e-5


class IKError(NicolError):
    """A solver could not be built or was asked something it cannot answer (unknown solver, bad target)."""


@dataclass(frozen=True)
class IKTarget:
    """A world-frame pose for the arm's tool frame; `orientation_xyzw` None asks for position only."""

    side: Side
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class IKTolerance:
    """When a solve counts as reached: position error [m] and orientation error [deg]."""

    position_m: float = PAPER_POSITION_TOLERANCE_M
    orientation_deg: float = PAPER_ORIENTATION_TOLERANCE_DEG


PAPER = IKTolerance()
STRICT = IKTolerance(STRICT_TOLERANCE, math.degrees(STRICT_TOLERANCE))


def parse_tolerance(text: str, option: str = "--tolerance") -> IKTolerance:
    """A tolerance as a user writes it (the command-line `option` named in its error): `strict` (TRAC-IK's 1e-5 m /
    1e-5 rad), `paper` (10 mm / 20 deg) or `MM,DEG`."""
    named = {"strict": STRICT, "paper": PAPER}
    if text.strip().lower() in named:
        return named[text.strip().lower()]
    parts = text.split(",")
    if len(parts) != 2:
        raise ConfigError(f"must be strict, paper or MM,DEG, got {text[:40]!r}", field=option)
    try:
        millimetres, degrees = float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"must be strict, paper or MM,DEG, got {text[:40]!r}", field=option) from None
    if not (math.isfinite(millimetres) and math.isfinite(degrees) and millimetres > 0 and degrees > 0):
        raise ConfigError(f"MM and DEG must be positive finite numbers, got {text[:40]!r}", field=option)
    return IKTolerance(millimetres / 1000.0, degrees)


def tolerance_text(tolerance: IKTolerance) -> str:
    """A tolerance as `parse_tolerance` reads it, for reports."""
    if tolerance == STRICT:
        return "strict: 1e-5 m, 1e-5 rad"
    if tolerance == PAPER:
        return "paper: 10 mm, 20 deg"
    return f"{tolerance.position_m * 1000:g} mm, {tolerance.orientation_deg:g} deg"


@dataclass(frozen=True)
class IKResult:
    """What a solve gave: `joints_rad` (joint1..joint8) is None when nothing met the tolerance.

    In not-reachable mode a solver returns its closest pose in `joints_rad` with `reached` False. A target beyond
    the arm's reach is answered without a search: `out_of_reach` says why, the position error is the least any pose
    of the arm has (the orientation error, never searched for, is infinite), and no time or iteration is spent.
    """

    joints_rad: FloatArray | None
    reached: bool
    position_error_m: float
    orientation_error_deg: float
    iterations: int
    time_s: float
    solver: str
    notes: dict[str, float] = field(default_factory=dict)
    out_of_reach: str | None = None


def result_from_errors(
    joints_rad: FloatArray | None,
    reached: bool,
    errors: tuple[float, float],
    iterations: int,
    time_s: float,
    solver: str,
    notes: dict[str, float] | None = None,
) -> IKResult:
    """An IKResult from the (position error [m], orientation error [rad]) pair the solvers measure."""
    position_error_m, orientation_error_rad = errors
    return IKResult(
        joints_rad,
        reached,
        position_error_m,
        math.degrees(orientation_error_rad),
        iterations,
        time_s,
        solver,
        notes or {},
    )


class IKSolver(abc.ABC):
    """Solves for one arm. Deterministic for a given `rng` seed and target (budgets aside)."""

    name: str

    @abc.abstractmethod
    def solve(
        self,
        target: IKTarget,
        seed_rad: npt.ArrayLike | None = None,
        budget_s: float = 1.0,
        tolerance: IKTolerance | None = None,
    ) -> IKResult:
        """Search up to `budget_s` for joints reaching `target`; start near `seed_rad` when given."""

    def close(self) -> None:  # noqa: B027 - a solver without resources has nothing to free
        """Free what the solver holds (worker processes, a physics client); safe to call twice."""


class StepClock:
    """A clock for a solver's budget that advances `step_s` at each reading instead of with the wall clock.

    The solvers read their clock once per search step (a GAIKPy generation, a restart from random joints), so a
    budget on this clock is a number of steps: a solve that ran out of it on a loaded machine would otherwise end
    differently from the same solve on a quiet one, and the same seed would not plan the same. (TRAC-IK keeps its
    own wall-clock timeout inside its library.) A result's `time_s` then counts steps, not seconds.
    """

    def __init__(self, step_s: float) -> None:
        if not step_s > 0:
            raise IKError(f"a step clock needs step_s > 0, got {step_s}")
        self.step_s = step_s
        self._steps = 0

    def __call__(self) -> float:
        self._steps += 1
        return self._steps * self.step_s


SolverFactory = Callable[[Side, np.random.Generator, WallClock], IKSolver]
_SOLVERS: dict[str, SolverFactory] = {}


def register_solver(name: str, factory: SolverFactory) -> None:
    if name in _SOLVERS:
        raise IKError(f"an IK solver named {name!r} is already registered")
    _SOLVERS[name] = factory


def solver_names() -> list[str]:
    return sorted(_SOLVERS)


def check_solver(name: str, option: str = "--solver") -> None:
    """A solver name a user gave (the command-line `option` named in its error) is a registered one."""
    if name not in solver_names():
        raise ConfigError(f"unknown solver {name!r}; known: {', '.join(solver_names())}", field=option)


def make_solver(name: str, side: Side, rng: np.random.Generator, clock: WallClock = time.perf_counter) -> IKSolver:
    """The solver registered as `name` for one arm; its budget runs on `clock` (the wall clock by default)."""
    factory = _SOLVERS.get(name)
    if factory is None:
        known = ", ".join(solver_names()) or "none"
        raise IKError(f"unknown IK solver {name!r}; known solvers: {known}")
    return factory(side, rng, clock)
