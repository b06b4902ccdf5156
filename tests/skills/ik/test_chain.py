"""The solvers' arm chain against placo's model: poses, Jacobians, limits and refused targets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import SIDES, Side
from nicol.skills.ik.base import STRICT, IKError, IKTarget, IKTolerance
from nicol.skills.ik.chain import (
    ArmChain,
    Goal,
    RestartSearch,
    TargetRefusedError,
    check_target,
    rotation_angle_rad,
    solve_goal,
    unit_quaternion,
)


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    return Kinematics()


@pytest.mark.parametrize("side", SIDES)
def test_pose_and_jacobian_equal_placo(side: Side, kinematics: Kinematics) -> None:
    chain = ArmChain(side)
    rng = np.random.default_rng(3)
    for _ in range(3):
        joints = chain.random_joints(rng)
        position, rotation, jacobian = chain.pose_and_jacobian(joints)
        kinematics.set_arm(side, list(joints))
        expected = kinematics.frame_pose(chain.tool_frame)
        np.testing.assert_allclose(position, expected[:3, 3], atol=1e-12)
        np.testing.assert_allclose(rotation, expected[:3, :3], atol=1e-12)
        np.testing.assert_allclose(jacobian, kinematics.jacobian(chain.tool_frame, chain.joint_names), atol=1e-12)
        batch = chain.batch.forward(joints)
        np.testing.assert_allclose(batch[:3, 3], position, atol=1e-12)


def test_fewer_active_joints_hold_the_rest_at_zero() -> None:
    chain = ArmChain("right", active_joints=6)
    joints = chain.random_joints(np.random.default_rng(0), 5)
    assert np.all(joints[:, 6:] == 0.0)
    assert np.all(chain.clip(np.full(8, 0.5))[6:] == 0.0)
    with pytest.raises(IKError, match="active_joints"):
        ArmChain("right", active_joints=9)


def test_small_rotation_angles_keep_their_precision() -> None:
    angle = 3e-7
    relative = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(angle), -np.sin(angle)], [0.0, np.sin(angle), np.cos(angle)]])
    assert rotation_angle_rad(relative) == pytest.approx(angle, rel=1e-6)
    assert rotation_angle_rad(np.diag([1.0, -1.0, -1.0])) == pytest.approx(np.pi)


def test_a_target_under_the_table_is_refused() -> None:
    chain = ArmChain("right")
    with pytest.raises(TargetRefusedError, match="under the table"):
        Goal(chain, IKTarget("right", (0.5, -0.3, 0.75), (0.0, 0.0, 0.0, 1.0)))


@pytest.mark.parametrize(
    ("position", "orientation", "message"),
    [
        ((0.5, float("nan"), 1.0), None, "finite"),
        ((0.5, -0.3, 1.0), (0.0, 0.0, 0.0, 0.0), "non-zero quaternion"),
    ],
)
def test_malformed_targets_are_refused(
    position: tuple[float, float, float], orientation: tuple[float, float, float, float] | None, message: str
) -> None:
    with pytest.raises(TargetRefusedError, match=message):
        check_target(ArmChain("right"), IKTarget("right", position, orientation))


def test_a_restart_search_reports_the_closest_try_when_the_budget_ends() -> None:
    chain = ArmChain("right")
    goal = Goal(chain, IKTarget("right", (2.5, -2.0, 1.0)))  # far out of reach
    ticks = iter(range(100))  # every look at the clock is one second later
    search = RestartSearch("test", chain, goal, IKTolerance(), lambda: float(next(ticks)), budget_s=3.0)
    starts: list[np.ndarray] = []

    def attempt(start_rad: np.ndarray) -> tuple[np.ndarray, int]:
        starts.append(start_rad.copy())
        return start_rad, 2

    result = search.run(np.zeros(8), attempt, np.random.default_rng(0))
    assert not result.reached and result.joints_rad is None and result.solver == "test"
    assert len(starts) == 3 and np.array_equal(starts[0], np.zeros(8))  # the given start, then random restarts
    assert result.position_error_m == min(goal.errors(*chain.pose(start))[0] for start in starts)
    assert result.iterations == 6 and result.notes == {"attempts": 3.0} and result.time_s == 4.0


def test_a_solve_for_the_other_arm_is_refused_and_the_tolerance_defaults() -> None:
    chain = ArmChain("left")
    with pytest.raises(IKError, match="this solver is for the left arm, the target is for the right arm"):
        solve_goal(chain, IKTarget("right", (0.5, -0.3, 1.0)), None)
    _, tolerance = solve_goal(chain, IKTarget("left", (0.5, 0.3, 1.0)), None)
    assert tolerance == STRICT  # TRAC-IK's 1e-5 m, 1e-5 rad: precise unless told otherwise


def test_extreme_values_are_refused_or_scaled_without_overflow() -> None:
    chain = ArmChain("right")
    with pytest.raises(TargetRefusedError, match="a unit mistake"):
        check_target(chain, IKTarget("right", (1e308, 1e308, 1e308)))
    with pytest.raises(TargetRefusedError, match="a unit mistake"):
        check_target(chain, IKTarget("right", (500.0, -300.0, 1000.0)))  # millimetres
    with pytest.raises(TargetRefusedError, match="non-zero quaternion"):
        check_target(chain, IKTarget("right", (0.5, -0.3, 1.0), (1e-200, 0.0, 0.0, 0.0)))
    huge = IKTarget("right", (0.5, -0.3, 1.0), (1e308, 1e308, 0.0, 0.0))
    check_target(chain, huge)
    np.testing.assert_allclose(unit_quaternion((1e308, 1e308, 0.0, 0.0)), [2**-0.5, 2**-0.5, 0.0, 0.0])
    np.testing.assert_allclose(Goal(chain, huge).rotation, Rotation.from_quat([1, 1, 0, 0]).as_matrix(), atol=1e-12)
