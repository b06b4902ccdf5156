"""The paper's three tables, measured: k-fold cross-validation of the three pipelines, then grasps through IK + FK.

For each pipeline every sample is predicted by the fold model that did not see it. The x, y pipelines' predictions
become grasp targets for every registered IK solver (1 s each, as in the paper); each solution (or the end-to-end
CNN's joints directly) goes through NICOL's forward kinematics, and the reached tool pose is compared with the
grasp pose at the object's true position. The solvers are asked for 1 mm / 1 deg (`SOLVE_TOLERANCE`) and, when
they cannot meet it (a predicted position just past the edge of the reach), for the paper's 10 mm / 20 deg with a
second budget, as a robot would settle for the closest grasp it can make; a grasp succeeds with a position error
< 10 mm and an orientation error < 20 deg (the rotation angle between the reached and the wanted tool orientation).
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.grasp_rotations import PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.model.parts import arm_tool_frame
from nicol.lab.vision.dataset import Dataset, GraspLabeller, grasp_target, load_dataset
from nicol.lab.vision.learn import TrainConfig, kfold_splits
from nicol.lab.vision.scene import OBJECT_MID_HEIGHT_Z_M, Randomisation, VisionScene, draw_scene
from nicol.lab.vision.training import Pipeline, fit, pipeline_data, pipeline_keypoints, predict_batched
from nicol.skills.ik.base import (
    PAPER_ORIENTATION_TOLERANCE_DEG,
    PAPER_POSITION_TOLERANCE_M,
    IKResult,
    IKTolerance,
    make_solver,
)
from nicol.skills.ik.gaikpy import NAME as GAIKPY_NAME
from nicol.skills.vision.detector import ColourDetector
from nicol.skills.vision.locate import Locator, ObjectNotFoundError
from nicol.skills.vision.pipelines import LEARNED_PIPELINES

Progress = Callable[[str], None]
# What the solvers are asked for on the way to a grasp: far inside the grasp's own 10 mm / 20 deg, so that a solver
# stopping at its goal (GAIKPy does) does not spend the tolerance the vision error needs.
SOLVE_TOLERANCE = IKTolerance(position_m=0.001, orientation_deg=1.0)


@dataclass
class CrossValidation:
    """Out-of-fold predictions of one pipeline over the whole dataset, and what training cost."""

    pipeline: Pipeline
    folds: int
    predictions: FloatArray  # (N, 2) table x, y [m] or (N, 8) joints [rad]
    fold_of_sample: npt.NDArray[np.int64]
    train_seconds: float
    epochs: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class _FoldResult:
    fold: int
    test_index: npt.NDArray[np.int64]
    predictions: FloatArray
    seconds: float
    epochs: int
    median_error: float


@dataclass(frozen=True)
class _PipelineData:
    """A pipeline's inputs, targets and guiding keypoints over the whole dataset, made once for all its folds."""

    inputs: torch.Tensor
    targets: torch.Tensor
    keypoints: torch.Tensor | None

    @classmethod
    def of(cls, dataset: Dataset, pipeline: Pipeline, config: TrainConfig) -> _PipelineData:
        inputs, targets = pipeline_data(dataset, pipeline)
        return cls(inputs, targets, pipeline_keypoints(dataset, pipeline, config.architecture))


def _run_fold(data: _PipelineData, pipeline: Pipeline, folds: int, fold: int, config: TrainConfig) -> _FoldResult:
    train_index, test_index = kfold_splits(len(data.targets), folds, config.seed)[fold]
    fitted = fit(pipeline, data.inputs, data.targets, train_index, config, data.keypoints)
    predictions = predict_batched(fitted.model, data.inputs[test_index])
    # The fold's error from these predictions: running the model over the test part again would double its cost.
    error = np.linalg.norm(predictions - data.targets[test_index].numpy(), axis=1)
    return _FoldResult(
        fold, test_index, predictions, fitted.result.seconds, fitted.result.epochs, float(np.median(error))
    )


def _run_fold_from_disk(
    dataset_path: str, pipeline: Pipeline, folds: int, fold: int, config: TrainConfig
) -> _FoldResult:
    """A worker process's fold: it reads the dataset itself (cheaper than sending the pictures over a pipe)."""
    dataset = load_dataset(Path(dataset_path), complete_only=True)
    return _run_fold(_PipelineData.of(dataset, pipeline, config), pipeline, folds, fold, config)


def cross_validate(
    dataset: Dataset,
    pipeline: Pipeline,
    folds: int,
    config: TrainConfig,
    progress: Progress | None = None,
    *,
    dataset_path: Path | None = None,
    jobs: int = 1,
) -> CrossValidation:
    """k-fold cross-validation; with `jobs` > 1 the folds train in parallel processes that read `dataset_path`.

    Each fold is seeded the same either way, so the predictions do not depend on `jobs`.
    """
    predictions = np.zeros((len(dataset), 8 if pipeline == "cnn-joints" else 2))
    fold_of = np.zeros(len(dataset), dtype=np.int64)
    results: list[_FoldResult] = []
    kfold_splits(len(dataset), folds, config.seed)  # a bad fold count fails before any training

    def record(result: _FoldResult) -> None:
        predictions[result.test_index] = result.predictions
        fold_of[result.test_index] = result.fold
        results.append(result)
        if progress is not None:
            progress(
                f"{pipeline} fold {result.fold + 1}/{folds}: {result.epochs} epochs, "
                f"median error {result.median_error:.4f}"
            )

    if jobs > 1 and dataset_path is not None:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [
                pool.submit(_run_fold_from_disk, str(dataset_path), pipeline, folds, fold, config)
                for fold in range(folds)
            ]
            for future in as_completed(futures):
                record(future.result())
    else:
        data = _PipelineData.of(dataset, pipeline, config)
        for fold in range(folds):
            record(_run_fold(data, pipeline, folds, fold, config))
    results.sort(key=lambda result: result.fold)
    seconds = sum(result.seconds for result in results)
    return CrossValidation(pipeline, folds, predictions, fold_of, seconds, [result.epochs for result in results])


@dataclass(frozen=True)
class TransformationError:
    mean_mm: float
    median_mm: float
    within_10mm_pct: float


def transformation_error(predicted_xy_m: FloatArray, true_xy_m: FloatArray) -> TransformationError:
    errors = np.linalg.norm(predicted_xy_m - true_xy_m, axis=1)
    return TransformationError(
        float(errors.mean() * 1000), float(np.median(errors) * 1000), float((errors < 0.010).mean() * 100)
    )


@dataclass(frozen=True)
class GraspOutcome:
    """Grasps of one pipeline through one solver (or none: the end-to-end CNN's joints)."""

    solver: str
    grasps: int
    solved: int  # the solver returned joints
    settled: int  # of them, answers at the paper's tolerance after the tight solve failed
    position_errors_mm: FloatArray
    orientation_errors_deg: FloatArray

    @property
    def accuracy_pct(self) -> float:
        ok = (self.position_errors_mm < PAPER_POSITION_TOLERANCE_M * 1000) & (
            self.orientation_errors_deg < PAPER_ORIENTATION_TOLERANCE_DEG
        )
        return float(ok.sum() / self.grasps * 100) if self.grasps else 0.0

    def stat(self, values: FloatArray, function: Callable[[FloatArray], np.floating]) -> float:
        return float(function(values)) if len(values) else math.nan


class GraspChecker:
    """Forward kinematics of the right arm and the grasp pose at a table position."""

    def __init__(self) -> None:
        self.fk = ChainFK(arm_tool_frame("right"))

    def errors(self, joints_rad: FloatArray, true_xy_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Position [mm] and orientation [deg] errors of joint rows against the grasps at the true positions."""
        poses = self.fk.forward(np.atleast_2d(joints_rad))
        wanted = np.column_stack([true_xy_m, np.full(len(true_xy_m), OBJECT_MID_HEIGHT_Z_M)])
        position_mm = np.linalg.norm(poses[:, :3, 3] - wanted, axis=1) * 1000
        relative = np.einsum("ij,nik->njk", PAPER_GRASP_ROTATION_RIGHT, poses[:, :3, :3])  # R_wanted^T R_reached
        cos_angle = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        return position_mm, np.degrees(np.arccos(cos_angle))


def grasps_from_joints(checker: GraspChecker, joints_rad: FloatArray, true_xy_m: FloatArray) -> GraspOutcome:
    position, orientation = checker.errors(joints_rad, true_xy_m)
    return GraspOutcome("-", len(true_xy_m), len(true_xy_m), 0, position, orientation)


def grasps_through_solver(
    checker: GraspChecker,
    solver_name: str,
    predicted_xy_m: FloatArray,
    true_xy_m: FloatArray,
    budget_s: float,
    seed: int,
    progress: Progress | None = None,
) -> GraspOutcome:
    """IK for each predicted position (tight, then the paper's tolerance); a target without a solution fails."""
    solver = make_solver(solver_name, "right", np.random.default_rng(seed))
    joints = []
    solved_true = []
    settled = 0
    try:
        for predicted, true in zip(predicted_xy_m, true_xy_m, strict=True):
            target = grasp_target((float(predicted[0]), float(predicted[1])))
            result: IKResult = solver.solve(target, budget_s=budget_s, tolerance=SOLVE_TOLERANCE)
            if result.joints_rad is None:
                result = solver.solve(target, budget_s=budget_s, tolerance=IKTolerance())
                settled += result.joints_rad is not None
            if result.joints_rad is not None:
                joints.append(np.asarray(result.joints_rad, dtype=float))
                solved_true.append(true)
    finally:
        close = getattr(solver, "close", None)
        if callable(close):
            close()
    if progress is not None:
        progress(f"{solver_name}: {len(joints)}/{len(true_xy_m)} solved ({settled} at the paper's tolerance)")
    if not joints:
        return GraspOutcome(solver_name, len(true_xy_m), 0, 0, np.zeros(0), np.zeros(0))
    position, orientation = checker.errors(np.stack(joints), np.asarray(solved_true))
    return GraspOutcome(solver_name, len(true_xy_m), len(joints), settled, position, orientation)


def graspable_samples(
    dataset: Dataset, count: int, seed: int, progress: Progress | None = None
) -> npt.NDArray[np.int64]:
    """`count` samples, in a seeded random order, whose true position the arm can grasp.

    A grasp the arm cannot make at the true position fails whatever the vision did, so only those are asked. A
    labelled dataset holds only such positions; in an unlabelled one (`--solver none`) GAIKPy checks each drawn
    position as `dataset make` labels one (its tolerance and IK budget, a random stream seeded from the sample).
    """
    order = np.random.default_rng(seed).permutation(len(dataset))
    if not np.isnan(dataset.joints_rad).any():
        return order[:count]
    spec = replace(dataset.spec, solver=GAIKPY_NAME)
    labeller = GraspLabeller(spec)
    chosen: list[int] = []
    for checked, index in enumerate(order, start=1):
        if len(chosen) == count:
            break
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, int(dataset.sample_index[index]), 0]))
        xy = dataset.table_xy_m[index]
        if labeller.solve((float(xy[0]), float(xy[1])), rng) is not None:
            chosen.append(int(index))
        if progress is not None and checked % 100 == 0:
            progress(f"graspable positions: {len(chosen)} of {checked} checked")
    return np.asarray(chosen, dtype=np.int64)


def pose_noise_floor_mm(scene: VisionScene, randomisation: Randomisation, draws: int, seed: int) -> FloatArray:
    """x, y errors [mm] of a locator that finds the object's image position exactly but assumes the nominal camera.

    What the head and camera pose noise alone cost: a model that sees only the object cannot do better than this
    (one that also sees the table's edges might, in principle, correct for the pose).
    """
    rng = np.random.default_rng(seed)
    still = draw_scene(np.random.default_rng(seed), Randomisation.fixed_camera(), scene.config)
    nominal_eye_m, nominal_rotation = scene.camera_pose(still)  # a fixed-camera draw sits in the nominal pose
    errors = []
    for _ in range(draws):
        draw = draw_scene(rng, randomisation, scene.config)
        eye_m, rotation = scene.camera_pose(draw)
        object_m = np.array([*draw.table_xy_m, OBJECT_MID_HEIGHT_Z_M])
        seen_as = nominal_rotation @ (rotation.T @ (object_m - eye_m))  # the same pixel, read as the nominal camera
        along = (OBJECT_MID_HEIGHT_Z_M - nominal_eye_m[2]) / seen_as[2]
        placed = nominal_eye_m + along * seen_as
        errors.append(math.dist(placed[:2], draw.table_xy_m) * 1000)
    return np.asarray(errors)


@dataclass(frozen=True)
class InferenceTimes:
    cnn_ms: float
    colour_ms: float


def inference_times(
    cnn: torch.nn.Module, mlp: torch.nn.Module, frames: list[npt.NDArray[np.uint8]], clock: Callable[[], float]
) -> InferenceTimes:
    """Median per-image time on one thread: full frame -> 96 x 64 -> CNN, and full frame -> detector -> MLP."""
    from nicol.skills.vision.detector import downsample
    from nicol.skills.vision.models import images_to_tensor

    torch.set_num_threads(1)
    detector = ColourDetector()
    cnn_times, colour_times = [], []
    with torch.no_grad():
        for frame in frames:
            started = clock()
            cnn(images_to_tensor(downsample(frame)[None]))
            cnn_times.append(clock() - started)
            started = clock()
            detection = detector.detect(frame)
            if detection is not None:
                mlp(torch.tensor(detection.normalised_features()[None], dtype=torch.float32))
            colour_times.append(clock() - started)
    return InferenceTimes(float(np.median(cnn_times) * 1000), float(np.median(colour_times) * 1000))


def shipped_accuracy(
    locator: Locator, frames: list[npt.NDArray[np.uint8]], true_xy_m: list[tuple[float, float]]
) -> dict[str, tuple[FloatArray, int]]:
    """The shipped models' x, y errors [mm] on frames no dataset holds, and how many frames they did not find."""
    found: dict[str, tuple[FloatArray, int]] = {}
    for pipeline in LEARNED_PIPELINES:
        errors, missed = [], 0
        for frame, truth in zip(frames, true_xy_m, strict=True):
            try:
                location = locator.locate_frame(frame, pipeline)
            except ObjectNotFoundError:
                missed += 1
                continue
            errors.append(math.dist((location.x_m, location.y_m), truth) * 1000)
        found[pipeline] = (np.asarray(errors), missed)
    return found


def wall_clock() -> float:
    return time.perf_counter()
