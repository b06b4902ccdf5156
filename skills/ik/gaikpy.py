"""GAIKPy, the NICOL paper's hybrid genetic IK: a small GA whose best individuals are polished by SLSQP.

The algorithm and its defaults are the paper's (Kerzel et al. 2023; gaikpy 0.3.4.2): genomes are the active joint
angles drawn uniformly within the limits; population 8 with 3 elites; children by arithmetic crossover of two
parents, each the winner of a 3-round tournament; each gene mutates with probability 0.36 by U(-1, 1) rad; fitness
(1 - w) sqrt(position distance) + w orientation angle with w = 0.9; each generation the n best are refined by SLSQP
within the joint bounds (here: the n best not yet refined, since SLSQP from its own optimum is idle). Niching
runs independent evolutions in parallel processes, and the first to reach the accuracy goal stops the others.

What makes it fast here: the population's fitness comes from one batched forward-kinematics call (`ChainFK`), the
SLSQP refinement gets analytic gradients from the arm's Jacobian (`refine.py`), and every step stops as soon as
the tolerance is met. With `not_reachable_mode` a solve returns the closest pose found (and its distance) instead of
nothing, stopping once the best fitness has stalled.
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.pool
import multiprocessing.synchronize
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side
from nicol.skills.ik.base import IKError, IKResult, IKTarget, IKTolerance, WallClock, register_solver
from nicol.skills.ik.chain import ArmChain, ConfiguredSolver, Goal, SolveRequest
from nicol.skills.ik.refine import refine_slsqp

NAME = "gaikpy"  # the name GAIKPy answers to: its fast configuration (`gaikpy_fast.py`)
PAPER_NAME = "gaikpy-paper"  # this module: the paper's configuration, for its tables


@dataclass(frozen=True)
class GAIKPyConfig:
    """The paper's published defaults, except n of "the n best are refined each generation", which it leaves open.

    n defaults to the whole population: with refined individuals never refined twice that polishes each new child
    once. In a trial on 40 random reachable poses (1 s each) it solved all of them, where n = 1 or 2 left 1-3 stuck
    in a local optimum: the elites' children then rarely beat the polished elites before their own polish.
    """

    population: int = 8
    elites: int = 3
    mutation_rate: float = 0.36
    mutation_span_rad: float = 1.0  # a mutated gene moves by U(-span, span)
    tournament_rounds: int = 3
    orientation_weight: float = 0.9  # w in (1 - w) sqrt(distance) + w angle
    refined_best: int = 8
    slsqp_max_iterations: int = 100
    workers: int = 1  # niching: independent evolutions in this many processes (1: in this process, deterministic)
    not_reachable_mode: bool = False  # return the closest pose found when the tolerance cannot be met
    stall_generations: int = 30  # in not-reachable mode: stop after this many generations without improvement

    def __post_init__(self) -> None:
        if self.population < 2 or not 0 <= self.elites < self.population:
            raise IKError(f"GAIKPy needs a population >= 2 and 0 <= elites < population, got {self}")
        if not 0.0 <= self.mutation_rate <= 1.0 or not 0.0 <= self.orientation_weight <= 1.0:
            raise IKError("GAIKPy's mutation rate and orientation weight must lie in [0, 1]")
        if self.workers < 1 or self.refined_best < 0 or self.tournament_rounds < 1:
            raise IKError("GAIKPy needs workers >= 1, refined_best >= 0 and tournament_rounds >= 1")


@dataclass(frozen=True)
class _Outcome:
    joints_rad: FloatArray
    position_error_m: float
    orientation_error_rad: float
    reached: bool
    generations: int
    evaluations: int


def _fitness(config: GAIKPyConfig, goal: Goal, position_errors: FloatArray, angles: FloatArray) -> FloatArray:
    """The paper's fitness, lower is better; position-only goals use sqrt(distance) alone."""
    if not goal.full_pose:
        return np.sqrt(position_errors)
    weight = config.orientation_weight
    fitness: FloatArray = (1.0 - weight) * np.sqrt(position_errors) + weight * angles
    return fitness


def _tournament(rng: np.random.Generator, fitness: FloatArray, rounds: int) -> int:
    """Index of the fittest of `rounds` individuals drawn at random."""
    entrants = rng.integers(0, len(fitness), size=rounds)
    return int(entrants[np.argmin(fitness[entrants])])


def evolve(
    chain: ArmChain,
    goal: Goal,
    config: GAIKPyConfig,
    tolerance: IKTolerance,
    rng: np.random.Generator,
    deadline_s: float,
    clock: WallClock,
    seed_rad: FloatArray | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> _Outcome:
    """One evolution until the tolerance is met, the deadline passes, `should_stop()` or (closest mode) a stall."""
    population = chain.random_joints(rng, config.population)
    if seed_rad is not None:
        population[0] = chain.clip(seed_rad)
    polished = np.zeros(config.population, dtype=bool)  # already at SLSQP's local optimum: refining again is idle
    best_joints, best_errors, best_fitness = population[0].copy(), (math.inf, math.inf), math.inf
    generations = evaluations = stalled = 0
    while True:
        generations += 1
        position_errors, angles = goal.batch_errors(chain.batch.forward(population))
        evaluations += len(population)
        fitness = _fitness(config, goal, position_errors, angles)
        order = np.argsort(fitness, kind="stable")
        fresh = [int(index) for index in order if not polished[index]]
        for index in fresh[: config.refined_best]:
            joints, (position_error, angle), count = refine_slsqp(
                chain, goal, population[index], tolerance, config.slsqp_max_iterations, deadline_s, clock
            )
            evaluations += count
            population[index] = joints
            polished[index] = True
            position_errors[index], angles[index] = position_error, angle
            fitness[index] = _fitness(config, goal, np.array([position_error]), np.array([angle]))[0]
            if goal.meets(position_error, angle, tolerance):
                return _Outcome(joints, position_error, angle, True, generations, evaluations)
        order = np.argsort(fitness, kind="stable")
        leader = int(order[0])
        if goal.meets(float(position_errors[leader]), float(angles[leader]), tolerance):
            return _Outcome(
                population[leader],
                float(position_errors[leader]),
                float(angles[leader]),
                True,
                generations,
                evaluations,
            )
        if fitness[leader] < best_fitness - 1e-12:
            best_fitness, stalled = float(fitness[leader]), 0
            best_joints = population[leader].copy()
            best_errors = (float(position_errors[leader]), float(angles[leader]))
        else:
            stalled += 1
        out_of_time = clock() >= deadline_s or should_stop()
        if out_of_time or (config.not_reachable_mode and stalled >= config.stall_generations):
            return _Outcome(best_joints, best_errors[0], best_errors[1], False, generations, evaluations)
        children = [population[index].copy() for index in order[: config.elites]]
        polished = np.concatenate([polished[order[: config.elites]], np.zeros(config.population - config.elites, bool)])
        while len(children) < config.population:
            first = population[_tournament(rng, fitness, config.tournament_rounds)]
            second = population[_tournament(rng, fitness, config.tournament_rounds)]
            share = rng.uniform()
            child = share * first + (1.0 - share) * second
            mutate = rng.uniform(size=chain.dof) < config.mutation_rate
            child = child + mutate * rng.uniform(-config.mutation_span_rad, config.mutation_span_rad, size=chain.dof)
            children.append(chain.clip(child))
        population = np.array(children)


# --- niching: one evolution per process -------------------------------------------------------------------------

_worker_stop: multiprocessing.synchronize.Event | None = None
_worker_chains: dict[tuple[str, int], ArmChain] = {}


def _init_worker(stop: multiprocessing.synchronize.Event) -> None:
    global _worker_stop
    _worker_stop = stop


@dataclass(frozen=True)
class _Task:
    side: Side
    active_joints: int
    target: IKTarget
    config: GAIKPyConfig
    tolerance: IKTolerance
    seed: int
    budget_s: float
    seed_rad: FloatArray | None


def _run_task(task: _Task) -> _Outcome:
    key = (task.side, task.active_joints)
    chain = _worker_chains.get(key)
    if chain is None:
        chain = _worker_chains[key] = ArmChain(task.side, task.active_joints)
    stop = _worker_stop
    assert stop is not None
    deadline = time.perf_counter() + task.budget_s
    return evolve(
        chain,
        Goal(chain, task.target),
        task.config,
        task.tolerance,
        np.random.default_rng(task.seed),
        deadline,
        time.perf_counter,
        task.seed_rad,
        stop.is_set,
    )


class GAIKPySolver(ConfiguredSolver[GAIKPyConfig]):
    """GAIKPy for one arm. With `workers` > 1 a persistent process pool runs the niches; `close()` ends it."""

    name = PAPER_NAME
    config_type = GAIKPyConfig

    def _prepare(self) -> None:
        self._pool: multiprocessing.pool.Pool | None = None
        self._stop: multiprocessing.synchronize.Event | None = None

    @property
    def answers_closest(self) -> bool:
        return self.config.not_reachable_mode

    def _ensure_pool(self) -> tuple[multiprocessing.pool.Pool, multiprocessing.synchronize.Event]:
        if self._pool is None or self._stop is None:
            context = multiprocessing.get_context("spawn")
            self._stop = context.Event()
            self._pool = context.Pool(self.config.workers, initializer=_init_worker, initargs=(self._stop,))
            weakref.finalize(self, self._pool.terminate)
        return self._pool, self._stop

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def _search(self, request: SolveRequest) -> IKResult:
        target, goal, tolerance, seed_rad, budget_s = request
        seed = None if seed_rad is None else np.asarray(seed_rad, dtype=float)
        start = self.clock()
        if self.config.workers == 1:
            outcome = evolve(self.chain, goal, self.config, tolerance, self.rng, start + budget_s, self.clock, seed)
            niches = 1
        else:
            outcome = self._solve_niches(target, tolerance, budget_s, seed)
            niches = self.config.workers
        elapsed = self.clock() - start
        return self._result(outcome, elapsed, niches)

    def _solve_niches(
        self, target: IKTarget, tolerance: IKTolerance, budget_s: float, seed_rad: FloatArray | None
    ) -> _Outcome:
        pool, stop = self._ensure_pool()
        stop.clear()
        seeds = self.rng.integers(0, 2**63 - 1, size=self.config.workers)
        tasks = [
            _Task(
                self.side,
                self.chain.active_joints,
                target,
                self.config,
                tolerance,
                int(seed),
                budget_s,
                seed_rad if index == 0 else None,
            )
            for index, seed in enumerate(seeds)
        ]
        reached: _Outcome | None = None
        closest: _Outcome | None = None
        for outcome in pool.imap_unordered(_run_task, tasks):
            if outcome.reached:
                if reached is None:
                    reached = outcome
                    stop.set()  # the first niche at the goal stops the others
            elif closest is None or self._score(outcome) < self._score(closest):
                closest = outcome
        best = reached or closest
        assert best is not None
        return best

    def _score(self, outcome: _Outcome) -> float:
        """The paper's fitness of an outcome, to pick the closest of several unsuccessful niches."""
        weight = self.config.orientation_weight
        return (1.0 - weight) * math.sqrt(outcome.position_error_m) + weight * outcome.orientation_error_rad

    def _result(self, outcome: _Outcome, elapsed_s: float, niches: int) -> IKResult:
        keep = outcome.reached or self.config.not_reachable_mode
        return IKResult(
            joints_rad=outcome.joints_rad.copy() if keep else None,
            reached=outcome.reached,
            position_error_m=outcome.position_error_m,
            orientation_error_deg=math.degrees(outcome.orientation_error_rad),
            iterations=outcome.generations,
            time_s=elapsed_s,
            solver=PAPER_NAME,
            notes={"evaluations": float(outcome.evaluations), "niches": float(niches)},
        )


register_solver(PAPER_NAME, lambda side, rng, clock: GAIKPySolver(side, rng, clock=clock))
