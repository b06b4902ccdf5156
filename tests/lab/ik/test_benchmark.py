"""The IK benchmark's targets, its summary arithmetic and the reachability map."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nicol.hardware.model.grasp_rotations import PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.lab.ik.benchmark import (
    PAPER,
    ReachabilityMap,
    SolverRun,
    grasp_orientation_xyzw,
    grasp_targets,
    markdown_table,
    random_reachable_targets,
    render_map,
    summarise,
)
from nicol.skills.ik.base import IKResult


def test_grasp_targets_lie_on_the_right_half_at_the_objects_mid_height() -> None:
    targets = grasp_targets(50, np.random.default_rng(0))
    positions = np.array([target.position_m for target in targets])
    assert np.all((positions[:, 0] >= 0.0) & (positions[:, 0] <= 1.0))
    assert np.all((positions[:, 1] >= -1.0) & (positions[:, 1] <= 0.0))
    assert np.allclose(positions[:, 2], TABLE_TOP_Z_M + 0.07)
    rotation = Rotation.from_quat(targets[0].orientation_xyzw).as_matrix()
    np.testing.assert_allclose(rotation, PAPER_GRASP_ROTATION_RIGHT, atol=1e-12)
    left = Rotation.from_quat(grasp_orientation_xyzw("left")).as_matrix()
    np.testing.assert_allclose(left[:, 1], [1.0, 0.0, 0.0], atol=1e-12)  # fingers still point along +x


def test_random_reachable_targets_alternate_arms_above_the_table() -> None:
    targets = random_reachable_targets(6, np.random.default_rng(1))
    assert [target.side for target in targets] == ["right", "left"] * 3
    assert all(target.position_m[2] >= TABLE_TOP_Z_M for target in targets)


def result(reached: bool, position_error_m: float, time_s: float) -> IKResult:
    joints = np.zeros(8) if reached else None
    return IKResult(joints, reached, position_error_m, 1.0, 1, time_s, "x")


def test_success_counts_reachable_as_reached_by_any_solver() -> None:
    runs = [
        SolverRun("a", "grasp", PAPER, (result(True, 0.002, 0.01), result(False, 0.5, 1.0), result(False, 0.4, 1.0))),
        SolverRun("b", "grasp", PAPER, (result(True, 0.004, 0.03), result(True, 0.001, 0.02), result(False, 0.4, 1.0))),
    ]
    first, second = summarise(runs)
    assert first.reachable == second.reachable == 2
    assert first.success_pct == pytest.approx(100 / 3) and first.success_reachable_pct == pytest.approx(50.0)
    assert second.success_reachable_pct == pytest.approx(100.0)
    assert first.success_by_others_pct == pytest.approx(50.0)  # b reached targets 0 and 1; a only target 0
    assert second.success_by_others_pct == pytest.approx(100.0)  # a reached target 0 only
    assert first.position_error_mean_mm == pytest.approx(2.0)  # only answered targets
    assert second.time_median_ms == pytest.approx(25.0)  # over the two reachable targets
    table = markdown_table([first, second])
    assert "| grasp (2/3 reachable) | a | 33.3 | 50.0 | 50.0 |" in table


def test_map_shows_every_grid_cell() -> None:
    accepted = {count: np.eye(3, dtype=bool) for count in (6, 7, 8)}
    image = render_map(ReachabilityMap(np.linspace(0, 1, 3), np.linspace(-1, 0, 3), accepted), cell_px=10)
    assert image.size == (3 * (30 + 10) + 10, 30 + 18 + 20)
    assert image.getpixel((10 + 5, 28 + 5)) in {(40, 170, 60), (210, 60, 50)}


def test_unreachable_poses_lie_beyond_the_reach_and_are_answered_without_a_search() -> None:
    from nicol.lab.ik.benchmark import run_unreachable, unreachable_targets
    from nicol.skills.ik.base import STRICT
    from nicol.skills.ik.chain import arm_reach

    targets = unreachable_targets(40, np.random.default_rng(3))
    assert [target.side for target in targets[:2]] == ["right", "left"]
    for target in targets:
        distance_m = np.linalg.norm(np.asarray(target.position_m) - arm_reach(target.side).shoulder_m)
        assert 1.2 <= distance_m <= 1.6 and target.position_m[2] >= TABLE_TOP_Z_M
    run = run_unreachable("gaikpy", targets, STRICT, 1.0, 0)
    assert run.targets == run.not_reached == run.refused_at_once == 40
