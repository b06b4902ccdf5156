"""The fast GAIKPy (the default `gaikpy`) and its compiled damped least squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nicol.lab.ik.benchmark import random_reachable_targets
from nicol.skills.ik import dls
from nicol.skills.ik.base import STRICT, IKError, IKTarget
from nicol.skills.ik.chain import ArmChain, Goal
from nicol.skills.ik.gaikpy_fast import FastGAIKPyConfig, FastGAIKPySolver

FAR = IKTarget("right", (1.9, -1.2, 1.1), (0.0, 0.0, 0.0, 1.0))


def target_at(chain: ArmChain, joints: np.ndarray) -> IKTarget:
    position, rotation = chain.pose(joints)
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return IKTarget(chain.side, (position[0], position[1], position[2]), (x, y, z, w))


@pytest.mark.parametrize("side", ["right", "left"])
def test_compiled_kinematics_agree_with_the_chain(side: str) -> None:
    chain = ArmChain("right" if side == "right" else "left")
    pose, jacobian = np.empty((4, 3)), np.zeros((6, 8))
    for joints in chain.random_joints(np.random.default_rng(0), 20):
        dls._forward(joints, chain.kernel_arrays(), pose, jacobian, True)
        position, rotation, expected = chain.pose_and_jacobian(joints)
        np.testing.assert_allclose(pose[0], position, atol=1e-12)
        np.testing.assert_allclose(pose[1:], rotation, atol=1e-12)
        np.testing.assert_allclose(jacobian, expected, atol=1e-12)


def test_reaches_random_poses_at_the_strict_tolerance_within_the_limits() -> None:
    solvers = {side: FastGAIKPySolver(side, np.random.default_rng(0)) for side in ("right", "left")}
    chains = {side: ArmChain(side) for side in ("right", "left")}
    for target in random_reachable_targets(30, np.random.default_rng(3)):
        result = solvers[target.side].solve(target, budget_s=2.0)  # the default tolerance is the strict one
        assert result.reached and result.joints_rad is not None
        assert result.position_error_m <= 1e-5 and np.radians(result.orientation_error_deg) <= 1e-5
        chain = chains[target.side]
        assert np.all(result.joints_rad >= chain.lower_rad) and np.all(result.joints_rad <= chain.upper_rad)
        position, _ = chain.pose(result.joints_rad)
        assert np.linalg.norm(position - np.array(target.position_m)) == pytest.approx(result.position_error_m)


def test_a_seed_near_the_answer_is_solved_in_one_generation() -> None:
    chain = ArmChain("right")
    joints = chain.random_joints(np.random.default_rng(4))
    target = target_at(chain, joints)
    result = FastGAIKPySolver("right", np.random.default_rng(0)).solve(target, seed_rad=joints + 0.01, tolerance=STRICT)
    assert result.reached and result.iterations == 1
    assert result.notes["refine_iterations"] <= 6


def test_same_generator_seed_same_answer() -> None:
    target = random_reachable_targets(1, np.random.default_rng(8))[0]
    first = FastGAIKPySolver("right", np.random.default_rng(5)).solve(target)
    second = FastGAIKPySolver("right", np.random.default_rng(5)).solve(target)
    assert first.joints_rad is not None and second.joints_rad is not None
    np.testing.assert_array_equal(first.joints_rad, second.joints_rad)


def test_unreachable_answers_nothing_and_closest_answers_the_nearest_pose() -> None:
    missed = FastGAIKPySolver("right", np.random.default_rng(0)).solve(FAR, budget_s=0.05)
    assert not missed.reached and missed.joints_rad is None and missed.position_error_m > 0.3
    frozen_clock = lambda: 0.0  # noqa: E731 - the budget never runs out: only the stall can end the solve
    config = FastGAIKPyConfig(closest=True, stall_generations=4)
    closest = FastGAIKPySolver("right", np.random.default_rng(0), config, clock=frozen_clock).solve(FAR, budget_s=1.0)
    assert not closest.reached and closest.joints_rad is not None and closest.iterations >= 5
    chain = ArmChain("right")
    position, _ = chain.pose(closest.joints_rad)
    assert np.linalg.norm(position - np.array(FAR.position_m)) == pytest.approx(closest.position_error_m)
    assert closest.position_error_m > 0.3  # really out of reach
    assert np.all(closest.joints_rad >= chain.lower_rad) and np.all(closest.joints_rad <= chain.upper_rad)


def test_position_only_goal() -> None:
    result = FastGAIKPySolver("right", np.random.default_rng(1)).solve(IKTarget("right", (0.55, -0.35, 1.0)))
    assert result.reached and result.position_error_m <= 1e-5 and result.orientation_error_deg == 0.0


def test_an_answer_on_a_joint_limit_is_found() -> None:
    chain = ArmChain("left")
    joints = chain.random_joints(np.random.default_rng(6))
    joints[1], joints[3] = chain.upper_rad[1], chain.lower_rad[3]
    target = target_at(chain, joints)
    start = chain.clip(joints + np.array([0.05, -0.05, 0.05, 0.05, -0.05, 0.05, -0.05, 0.05]))
    found, (position_error, angle), _ = dls.refine_dls(chain, Goal(chain, target), start, STRICT, 100)
    assert position_error <= 1e-5 and angle <= 1e-5
    assert np.all(found >= chain.lower_rad) and np.all(found <= chain.upper_rad)


def test_config_is_checked() -> None:
    with pytest.raises(IKError):
        FastGAIKPyConfig(elites=8)
    with pytest.raises(IKError):
        FastGAIKPyConfig(immigrants=7)
    with pytest.raises(IKError):
        FastGAIKPyConfig(refine_iterations=0)
