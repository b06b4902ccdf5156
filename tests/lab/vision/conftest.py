"""A solver whose answers a test writes: which targets it reaches, under which tolerance."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from nicol.skills.ik.base import IKResult, IKSolver, IKTarget, IKTolerance

Reaches = Callable[[IKTarget, IKTolerance | None], bool]


class ScriptedSolver(IKSolver):
    """Answers zero joints where `reaches` says so and nothing elsewhere; remembers every tolerance asked for."""

    name = "test-scripted"

    def __init__(self, reaches: Reaches) -> None:
        self.reaches = reaches
        self.asked: list[IKTolerance | None] = []

    def solve(
        self,
        target: IKTarget,
        seed_rad: npt.ArrayLike | None = None,
        budget_s: float = 1.0,
        tolerance: IKTolerance | None = None,
    ) -> IKResult:
        self.asked.append(tolerance)
        reached = self.reaches(target, tolerance)
        return IKResult(np.zeros(8) if reached else None, reached, 0.0, 0.0, 1, 0.0, self.name)


@pytest.fixture
def scripted_solver() -> type[ScriptedSolver]:
    return ScriptedSolver
