"""Every registered solver on the same small target set: reached, repeatable per seed, never past a joint limit."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import nicol.skills.ik  # registers the solvers
from nicol.lab.ik.benchmark import random_reachable_targets
from nicol.skills.ik.base import (
    PAPER,
    STRICT,
    IKError,
    IKSolver,
    IKTarget,
    IKTolerance,
    StepClock,
    make_solver,
    solver_names,
)
from nicol.skills.ik.chain import ArmChain, TargetRefusedError

ALL_SOLVERS = ["bio-ik", "gaikpy", "gaikpy-paper", "kdl", "placo", "pybullet", "trac-ik"]
# TRAC-IK restarts from its own random generator in two racing threads: its answers are not repeatable.
REPEATABLE = [name for name in ALL_SOLVERS if name != "trac-ik"]


def test_every_solver_is_registered_and_names_are_unique() -> None:
    assert solver_names() == ALL_SOLVERS
    with pytest.raises(IKError, match="unknown IK solver 'nope'"):
        make_solver("nope", "right", np.random.default_rng(0))


def fixed_targets() -> list[IKTarget]:
    return random_reachable_targets(4, np.random.default_rng(11))


def solve_all(name: str, seed: int, targets: list[IKTarget]) -> list[np.ndarray | None]:
    solvers = {side: make_solver(name, side, np.random.default_rng(seed)) for side in ("right", "left")}
    answers = []
    for target in targets:
        result = solvers[target.side].solve(target, budget_s=2.0, tolerance=PAPER)
        assert result.solver == name
        assert result.reached, f"{name} missed {target}: {result}"
        assert result.joints_rad is not None
        answers.append(result.joints_rad)
    for solver in solvers.values():
        solver.close()
    return answers


@pytest.mark.parametrize("name", ALL_SOLVERS)
def test_solver_reaches_the_fixed_targets_to_the_paper_criterion(name: str) -> None:
    targets = fixed_targets()
    chains = {side: ArmChain(side) for side in ("right", "left")}
    for target, joints in zip(targets, solve_all(name, 5, targets), strict=True):
        assert joints is not None
        position, rotation = chains[target.side].pose(joints)
        assert np.linalg.norm(position - np.array(target.position_m)) < 0.010
        goal = Rotation.from_quat(target.orientation_xyzw).as_matrix()
        assert np.degrees(Rotation.from_matrix(goal.T @ rotation).magnitude()) < 20.0


@pytest.mark.parametrize("name", REPEATABLE)
def test_same_seed_gives_the_same_answers(name: str) -> None:
    targets = fixed_targets()[:2]
    first, second = solve_all(name, 9, targets), solve_all(name, 9, targets)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", [name for name in ALL_SOLVERS if name != "pybullet"])
def test_strict_tolerance_is_met_when_reached(name: str) -> None:
    target = fixed_targets()[0]
    result = make_solver(name, target.side, np.random.default_rng(1)).solve(target, budget_s=2.0, tolerance=STRICT)
    assert result.reached
    assert result.position_error_m <= 1e-5
    assert np.radians(result.orientation_error_deg) <= 1e-5


@pytest.fixture(scope="module")
def right_solvers() -> Iterator[dict[str, IKSolver]]:
    solvers = {name: make_solver(name, "right", np.random.default_rng(2)) for name in ALL_SOLVERS}
    yield solvers
    for solver in solvers.values():
        solver.close()


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    x=st.floats(-0.6, 1.6),
    y=st.floats(-1.6, 1.0),
    z=st.floats(0.8, 2.2),
    quaternion=st.tuples(unit, unit, unit, unit).filter(lambda q: sum(v * v for v in q) > 0.01),
)
def test_limits_are_never_violated(
    right_solvers: dict[str, IKSolver], x: float, y: float, z: float, quaternion: tuple[float, float, float, float]
) -> None:
    chain = ArmChain("right")
    target = IKTarget("right", (x, y, z), quaternion)
    for name, solver in right_solvers.items():
        result = solver.solve(target, budget_s=0.01)
        if result.joints_rad is not None:
            assert np.all(result.joints_rad >= chain.lower_rad), name
            assert np.all(result.joints_rad <= chain.upper_rad), name


@pytest.mark.parametrize("name", ALL_SOLVERS)
def test_unreachable_target_fails_cleanly(name: str) -> None:
    far = IKTarget("right", (2.5, -2.0, 1.0), (0.0, 0.0, 0.0, 1.0))
    result = make_solver(name, "right", np.random.default_rng(0)).solve(far, budget_s=0.05)
    assert not result.reached
    assert result.joints_rad is None


@pytest.mark.parametrize("name", ALL_SOLVERS)
def test_target_under_the_table_is_refused(name: str) -> None:
    solver = make_solver(name, "right", np.random.default_rng(0))
    with pytest.raises(TargetRefusedError, match="under the table"):
        solver.solve(IKTarget("right", (0.5, -0.4, 0.70), (0.0, 0.0, 0.0, 1.0)), budget_s=0.05)


@pytest.mark.parametrize("name", [name for name in ALL_SOLVERS if name != "trac-ik"])
def test_position_only_goals(name: str) -> None:
    target = IKTarget("right", (0.55, -0.35, 1.0))
    result = make_solver(name, "right", np.random.default_rng(4)).solve(target, budget_s=2.0, tolerance=IKTolerance())
    assert result.reached
    assert result.position_error_m < 0.010


def test_trac_ik_asks_for_an_orientation() -> None:
    with pytest.raises(IKError, match="full poses only"):
        make_solver("trac-ik", "right", np.random.default_rng(0)).solve(IKTarget("right", (0.55, -0.35, 1.0)))


def test_a_solver_refuses_the_other_arm() -> None:
    with pytest.raises(IKError, match="right arm"):
        make_solver("kdl", "right", np.random.default_rng(0)).solve(IKTarget("left", (0.5, 0.3, 1.0)))


def test_package_registers_on_import() -> None:
    assert nicol.skills.ik.gaikpy.NAME in solver_names()


def test_solvers_with_resources_close_twice_safely() -> None:
    for name in ALL_SOLVERS:
        solver = make_solver(name, "left", np.random.default_rng(0))
        client = getattr(solver, "client", None)  # a solver's own physics client, where it has one
        solver.close()
        solver.close()
        assert client is None or not client.isConnected(), f"{name} kept its physics client"
        assert getattr(solver, "_pool", None) is None, f"{name} kept its worker processes"


@pytest.mark.parametrize("name", REPEATABLE)
def test_a_step_clock_makes_the_budget_a_count_of_search_steps(name: str) -> None:
    """Two solves of an unreachable target on a step clock search exactly as long, whatever the wall clock does.

    The target is behind the robot, where the joint limits keep the hand from, inside the reach sphere (a target
    beyond it would be answered without a search)."""
    far = IKTarget("right", (-0.5, -0.3, 1.0), (0.0, 0.0, 0.0, 1.0))
    steps = []
    for _ in range(2):
        clock = StepClock(0.001)
        result = make_solver(name, "right", np.random.default_rng(0), clock).solve(far, budget_s=0.04)
        assert not result.reached
        steps.append((result.iterations, clock()))
    assert steps[0] == steps[1]
    assert 0.04 <= steps[0][1] <= 0.2  # the budget was read on the step clock, and ended it


def test_a_step_clock_refuses_a_step_that_is_not_positive() -> None:
    with pytest.raises(IKError, match="step_s > 0"):
        StepClock(0.0)
