"""Many targets, one solver, every core it is given: answers in input order, the same for any number of workers.

Each target is solved with a generator seeded from (seed, its index), so an answer does not depend on which
worker took it or on what that worker solved before. One worker solves in this process; more run in spawned
processes, each building its solvers once.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.pool
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from nicol.hardware.model.parts import SIDES, Side
from nicol.skills.ik.base import IKError, IKResult, IKSolver, IKTarget, IKTolerance, make_solver
from nicol.skills.ik.chain import ChainSolver
from nicol.skills.ik.gaikpy import PAPER_NAME as GAIKPY_PAPER
from nicol.skills.ik.gaikpy import GAIKPyConfig, GAIKPySolver
from nicol.skills.ik.gaikpy_fast import NAME as GAIKPY
from nicol.skills.ik.gaikpy_fast import FastGAIKPyConfig, FastGAIKPySolver

CLOSEST_SOLVERS = (GAIKPY, GAIKPY_PAPER)
# fork starts a worker in a fraction of a second (spawn re-imports scipy, placo and the kernels: about 1.5 s each);
# callers start a BatchSolver before any thread of their own (a progress bar) so nothing is forked mid-lock.
START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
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

    def build_both(self) -> None:
        """Build both arms' solvers now (a worker's start), so the first targets do not pay for it."""
        for side in SIDES:
            if side not in self._by_side:
                self._by_side[side] = build_solver(self.job, side, np.random.default_rng(self.job.seed))


_worker_solvers: _Solvers | None = None
_worker_ready: threading.Barrier | None = None
READY_TIMEOUT_S = 120.0


def _start_worker(job: BatchJob, ready: threading.Barrier) -> None:
    global _worker_solvers, _worker_ready
    _worker_solvers = _Solvers(job)
    _worker_solvers.build_both()
    _worker_ready = ready


def _wait_ready(_: int) -> int:
    """Returns once every worker has started and built its solvers (each takes one of these at the same time)."""
    assert _worker_ready is not None
    with contextlib.suppress(threading.BrokenBarrierError):
        _worker_ready.wait(READY_TIMEOUT_S)
    return os.getpid()


def _solve_in_worker(item: tuple[int, IKTarget]) -> Answer:
    assert _worker_solvers is not None
    return _worker_solvers.solve(*item)


class BatchSolver:
    """Solves batches of targets with `workers` processes (1: in this process); a context manager.

    Entering starts the processes and waits until each has built its solvers, so a timed batch measures solving.
    Enter it before starting threads of your own (see `START_METHOD`).
    """

    def __init__(self, job: BatchJob, workers: int = 1) -> None:
        if workers < 1:
            raise IKError(f"workers must be >= 1, got {workers}")
        self.job = job
        self.workers = workers
        self._pool: multiprocessing.pool.Pool | None = None
        self._local: _Solvers | None = None

    def __enter__(self) -> BatchSolver:
        if self.workers == 1:
            self._local = _Solvers(self.job)
            self._local.build_both()
            return self
        context = multiprocessing.get_context(START_METHOD)
        ready = context.Barrier(self.workers)
        self._pool = context.Pool(self.workers, initializer=_start_worker, initargs=(self.job, ready))
        self._pool.map(_wait_ready, range(self.workers), chunksize=1)
        return self

    def __exit__(self, *_: object) -> None:
        if self._local is not None:
            self._local.close()
            self._local = None
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def solve(self, targets: Sequence[IKTarget]) -> Iterator[Answer]:
        """Answers in the order of `targets`, as they come."""
        items = list(enumerate(targets))
        if self._pool is not None:
            yield from self._pool.imap(_solve_in_worker, items, chunksize=CHUNK_TARGETS)
            return
        if self._local is None:
            raise IKError("a BatchSolver solves inside its `with` block")
        for item in items:
            yield self._local.solve(*item)


def solve_all(job: BatchJob, targets: Sequence[IKTarget], workers: int = 1) -> Iterator[Answer]:
    """Answers in the order of `targets`, as they come, with `workers` processes started for them."""
    with BatchSolver(job, max(1, min(workers, len(targets)))) as solver:
        yield from solver.solve(targets)


@dataclass(frozen=True)
class BatchTiming:
    answers: list[Answer]
    wall_s: float

    @property
    def targets_per_s(self) -> float:
        return len(self.answers) / self.wall_s if self.wall_s > 0 else float("inf")


def timed_batch(
    solver: BatchSolver,
    targets: Sequence[IKTarget],
    clock: Callable[[], float] = time.perf_counter,
    progress: Callable[[], None] | None = None,
) -> BatchTiming:
    """Every answer and the wall time of the batch on a started solver (process start not included)."""
    started = clock()
    answers = []
    for answer in solver.solve(targets):
        answers.append(answer)
        if progress is not None:
            progress()
    return BatchTiming(answers, clock() - started)
