"""The reach bound: a target beyond the arm's reach is answered at once, and no pose the arm can take is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nicol.hardware.model.parts import SIDES, Side
from nicol.skills import ik as ik  # registers the solvers
from nicol.skills.ik.base import PAPER, STRICT, IKTarget, IKTolerance, make_solver, solver_names
from nicol.skills.ik.chain import ArmChain, arm_reach
from nicol.skills.ik.reach import REACH_MARGIN_M, reach_bound


class CountingClock:
    """A budget clock that counts its readings: each is one search step (as `StepClock`)."""

    def __init__(self, step_s: float) -> None:
        self.step_s = step_s
        self.readings = 0

    def __call__(self) -> float:
        self.readings += 1
        return self.readings * self.step_s


def poses(side: Side, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions and rotations of `count` uniform random joint vectors within the limits."""
    chain = ArmChain(side)
    forward = chain.batch.forward(chain.random_joints(np.random.default_rng(seed), count))
    return forward[:, :3, 3], forward[:, :3, :3]


def target_from(side: Side, position: np.ndarray, rotation: np.ndarray | None) -> IKTarget:
    orientation = None if rotation is None else tuple(float(v) for v in Rotation.from_matrix(rotation).as_quat())
    return IKTarget(side, (float(position[0]), float(position[1]), float(position[2])), orientation)  # type: ignore[arg-type]


def far_target(side: Side, distance_m: float, with_orientation: bool = True) -> IKTarget:
    """A target `distance_m` from the shoulder, out to the front and above the table."""
    reach = arm_reach(side)
    direction = np.array([1.0, -0.4 if side == "right" else 0.4, 0.1])
    position = reach.shoulder_m + distance_m * direction / np.linalg.norm(direction)
    return target_from(side, position, np.eye(3) if with_orientation else None)


@pytest.mark.parametrize("side", SIDES)
def test_no_pose_the_arm_takes_is_refused_and_the_bound_is_tight(side: Side) -> None:
    """The farthest of many FK poses (the boundary of the workspace) are all inside both spheres, at the strictest
    tolerance; and the farthest comes within a few millimetres of the bound, so the bound refuses what it can."""
    reach = arm_reach(side)
    positions, rotations = poses(side, 40_000, seed=5)
    tool_distances = np.linalg.norm(positions - reach.shoulder_m, axis=1)
    wrists = positions + np.einsum("nij,j->ni", rotations, reach.wrist_in_tool_m)
    wrist_distances = np.linalg.norm(wrists - reach.shoulder_m, axis=1)
    assert tool_distances.max() <= reach.tool_reach_m and wrist_distances.max() <= reach.wrist_reach_m
    assert tool_distances.max() > reach.tool_reach_m - 0.01
    assert wrist_distances.max() > reach.wrist_reach_m - 0.01
    boundary = np.union1d(np.argsort(tool_distances)[-300:], np.argsort(wrist_distances)[-300:])
    tiny = IKTolerance(1e-9, 1e-9)
    for index in boundary:
        for rotation in (rotations[index], None):
            assert reach.out_of_reach(positions[index], rotation, tiny) is None, (index, tool_distances[index])


def test_the_bound_comes_from_the_chain_alike_for_both_arms_and_every_time() -> None:
    right, left = arm_reach("right"), arm_reach("left")
    again = reach_bound("right", ArmChain("right").kernel_arrays())
    assert again.tool_reach_m == right.tool_reach_m and np.array_equal(again.shoulder_m, right.shoulder_m)
    assert right.tool_reach_m == pytest.approx(left.tool_reach_m, abs=1e-9)  # the arms mirror each other
    assert right.shoulder_m[1] == pytest.approx(-left.shoulder_m[1])
    assert 0.8 < right.wrist_reach_m < right.tool_reach_m < 0.95


@pytest.mark.parametrize("name", solver_names())
def test_an_unreachable_pose_is_refused_without_a_search_step_and_says_why(name: str) -> None:
    clock = CountingClock(0.001)
    solver = make_solver(name, "right", np.random.default_rng(0), clock)
    try:
        result = solver.solve(far_target("right", 1.3), budget_s=1.0, tolerance=PAPER)
    finally:
        solver.close()
    assert clock.readings == 0 and result.iterations == 0 and result.time_s == 0.0
    assert not result.reached and result.joints_rad is None and result.solver == name
    reach_m = arm_reach("right").tool_reach_m
    assert result.out_of_reach == (
        f"the target is {1.3 - reach_m:.3f} m beyond the right arm's reach of {reach_m:.3f} m from its shoulder"
    )
    assert result.position_error_m == pytest.approx(1.3 - reach_m)


def test_a_pose_the_wrist_cannot_point_to_is_refused_with_its_reason() -> None:
    """Within the tool's reach, but the tool turned back toward the shoulder: the wrist would be past its reach."""
    reach = arm_reach("left")
    direction = np.array([0.8, 0.5, 0.2]) / np.linalg.norm([0.8, 0.5, 0.2])
    position = reach.shoulder_m + (reach.tool_reach_m - 0.03) * direction
    lever = reach.wrist_in_tool_m / np.linalg.norm(reach.wrist_in_tool_m)
    rotation, _ = Rotation.align_vectors([direction], [lever])  # the wrist point straight out past the tool
    clock = CountingClock(0.001)
    solver = make_solver("gaikpy", "left", np.random.default_rng(0), clock)
    result = solver.solve(target_from("left", position, rotation.as_matrix()), budget_s=1.0, tolerance=STRICT)
    assert clock.readings == 0 and not result.reached and result.joints_rad is None
    assert result.out_of_reach is not None and result.out_of_reach.startswith("at this orientation the left wrist")
    assert result.position_error_m == 0.0 and math.isinf(result.orientation_error_deg)
    # Position only, the same point is within reach: searched for, and reached.
    searched = solver.solve(target_from("left", position, None), budget_s=1.0, tolerance=STRICT)
    assert searched.out_of_reach is None and searched.reached and clock.readings > 0


def test_the_tolerance_widens_the_reach() -> None:
    """A point 5 mm past the reach is refused at 1e-5 but not at 10 mm: a pose 10 mm off may still be reached."""
    reach = arm_reach("right")
    target = far_target("right", reach.tool_reach_m + REACH_MARGIN_M + 0.005, with_orientation=False)
    position = np.asarray(target.position_m)
    assert reach.out_of_reach(position, None, STRICT) is not None
    assert reach.out_of_reach(position, None, PAPER) is None
    rotation = Rotation.from_quat(far_target("right", 0.8).orientation_xyzw).as_matrix()  # type: ignore[arg-type]
    wrist_far = reach.shoulder_m + (reach.wrist_reach_m + REACH_MARGIN_M + 0.005) * np.array([1.0, 0.0, 0.0])
    position = wrist_far - rotation @ reach.wrist_in_tool_m
    assert reach.out_of_reach(position, rotation, STRICT) is not None
    assert reach.out_of_reach(position, rotation, IKTolerance(1e-5, 5.0)) is None  # a 5 deg turn moves it 7 mm


def test_a_solver_asked_for_the_closest_pose_still_searches() -> None:
    from nicol.skills.ik.gaikpy_fast import FastGAIKPyConfig, FastGAIKPySolver

    clock = CountingClock(0.001)
    solver = FastGAIKPySolver("right", np.random.default_rng(0), FastGAIKPyConfig(closest=True), clock)
    result = solver.solve(far_target("right", 1.3), budget_s=1.0, tolerance=PAPER)
    assert result.out_of_reach is None and result.joints_rad is not None and clock.readings > 0
    assert result.position_error_m >= 1.3 - arm_reach("right").tool_reach_m - 1e-9
