"""The benchmark's measures: grasp errors through FK, transformation errors and out-of-fold predictions."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from nicol.lab.vision import dataset as dataset_module
from nicol.lab.vision import evaluate as evaluate_module
from nicol.lab.vision.dataset import Dataset, DatasetSpec, load_dataset, make_dataset
from nicol.lab.vision.evaluate import (
    SOLVE_TOLERANCE,
    GraspChecker,
    cross_validate,
    graspable_samples,
    grasps_through_solver,
    pose_noise_floor_mm,
    transformation_error,
)
from nicol.lab.vision.learn import TrainConfig
from nicol.lab.vision.scene import Randomisation, VisionScene
from nicol.skills.ik.base import IKSolver, IKTolerance


def test_a_grasp_through_ik_is_judged_against_the_true_position() -> None:
    checker = GraspChecker()
    predicted = np.array([[0.5, -0.3], [0.6, -0.5]])
    exact = grasps_through_solver(checker, "gaikpy", predicted, predicted, budget_s=1.0, seed=0)
    assert exact.solved == 2 and exact.accuracy_pct == 100.0
    assert exact.position_errors_mm.max() < 1.0 and exact.orientation_errors_deg.max() < 1.0
    off = grasps_through_solver(checker, "gaikpy", predicted, predicted + np.array([0.02, 0.0]), budget_s=1.0, seed=0)
    assert np.allclose(off.position_errors_mm, 20.0, atol=1.0) and off.accuracy_pct == 0.0


def test_transformation_error_in_mm() -> None:
    error = transformation_error(np.array([[0.0, 0.0], [0.003, 0.004], [0.0, 0.02]]), np.zeros((3, 2)))
    assert error.median_mm == pytest.approx(5.0)
    assert error.mean_mm == pytest.approx(25.0 / 3)
    assert error.within_10mm_pct == pytest.approx(200.0 / 3)


def test_cross_validation_predicts_every_sample_out_of_fold(tmp_path: Path) -> None:
    make_dataset(DatasetSpec(samples=12, seed=8, shard_size=12, solver="none"), tmp_path)
    data = load_dataset(tmp_path)
    cv = cross_validate(data, "mlp-xy", 3, TrainConfig(learning_rate=1e-3, max_epochs=3, seed=0))
    assert cv.predictions.shape == (12, 2)
    assert sorted(set(cv.fold_of_sample.tolist())) == [0, 1, 2]
    assert len(cv.epochs) == 3 and cv.train_seconds > 0


def test_a_grasp_the_tight_solve_misses_settles_for_the_papers_tolerance(
    monkeypatch: pytest.MonkeyPatch, scripted_solver: type[IKSolver]
) -> None:
    solver = scripted_solver(lambda target, tolerance: tolerance == IKTolerance())  # just past the tight reach
    monkeypatch.setattr(evaluate_module, "make_solver", lambda name, side, rng: solver)
    xy = np.array([[0.5, -0.3], [0.6, -0.5]])
    outcome = grasps_through_solver(GraspChecker(), "test-scripted", xy, xy, budget_s=0.1, seed=0)
    assert (outcome.solved, outcome.settled) == (2, 2)
    assert solver.asked == [SOLVE_TOLERANCE, IKTolerance()] * 2


def test_folds_trained_in_parallel_processes_predict_as_one_process_does(tmp_path: Path) -> None:
    make_dataset(DatasetSpec(samples=12, seed=8, shard_size=12, solver="none"), tmp_path)
    data = load_dataset(tmp_path)
    config = TrainConfig(learning_rate=1e-3, max_epochs=3, seed=0)
    alone = cross_validate(data, "mlp-xy", 3, config)
    parallel = cross_validate(data, "mlp-xy", 3, config, dataset_path=tmp_path, jobs=2)
    assert np.allclose(alone.predictions, parallel.predictions)
    assert np.array_equal(alone.fold_of_sample, parallel.fold_of_sample) and alone.epochs == parallel.epochs


def test_the_pose_noise_floor_is_zero_for_a_fixed_camera_and_millimetres_for_a_jittered_one() -> None:
    scene = VisionScene()
    try:
        fixed = pose_noise_floor_mm(scene, Randomisation.fixed_camera(), 50, seed=0)
        jittered = pose_noise_floor_mm(scene, Randomisation(), 200, seed=0)
    finally:
        scene.close()
    assert fixed.max() < 1e-6
    assert 0.5 < float(np.median(jittered)) < 5.0


def test_grasps_are_asked_only_where_the_arm_reaches_the_true_position(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scripted_solver: type[IKSolver]
) -> None:
    make_dataset(DatasetSpec(samples=12, seed=8, shard_size=12, solver="none"), tmp_path)
    data = load_dataset(tmp_path)
    near = scripted_solver(lambda target, tolerance: target.position_m[0] < 0.6)  # the arm reaches x < 0.6 m
    monkeypatch.setattr(dataset_module, "labelling_solver", lambda name, joints, rng: near)
    chosen = graspable_samples(data, 3, seed=0)
    assert len(chosen) == 3 and (data.table_xy_m[chosen, 0] < 0.6).all()
    order = np.random.default_rng(0).permutation(12)
    assert chosen.tolist() == [int(i) for i in order if data.table_xy_m[i, 0] < 0.6][:3]  # the seeded order kept
    labelled = _as_labelled(data)
    assert graspable_samples(labelled, 3, seed=0).tolist() == order[:3].tolist()  # labels: all reachable


def _as_labelled(data: Dataset) -> Dataset:
    """The same samples as if an IK solver had labelled them."""
    return dataclasses.replace(data, joints_rad=np.zeros((len(data), 8)))
