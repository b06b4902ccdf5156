"""GAIKPy's fast configuration, the default `gaikpy`: the paper's hybrid of a genetic search and local refinement,
with the refinement made cheap.

As in the paper, a population of joint vectors evolves (elites kept, children by arithmetic crossover of two
tournament winners, genes mutated by U(-span, span) rad) and every new individual is polished by a local solver
before it competes. What differs is the polish: damped least squares on the analytic Jacobian, compiled
(`dls.py`), instead of SLSQP, so one refinement costs tens of microseconds, and a solve stops at the first
individual that meets the tolerance. The caller's seed (the arm's current joints) is the first individual, so a
goal near where the arm is (a path's next waypoint) is solved in a few steps. Each generation also brings in
random immigrants, which keep the search from circling one local minimum. The paper's own configuration stays
available as `gaikpy-paper` (`gaikpy.py`).

Deterministic for a generator seed and target, budgets aside: the deadline is checked between generations only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.skills.ik import dls
from nicol.skills.ik.base import IKError, IKResult, IKTolerance, register_solver
from nicol.skills.ik.chain import ConfiguredSolver, Goal, SolveRequest
from nicol.skills.ik.gaikpy import NAME as NAME


@dataclass(frozen=True)
class FastGAIKPyConfig:
    """The fast configuration; `closest` returns the nearest pose found when the tolerance cannot be met."""

    population: int = 8
    elites: int = 2
    immigrants: int = 2  # uniform random individuals in each new generation
    mutation_rate: float = 0.36
    mutation_span_rad: float = 0.5
    tournament_rounds: int = 3
    orientation_weight: float = 0.9  # the paper's fitness: (1 - w) sqrt(distance) + w angle
    refine_iterations: int = 60
    closest: bool = False
    stall_generations: int = 12  # in closest mode: stop after this many generations without improvement

    def __post_init__(self) -> None:
        if self.population < 2 or not 0 <= self.elites < self.population:
            raise IKError(f"GAIKPy needs a population >= 2 and 0 <= elites < population, got {self}")
        if not 0 <= self.immigrants <= self.population - self.elites:
            raise IKError("GAIKPy's immigrants must fit beside the elites in the population")
        if not 0.0 <= self.mutation_rate <= 1.0 or not 0.0 <= self.orientation_weight <= 1.0:
            raise IKError("GAIKPy's mutation rate and orientation weight must lie in [0, 1]")
        if self.refine_iterations < 1 or self.tournament_rounds < 1 or self.stall_generations < 1:
            raise IKError("GAIKPy needs refine_iterations, tournament_rounds and stall_generations >= 1")


class FastGAIKPySolver(ConfiguredSolver[FastGAIKPyConfig]):
    """The fast GAIKPy for one arm, in this process (batches use processes: `batch.py`)."""

    name = NAME
    config_type = FastGAIKPyConfig

    def _prepare(self) -> None:
        dls.warm_up(self.chain)

    @property
    def answers_closest(self) -> bool:
        return self.config.closest

    def _fitness(self, errors: FloatArray, full_pose: bool) -> FloatArray:
        if not full_pose:
            return np.sqrt(errors[:, 0])
        weight = self.config.orientation_weight
        fitness: FloatArray = (1.0 - weight) * np.sqrt(errors[:, 0]) + weight * errors[:, 1]
        return fitness

    def _children(self, population: FloatArray, fitness: FloatArray) -> FloatArray:
        """The next generation: elites, children of tournament winners, then random immigrants."""
        config, rng, chain = self.config, self.rng, self.chain
        order = np.argsort(fitness, kind="stable")
        bred = config.population - config.elites - config.immigrants
        entrants = rng.integers(0, len(fitness), size=(bred, 2, config.tournament_rounds))
        winners = np.take_along_axis(entrants, np.argmin(fitness[entrants], axis=2)[..., None], axis=2)[..., 0]
        share = rng.uniform(size=(bred, 1))
        children = share * population[winners[:, 0]] + (1.0 - share) * population[winners[:, 1]]
        mutate = rng.uniform(size=children.shape) < config.mutation_rate
        children += mutate * rng.uniform(-config.mutation_span_rad, config.mutation_span_rad, size=children.shape)
        immigrants = chain.random_joints(rng, config.immigrants)
        return np.ascontiguousarray(np.vstack([population[order[: config.elites]], chain.clip(children), immigrants]))

    def _search(self, request: SolveRequest) -> IKResult:
        _, goal, tolerance, seed_rad, budget_s = request
        config, chain = self.config, self.chain
        start = self.clock()
        deadline = start + budget_s
        position, rotation, full_pose = dls.goal_arrays(goal)
        aim_position_m, aim_angle_rad = dls.aim(tolerance)
        arrays = chain.kernel_arrays()
        population = np.ascontiguousarray(chain.random_joints(self.rng, config.population))
        if seed_rad is not None:
            population[0] = chain.clip(np.asarray(seed_rad, dtype=float))
        todo = np.ones(config.population, dtype=bool)
        errors = np.full((config.population, 2), math.inf)
        best_joints, best_fitness = population[0].copy(), math.inf
        generations = iterations = stalled = 0
        while True:
            generations += 1
            found, used = dls.refine_population(
                population,
                arrays,
                chain.lower_rad,
                chain.upper_rad,
                position,
                rotation,
                full_pose,
                aim_position_m,
                aim_angle_rad,
                config.refine_iterations,
                todo,
                errors,
            )
            iterations += int(used)
            if found >= 0:
                return self._result(goal, population[found], generations, iterations, start)
            fitness = self._fitness(errors, full_pose)
            leader = int(np.argmin(fitness))
            if fitness[leader] < best_fitness - 1e-12:
                best_fitness, stalled = float(fitness[leader]), 0
                best_joints = population[leader].copy()
            else:
                stalled += 1
            if self.clock() >= deadline or (config.closest and stalled >= config.stall_generations):
                return self._result(goal, best_joints, generations, iterations, start, tolerance)
            population = self._children(population, fitness)
            errors[: config.elites] = errors[np.argsort(fitness, kind="stable")[: config.elites]]
            todo[:] = True
            todo[: config.elites] = False

    def _result(
        self,
        goal: Goal,
        joints_rad: FloatArray,
        generations: int,
        iterations: int,
        start_s: float,
        missed: IKTolerance | None = None,
    ) -> IKResult:
        """The answer, its errors measured again on the chain's forward kinematics (joints clipped to the limits)."""
        joints = self.chain.clip(joints_rad)
        position_error, angle = goal.errors(*self.chain.pose(joints))
        reached = missed is None or goal.meets(position_error, angle, missed)
        keep = reached or self.config.closest
        return IKResult(
            joints_rad=joints.copy() if keep else None,
            reached=reached,
            position_error_m=position_error,
            orientation_error_deg=math.degrees(angle),
            iterations=generations,
            time_s=self.clock() - start_s,
            solver=NAME,
            notes={"refine_iterations": float(iterations)},
        )


register_solver(NAME, lambda side, rng, clock: FastGAIKPySolver(side, rng, clock=clock))
