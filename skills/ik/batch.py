"""Many targets, one solver, every core it is given: answers in input order, the same for any number of workers.

Each target is solved with a generator seeded from (seed, its index), so an answer does not depend on which
worker took it or on what that worker solved before. One worker solves in this process; more run in spawned
processes, each building its solvers once.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from nicol.hardware.model.parts import Side
from nicol.skills.ik.base import IKError, IKResult, IKSolver, IKTarget, IKTolerance, make_solver
from nicol.skills.ik.chain import ChainSolver
from nicol.skills.ik.gaikpy import PAPER_NAME as GAIKPY_PAPER
from nicol.skills.ik.gaikpy import GAIKPyConfig, GAIKPySolver
from nicol.skills.ik.gaikpy_fast import NAME as GAIKPY
from nicol.skills.ik.gaikpy_fast import FastGAIKPyConfig, FastGAIKPySolver

CLOSEST_SOLVERS = (GAIKPY, GAIKPY_PAPER)
CHUNK_TARGETS = 8  # targets a worker takes at a time: few enough to keep both cores busy to the end


@dataclass(frozen=True)
class BatchJob:
    """What every target of a batch is solved with."""

    solver: str
    tolerance: IKTolerance
    budget_s: float
    seed: int
    closest: bool = False  # answer the nearest pose found when the tolerance is not met (GAIKPy only)

    def __post_init__(self) -> None:
        if self.closest and self.solver not in CLOSEST_SOLVERS:
            raise IKError(f"only {' and '.join(CLOSEST_SOLVERS)} answer the closest pose, not {self.solver}")


def build_solver(job: BatchJob, side: Side, rng: np.random.Generator) -> IKSolver:
    if job.solver == GAIKPY:
        return FastGAIKPySolver(side, rng, FastGAIKPyConfig(closest=job.closest))
    if job.solver == GAIKPY_PAPER:
        return GAIKPySolver(side, rng, GAIKPyConfig(not_reachable_mode=job.closest))
    return make_solver(job.solver, side, rng)


@dataclass(frozen=True)
class Answer:
    """A target's result, or the reason the solver refused it (trac-ik without an orientation, say)."""

    index: int
    result: IKResult | None
    refused: str | None = None


class _Solvers:
    """One solver per arm, built on first use and reseeded per target."""

    def __init__(self, job: BatchJob) -> None:
        self.job = job
        self._by_side: dict[Side, IKSolver] = {}

    def solve(self, index: int, target: IKTarget) -> Answer:
        rng = np.random.default_rng([self.job.seed, index])
        solver = self._by_side.get(target.side)
        if solver is None:
            solver = self._by_side[target.side] = build_solver(self.job, target.side, rng)
        if isinstance(solver, ChainSolver):
            solver.rng = rng
        try:
            return Answer(index, solver.solve(target, budget_s=self.job.budget_s, tolerance=self.job.tolerance))
        except IKError as error:
            return Answer(index, None, str(error))

    def close(self) -> None:
        for solver in self._by_side.values():
            solver.close()


_worker_solvers: _Solvers | None = None


def _start_worker(job: BatchJob) -> None:
    global _worker_solvers
    _worker_solvers = _Solvers(job)


def _solve_in_worker(item: tuple[int, IKTarget]) -> Answer:
    assert _worker_solvers is not None
    return _worker_solvers.solve(*item)


def solve_all(job: BatchJob, targets: Sequence[IKTarget], workers: int = 1) -> Iterator[Answer]:
    """Answers in the order of `targets`, as they come."""
    if workers < 1:
        raise IKError(f"workers must be >= 1, got {workers}")
    items = list(enumerate(targets))
    if workers == 1 or len(items) <= 1:
        solvers = _Solvers(job)
        try:
            for item in items:
                yield solvers.solve(*item)
        finally:
            solvers.close()
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(min(workers, len(items)), initializer=_start_worker, initargs=(job,)) as pool:
        yield from pool.imap(_solve_in_worker, items, chunksize=CHUNK_TARGETS)


@dataclass(frozen=True)
class BatchTiming:
    answers: list[Answer]
    wall_s: float

    @property
    def targets_per_s(self) -> float:
        return len(self.answers) / self.wall_s if self.wall_s > 0 else float("inf")


def timed_batch(
    job: BatchJob,
    targets: Sequence[IKTarget],
    workers: int,
    clock: Callable[[], float] = time.perf_counter,
    progress: Callable[[], None] | None = None,
) -> BatchTiming:
    """Every answer and the wall time of the whole batch (process start included)."""
    started = clock()
    answers = []
    for answer in solve_all(job, targets, workers):
        answers.append(answer)
        if progress is not None:
            progress()
    return BatchTiming(answers, clock() - started)
