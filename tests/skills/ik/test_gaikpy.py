"""GAIKPy: the paper's defaults, early stop at the tolerance, not-reachable mode, niching across processes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.lab.ik.benchmark import grasp_target, random_reachable_targets
from nicol.skills.ik.base import STRICT, IKError, IKTarget, IKTolerance
from nicol.skills.ik.chain import ArmChain, Goal
from nicol.skills.ik.gaikpy import GAIKPyConfig, GAIKPySolver, _fitness, evolve

FAR = IKTarget("right", (1.9, -1.2, 1.1), (0.0, 0.0, 0.0, 1.0))


def test_defaults_are_the_papers() -> None:
    config = GAIKPyConfig()
    assert (config.population, config.elites, config.mutation_rate, config.tournament_rounds) == (8, 3, 0.36, 3)
    assert (config.mutation_span_rad, config.orientation_weight, config.workers) == (1.0, 0.9, 1)
    with pytest.raises(IKError):
        GAIKPyConfig(elites=8)
    with pytest.raises(IKError):
        GAIKPyConfig(workers=0)


def test_fitness_weighs_sqrt_distance_and_angle() -> None:
    chain = ArmChain("right")
    goal = Goal(chain, IKTarget("right", (0.5, -0.4, 1.0), (0.0, 0.0, 0.0, 1.0)))
    value = _fitness(GAIKPyConfig(), goal, np.array([0.04]), np.array([0.5]))
    assert value[0] == pytest.approx(0.1 * 0.2 + 0.9 * 0.5)
    position_only = Goal(chain, IKTarget("right", (0.5, -0.4, 1.0)))
    assert _fitness(GAIKPyConfig(), position_only, np.array([0.04]), np.array([0.5]))[0] == pytest.approx(0.2)


def test_stops_at_the_tolerance_not_beyond() -> None:
    target = grasp_target(0.55, -0.35)
    solver = GAIKPySolver("right", np.random.default_rng(0))
    loose = solver.solve(target, tolerance=IKTolerance(0.005, 5.0))
    strict = solver.solve(target, tolerance=STRICT)
    assert loose.reached and strict.reached
    assert strict.position_error_m <= 1e-5
    assert loose.notes["evaluations"] < strict.notes["evaluations"]


def test_not_reachable_mode_returns_the_closest_pose_and_its_distance() -> None:
    config = GAIKPyConfig(not_reachable_mode=True, stall_generations=5)
    frozen_clock = lambda: 0.0  # noqa: E731 - the budget never runs out: only the stall can end the solve
    result = GAIKPySolver("right", np.random.default_rng(0), config, clock=frozen_clock).solve(FAR, budget_s=2.0)
    assert not result.reached
    assert result.joints_rad is not None
    chain = ArmChain("right")
    position, _ = chain.pose(result.joints_rad)
    assert np.linalg.norm(position - np.array(FAR.position_m)) == pytest.approx(result.position_error_m)
    assert result.position_error_m > 0.3  # really out of reach
    assert result.time_s == 0.0 and result.iterations >= 6  # ended by the stall after at least 5 idle generations
    assert np.all(result.joints_rad >= chain.lower_rad) and np.all(result.joints_rad <= chain.upper_rad)


def test_unreachable_in_the_default_mode_answers_no_joints() -> None:
    result = GAIKPySolver("right", np.random.default_rng(0)).solve(FAR, budget_s=0.05)
    assert not result.reached and result.joints_rad is None
    assert math.isfinite(result.position_error_m)


def test_seed_joints_start_the_population() -> None:
    chain = ArmChain("right")
    joints = chain.random_joints(np.random.default_rng(4))
    position, rotation = chain.pose(joints)
    goal = Goal(chain, IKTarget("right", tuple(position), (0.0, 0.0, 0.0, 1.0)))
    goal.rotation = rotation
    outcome = evolve(
        chain, goal, GAIKPyConfig(), IKTolerance(), np.random.default_rng(0), math.inf, lambda: 0.0, joints
    )
    assert outcome.reached and outcome.generations == 1
    np.testing.assert_allclose(outcome.joints_rad, joints)


def test_fewer_active_joints_keep_the_rest_at_zero() -> None:
    solver = GAIKPySolver("right", np.random.default_rng(1), active_joints=6)
    result = solver.solve(IKTarget("right", (0.55, -0.35, 1.0)), budget_s=2.0)
    assert result.reached and result.joints_rad is not None
    assert np.all(result.joints_rad[6:] == 0.0)


def test_niching_in_two_processes_finds_a_solution() -> None:
    solver = GAIKPySolver("right", np.random.default_rng(3), GAIKPyConfig(workers=2))
    try:
        targets = [target for target in random_reachable_targets(4, np.random.default_rng(2)) if target.side == "right"]
        for target in targets:
            result = solver.solve(target, budget_s=5.0, tolerance=STRICT)
            assert result.reached and result.notes["niches"] == 2.0
            assert result.position_error_m <= 1e-5
        closest = GAIKPySolver(
            "right", np.random.default_rng(3), GAIKPyConfig(workers=2, not_reachable_mode=True, stall_generations=3)
        )
        try:
            far = closest.solve(FAR, budget_s=2.0)
            assert far.joints_rad is not None and not far.reached
        finally:
            closest.close()
    finally:
        solver.close()
