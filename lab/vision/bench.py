"""`nicol-app bench vision`: the paper's three tables with ours beside them, one function per table.

The steps: the dataset (made, or read), cross-validation of each chosen pipeline, then the tables: transformation
error (object x, y), grasps through IK and forward kinematics, and the times (inference on fresh frames with the
shipped models, the pose-noise floor, training). Each table is a list of Markdown lines; `run` joins them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from nicol.config.errors import ConfigError
from nicol.lab.vision.dataset import Dataset, DatasetSpec, load_dataset, make_dataset
from nicol.lab.vision.evaluate import (
    CrossValidation,
    GraspChecker,
    cross_validate,
    graspable_samples,
    grasps_from_joints,
    grasps_through_solver,
    inference_times,
    pose_noise_floor_mm,
    shipped_accuracy,
    transformation_error,
    wall_clock,
)
from nicol.lab.vision.learn import TrainConfig
from nicol.lab.vision.scene import Randomisation, VisionScene, draw_scene
from nicol.lab.vision.training import ARCHITECTURES, PIPELINES, Pipeline
from nicol.skills.ik.base import solver_names
from nicol.skills.vision.locate import Locator

Say = Callable[[str], None]
Results = dict[str, CrossValidation]

# The paper's figures, printed beside ours.
PAPER_TRANSFORMATION_MEDIAN = {"mlp-xy": "3.43 mm (98.47 %)", "cnn-xy": "1.58 mm (99.98 %)"}
PAPER_ACCURACY = {
    "mlp-xy": {"kdl": "90.52 %", "trac-ik": "90.29 %", "bio-ik": "89.60 %", "gaikpy": "92.85 %"},
    "cnn-xy": {"kdl": "96.51 %", "trac-ik": "96.20 %", "bio-ik": "95.71 %", "gaikpy": "99.17 %"},
}
PIPELINE_TITLES = {
    "cnn-joints": "end-to-end CNN image -> joints",
    "mlp-xy": "colour detector -> MLP -> x, y -> IK",
    "cnn-xy": "CNN image -> x, y -> IK",
}
XY_CNN_NAMES = {"paper": "CNN", "keypoints": "keypoint CNN"}
TARGET_MEDIAN_MM = {"mlp-xy": 3.0, "cnn-xy": 1.5}
XY_PIPELINES = ("mlp-xy", "cnn-xy")  # those answering a table position (the end-to-end CNN answers joints)
NOISE_FLOOR_DRAWS = 2000
BATCH_SIZE = 35  # the paper's


@dataclass(frozen=True)
class VisionBenchPlan:
    """What `nicol-app bench vision` was asked (its options, checked by `checked_pipelines`)."""

    samples: int
    folds: int
    dataset: Path | None
    out: Path
    seed: int
    workers: int
    max_epochs: int
    patience: int
    xy_max_epochs: int
    xy_patience: int
    xy_architecture: str
    xy_learning_rate: float | None
    mlp_learning_rate: float
    mlp_max_epochs: int
    mlp_patience: int
    ik_samples: int
    ik_budget_s: float
    frames: int
    threads: int
    jobs: int
    pipelines: str

    @property
    def titles(self) -> dict[str, str]:
        return {**PIPELINE_TITLES, "cnn-xy": f"{XY_CNN_NAMES[self.xy_architecture]} image -> x, y -> IK"}


def checked_pipelines(plan: VisionBenchPlan) -> list[Pipeline]:
    """The pipelines asked for, in the order they run; a user error for an unknown one or an unknown model."""
    if plan.xy_architecture not in ARCHITECTURES:
        raise ConfigError(
            f"unknown architecture {plan.xy_architecture!r}; choose {' or '.join(ARCHITECTURES)}",
            field="--xy-architecture",
        )
    chosen = [name.strip() for name in plan.pipelines.split(",") if name.strip()]
    unknown = [name for name in chosen if name not in PIPELINES]
    if unknown or not chosen:
        raise ConfigError(
            f"unknown pipeline {', '.join(unknown) or '(none given)'}; choose from {', '.join(PIPELINES)}",
            field="--pipelines",
        )
    return [name for name in PIPELINES if name in chosen]


def bench_dataset(plan: VisionBenchPlan, command: str, say: Say) -> tuple[Dataset, str]:
    """The dataset (made in `plan.out`, continued when there, or the one given) and its generation rate."""
    if plan.dataset is None:
        spec = DatasetSpec(plan.samples, plan.seed, 100, 8, "gaikpy", plan.ik_budget_s)
        say(f"making {plan.samples} samples in {plan.out} ...")
        report = make_dataset(spec, plan.out, workers=plan.workers or os.cpu_count() or 1, command=command)
        data = load_dataset(plan.out, complete_only=True)
        return data, f"{report.samples_per_s:.2f} samples/s ({report.samples_made} made now, {report.wall_s:.0f} s)"
    data = load_dataset(plan.dataset, complete_only=True)
    manifest = json.loads((plan.dataset / "manifest.json").read_text())
    worker_s = float(manifest["totals"]["worker_seconds"])
    return data, f"{data.spec.samples / worker_s:.2f} samples/s per worker (from its manifest)"


def dataset_lines(data: Dataset, rate: str) -> list[str]:
    """The dataset's size, labels, randomisation and rejections."""
    rejected = len(data.rejected_reason)
    presets = {"deployment": Randomisation(), "fixed camera, the paper's": Randomisation.fixed_camera()}
    condition = next((name for name, preset in presets.items() if preset == data.spec.randomisation), "custom")
    return [
        f"Dataset: {len(data)} samples (8 active joints, labels: {data.spec.solver}, randomisation: {condition}), "
        f"{rejected} draws rejected "
        f"({int((data.rejected_reason == 0).sum())} without an IK solution, {int((data.rejected_reason == 1).sum())} "
        f"not seen); generation {rate}.",
        "",
    ]


def train_config(plan: VisionBenchPlan, pipeline: str) -> TrainConfig:
    """Each pipeline's training: the MLP's cheap epochs, the x, y CNN's step and model, the paper's end-to-end CNN."""
    if pipeline == "mlp-xy":
        return TrainConfig(
            plan.mlp_learning_rate, BATCH_SIZE, plan.mlp_max_epochs, plan.mlp_patience, plan.seed, plan.threads
        )
    if pipeline == "cnn-xy":
        paper_cnn = plan.xy_architecture == "paper"
        step = plan.xy_learning_rate or (1e-4 if paper_cnn else 3e-3)
        return TrainConfig(
            step,
            BATCH_SIZE,
            plan.xy_max_epochs,
            plan.xy_patience,
            plan.seed,
            plan.threads,
            cosine=not paper_cnn,
            architecture=plan.xy_architecture,
        )
    return TrainConfig(1e-4, BATCH_SIZE, plan.max_epochs, plan.patience, plan.seed, plan.threads)  # the paper's step


def cross_validate_all(plan: VisionBenchPlan, data: Dataset, pipelines: list[Pipeline], say: Say) -> Results:
    """Out-of-fold predictions of every sample, per pipeline."""
    folder = plan.dataset or plan.out
    return {
        pipeline: cross_validate(
            data, pipeline, plan.folds, train_config(plan, pipeline), progress=say, dataset_path=folder, jobs=plan.jobs
        )
        for pipeline in pipelines
    }


def transformation_table(results: Results, true_xy_m: npt.NDArray[np.float64], titles: dict[str, str]) -> list[str]:
    """Table 1: the object's x, y on the table, ours beside the paper's median."""
    xy_pipelines = [name for name in XY_PIPELINES if name in results]
    if not xy_pipelines:
        return []
    lines = ["Transformation error (object x, y on the table; out-of-fold predictions of all samples):", ""]
    lines += ["| pipeline | paper median | ours mean | ours median | ours within 10 mm | target (median) |"]
    lines += ["|---|---|---|---|---|---|"]
    for pipeline in xy_pipelines:
        error = transformation_error(results[pipeline].predictions, true_xy_m)
        target = TARGET_MEDIAN_MM[pipeline]
        met = "met" if error.median_mm <= target else "not met"
        lines += [
            f"| {titles[pipeline]} | {PAPER_TRANSFORMATION_MEDIAN[pipeline]} | {error.mean_mm:.2f} mm | "
            f"{error.median_mm:.2f} mm | {error.within_10mm_pct:.2f} % | <= {target} mm ({met}) |"
        ]
    return lines


def grasp_table(plan: VisionBenchPlan, results: Results, data: Dataset, say: Say) -> list[str]:
    """Table 2: grasps through each IK solver from the x, y pipelines, and the end-to-end CNN's joints through FK."""
    checker = GraspChecker()
    grasp_index = graspable_samples(data, min(plan.ik_samples, len(data)), plan.seed, say)
    true_xy = data.table_xy_m
    lines = [
        "",
        f"Grasps through IK and forward kinematics ({len(grasp_index)} grasps per row, {plan.ik_budget_s} s per "
        "target; success: position < 10 mm and orientation < 20 deg; solved: answers, in brackets those at the "
        "paper's 10 mm / 20 deg after 1 mm / 1 deg failed):",
        "",
        "| pipeline | solver | solved | position mean / median | orientation mean / median | grasp accuracy | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for pipeline in (name for name in XY_PIPELINES if name in results):
        predicted = results[pipeline].predictions[grasp_index]
        for name in solver_names():
            outcome = grasps_through_solver(
                checker, name, predicted, true_xy[grasp_index], plan.ik_budget_s, plan.seed, say
            )
            lines += [
                f"| {plan.titles[pipeline]} | {name} | {outcome.solved}/{outcome.grasps} ({outcome.settled}) | "
                f"{outcome.stat(outcome.position_errors_mm, np.mean):.2f} / "
                f"{outcome.stat(outcome.position_errors_mm, np.median):.2f} mm | "
                f"{outcome.stat(outcome.orientation_errors_deg, np.mean):.2f} / "
                f"{outcome.stat(outcome.orientation_errors_deg, np.median):.2f} deg | {outcome.accuracy_pct:.2f} % | "
                f"{PAPER_ACCURACY[pipeline].get(name, '-')} |"
            ]
    if "cnn-joints" in results:
        e2e = grasps_from_joints(checker, results["cnn-joints"].predictions, true_xy)
        lines += [
            f"| {plan.titles['cnn-joints']} | - (joints straight to FK, all {len(true_xy)} samples) | - | "
            f"{e2e.stat(e2e.position_errors_mm, np.mean):.1f} / {e2e.stat(e2e.position_errors_mm, np.median):.1f} mm"
            f" | {e2e.stat(e2e.orientation_errors_deg, np.mean):.1f} / "
            f"{e2e.stat(e2e.orientation_errors_deg, np.median):.1f} deg | {e2e.accuracy_pct:.2f} % | "
            "0.01 % (mean position error 0.42 m) |",
        ]
    return lines


def times_table(plan: VisionBenchPlan, data: Dataset, results: Results) -> list[str]:
    """Table 3: inference with the shipped models on fresh frames, the pose-noise floor, training times."""
    locator = Locator()
    scene = VisionScene()
    try:
        frame_rng = np.random.default_rng(plan.seed + 1)
        draws = [draw_scene(frame_rng, Randomisation(), scene.config) for _ in range(plan.frames)]
        pictures = [scene.render(draw) for draw in draws]
        floor_mm = pose_noise_floor_mm(scene, data.spec.randomisation, NOISE_FLOOR_DRAWS, plan.seed)
    finally:
        scene.close()
    times = inference_times(locator.cnn, locator.mlp, pictures, wall_clock)
    shipped = shipped_accuracy(locator, pictures, [draw.table_xy_m for draw in draws])
    lines = [
        "",
        "| time | result | target |",
        "|---|---|---|",
        f"| inference, full frame -> 96 x 64 -> CNN (one thread, median of {plan.frames} frames) | "
        f"{times.cnn_ms:.2f} ms | <= 5 ms |",
        f"| inference, full frame -> colour detector -> MLP (one thread) | {times.colour_ms:.2f} ms | <= 5 ms |",
    ]
    for name, (errors_mm, missed) in shipped.items():
        median = f"{np.median(errors_mm):.2f}" if len(errors_mm) else "-"
        mean = f"{np.mean(errors_mm):.2f}" if len(errors_mm) else "-"
        lines += [
            f"| shipped {name} model on {plan.frames} fresh scenes: x, y error mean / median ({missed} not found) | "
            f"{mean} / {median} mm | - |"
        ]
    lines += [
        "| floor of the dataset's head and camera pose noise: a perfect object finder assuming the nominal camera, "
        f"x, y error mean / median ({NOISE_FLOOR_DRAWS} draws) | {floor_mm.mean():.2f} / {np.median(floor_mm):.2f} mm"
        " | - |"
    ]
    for pipeline, validation in results.items():
        epochs = validation.epochs
        lines += [
            f"| training {pipeline}, {plan.folds} folds (epochs per fold {min(epochs)}-{max(epochs)}) | "
            f"{validation.train_seconds:.0f} s | - |"
        ]
    return lines


def run(plan: VisionBenchPlan, command: str, say: Say) -> str:
    """Every table of the bench as Markdown, headed by the command that made them."""
    pipelines = checked_pipelines(plan)
    data, rate = bench_dataset(plan, command, say)
    lines = [f"Command: `{command}`", "", *dataset_lines(data, rate)]
    results = cross_validate_all(plan, data, pipelines, say)
    lines += transformation_table(results, data.table_xy_m, plan.titles)
    lines += grasp_table(plan, results, data, say)
    lines += times_table(plan, data, results)
    return "\n".join(lines) + "\n"
