"""`bio-ik`: a memetic evolutionary solver after BIO-IK's `bio2_memetic` (Starke et al., IROS 2017 / ICRA 2018).

The shape of BIO-IK's second evolution: a few species evolve side by side, each keeping a tiny parent population
(2) and breeding many children (16) per generation. A child mixes two parents by a random share, extrapolates its
lineage's last improvement (BIO-IK's "gradient" memory of the genes) and mutates with a scale that shrinks with the
parent's error, within the joint limits. The memetic part: the best children of each generation take a few local
gradient steps (damped least squares on the pose error, BIO-IK's "memetic" local optimisation) before selection.
Species that stall while another leads are wiped out and re-seeded at random. Fitness is BIO-IK's pose goal:
squared position distance plus (0.5 x orientation angle)^2. Not BIO-IK's code: a re-creation of its strategy on the
project's batched FK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.skills.ik.base import IKResult, register_solver, result_from_errors
from nicol.skills.ik.chain import ConfiguredSolver, Goal, SolveRequest
from nicol.skills.ik.kdl import twist_to_goal

NAME = "bio-ik"


@dataclass(frozen=True)
class BioIKConfig:
    species: int = 2
    parents: int = 2
    children: int = 16
    memetic_children: int = 2  # best children that get local gradient steps each generation
    gradient_steps: int = 4
    damping: float = 0.01  # of the damped least-squares step
    rotation_scale: float = 0.5  # BIO-IK's weight of the orientation angle against metres
    wipeout_generations: int = 8


@dataclass
class _Species:
    genes: FloatArray  # (parents, dof)
    momentum: FloatArray  # (parents, dof): last change of each lineage
    fitness: FloatArray  # (parents,)
    stalled: int = 0


class BioIKSolver(ConfiguredSolver[BioIKConfig]):
    """The memetic evolution for one arm; deterministic for the same `rng` seed (budget aside)."""

    name = NAME
    config_type = BioIKConfig

    def _prepare(self) -> None:
        self._span = self.chain.upper_rad - self.chain.lower_rad

    def _fitness(self, position_errors: FloatArray, angles: FloatArray) -> FloatArray:
        fitness: FloatArray = position_errors**2 + (self.config.rotation_scale * angles) ** 2
        return fitness

    def _evaluate(self, goal: Goal, genes: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        position_errors, angles = goal.batch_errors(self.chain.batch.forward(genes))
        return self._fitness(position_errors, angles), position_errors, angles

    def _new_species(self, goal: Goal, seed_rad: FloatArray | None = None) -> _Species:
        genes = self.chain.random_joints(self.rng, self.config.parents)
        if seed_rad is not None:
            genes[0] = self.chain.clip(seed_rad)
        fitness, _, _ = self._evaluate(goal, genes)
        return _Species(genes, np.zeros_like(genes), fitness)

    def _gradient_steps(self, goal: Goal, joints: FloatArray) -> FloatArray:
        rows = slice(0, 6) if goal.full_pose else slice(0, 3)
        damping2 = self.config.damping**2
        for _ in range(self.config.gradient_steps):
            position, rotation, jacobian = self.chain.pose_and_jacobian(joints)
            error = twist_to_goal(goal, position, rotation)[rows]
            jac = jacobian[rows]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping2 * np.eye(len(error)), error)
            joints = self.chain.clip(joints + step)
        return joints

    def _breed(self, species: _Species) -> tuple[FloatArray, FloatArray]:
        config = self.config
        count, dof = config.children, self.chain.dof
        first = self.rng.integers(0, config.parents, size=count)
        second = self.rng.integers(0, config.parents, size=count)
        share = self.rng.uniform(size=(count, 1))
        genes = share * species.genes[first] + (1.0 - share) * species.genes[second]
        genes += self.rng.uniform(size=(count, 1)) * species.momentum[first]
        # Mutation shrinks as the parent nears the goal (its error ~ metres, so sqrt gives a length scale).
        scale = np.minimum(1.0, np.sqrt(species.fitness[first]))[:, None] * 0.25 * self._span
        genes += self.rng.standard_normal((count, dof)) * scale
        clipped = self.chain.clip(genes)
        return clipped, clipped - species.genes[first]

    def _search(self, request: SolveRequest) -> IKResult:
        _, goal, tolerance, seed_rad, budget_s = request
        config = self.config
        start_time = self.clock()
        seed = None if seed_rad is None else np.asarray(seed_rad, dtype=float)
        population = [self._new_species(goal, seed if index == 0 else None) for index in range(config.species)]
        generations = 0
        best_joints, best_errors, best_fitness = population[0].genes[0].copy(), (math.inf, math.inf), math.inf
        while True:
            generations += 1
            for species in population:
                children, change = self._breed(species)
                fitness, _, _ = self._evaluate(goal, children)
                for index in np.argsort(fitness, kind="stable")[: config.memetic_children]:
                    polished = self._gradient_steps(goal, children[index])
                    change[index] += polished - children[index]
                    children[index] = polished
                fitness, position_errors, angles = self._evaluate(goal, children)
                leader = int(np.argmin(fitness))
                if fitness[leader] < best_fitness:
                    best_fitness = float(fitness[leader])
                    best_joints = children[leader].copy()
                    best_errors = (float(position_errors[leader]), float(angles[leader]))
                if goal.meets(*best_errors, tolerance):
                    return self._result(best_joints, best_errors, True, generations, start_time)
                pool_genes = np.concatenate([species.genes, children])
                pool_momentum = np.concatenate([species.momentum, change])
                pool_fitness = np.concatenate([species.fitness, fitness])
                keep = np.argsort(pool_fitness, kind="stable")[: config.parents]
                improved = pool_fitness[keep[0]] < species.fitness.min() - 1e-15
                species.genes, species.momentum, species.fitness = (
                    pool_genes[keep],
                    pool_momentum[keep],
                    pool_fitness[keep],
                )
                species.stalled = 0 if improved else species.stalled + 1
            if self.clock() - start_time >= budget_s:
                return self._result(None, best_errors, False, generations, start_time)
            leading = min(range(config.species), key=lambda index: float(population[index].fitness.min()))
            for index, species in enumerate(population):
                if index != leading and species.stalled >= config.wipeout_generations:
                    population[index] = self._new_species(goal)

    def _result(
        self, joints: FloatArray | None, errors: tuple[float, float], reached: bool, generations: int, start: float
    ) -> IKResult:
        return result_from_errors(joints, reached, errors, generations, self.clock() - start, NAME)


register_solver(NAME, lambda side, rng, clock: BioIKSolver(side, rng, clock=clock))
