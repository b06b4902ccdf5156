"""`nicol-app dataset make`, `nicol-app vision train` and `nicol-app bench vision`: the lab's vision commands."""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from nicol.hardware.errors import ConfigError

dataset_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False)


def _command_line(context: typer.Context) -> str:
    """The running command with every option spelled out (defaults included), to write beside what it made."""
    names: list[str] = []
    node: Any = context  # typer's Context and its parents
    while node is not None and node.parent is not None:  # the root's own name depends on how it was started
        names.insert(0, node.info_name or "")
        node = node.parent
    parts = ["nicol-app", *names]
    for name, value in context.params.items():
        option = f"--{name.replace('_', '-')}"
        if isinstance(value, bool):
            parts += [option] if value else []  # a flag: there when set
        elif value is not None:
            parts += [option, shlex.quote(str(value))]
    return " ".join(parts)


@dataset_app.command("make")
def dataset_make(
    ctx: typer.Context,
    out: Annotated[Path, typer.Option("--out", help="dataset folder (made, or continued when it holds a run)")],
    samples: Annotated[int, typer.Option("--samples", help="accepted samples to make")] = 10000,
    seed: Annotated[int, typer.Option("--seed", help="seed of every random draw")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="worker processes (default: all cores)")] = 0,
    active_joints: Annotated[int, typer.Option("--active-joints", help="6, 7 or 8 (as in the paper)")] = 8,
    solver: Annotated[str, typer.Option("--solver", help="IK solver of the joint labels, or 'none'")] = "gaikpy",
    ik_budget_s: Annotated[float, typer.Option("--ik-budget-s", help="IK time per target [s]")] = 1.0,
    label_tolerance_mm: Annotated[
        float, typer.Option("--label-tolerance-mm", help="how close a label's grasp must be [mm]")
    ] = 1.0,
    label_tolerance_deg: Annotated[
        float, typer.Option("--label-tolerance-deg", help="how close a label's grasp orientation must be [deg]")
    ] = 1.0,
    shard_size: Annotated[int, typer.Option("--shard-size", help="samples per .npz shard")] = 100,
    randomisation: Annotated[
        str,
        typer.Option(
            "--randomisation", help="deployment (light, colours, head and camera pose) or fixed-camera (the paper's)"
        ),
    ] = "deployment",
    ray: Annotated[str | None, typer.Option("--ray", help="run the workers on a Ray cluster at ADDRESS")] = None,
) -> None:
    """Eye pictures of the grasp object at random table positions, with table x, y and grasp joint labels."""
    from nicol.lab.vision.dataset import DatasetSpec, ShardSummary, make_dataset
    from nicol.lab.vision.scene import Randomisation

    try:
        varied = Randomisation.preset(randomisation)
    except ValueError as error:
        raise ConfigError(str(error), field="--randomisation") from None
    spec = DatasetSpec(
        samples,
        seed,
        shard_size,
        active_joints,
        solver,
        ik_budget_s,
        randomisation=varied,
        label_tolerance_m=label_tolerance_mm / 1000,
        label_tolerance_deg=label_tolerance_deg,
    )
    worker_count = workers or os.cpu_count() or 1
    columns = (
        TextColumn("[bold]dataset"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("samples"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[rejected]} rejected"),
    )
    with Progress(*columns, console=_stderr) as progress:
        task = progress.add_task("make", total=samples, rejected=0)
        rejected = 0

        def advance(summary: ShardSummary) -> None:
            nonlocal rejected
            rejected += summary.rejected_no_ik + summary.rejected_not_seen
            progress.update(task, advance=summary.samples, rejected=rejected)

        kept_samples = _kept_samples(out)
        progress.update(task, completed=kept_samples)
        report = make_dataset(
            spec, out, workers=worker_count, ray_address=ray, on_shard=advance, command=_command_line(ctx)
        )
    totals = report.totals
    _console.print(
        f"{report.folder}: {int(totals['samples'])} samples ({report.kept_shards} shards kept, "
        f"{report.made_shards} made now); rejected: {int(totals['rejected_no_ik'])} without an IK solution, "
        f"{int(totals['rejected_not_seen'])} not seen ({totals['rejection_rate'] * 100:.1f} % of draws); "
        f"{report.samples_made} samples in "
        f"{report.wall_s:.1f} s = {report.samples_per_s:.2f} samples/s "
        + (f"on the Ray cluster at {ray}" if ray else f"with {worker_count} workers")
    )


def _kept_samples(out: Path) -> int:
    manifest = out / "manifest.json"
    if not manifest.exists():
        return 0
    try:
        data = json.loads(manifest.read_text())
        return sum(int(entry["samples"]) for entry in data.get("shards", {}).values())
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        return 0  # make_dataset reports what is wrong with it


def vision_train(
    ctx: typer.Context,
    dataset: Annotated[Path, typer.Option("--dataset", help="dataset folder from `nicol-app dataset make`")],
    pipeline: Annotated[str, typer.Option("--pipeline", help="cnn-xy, mlp-xy or cnn-joints")] = "cnn-xy",
    out: Annotated[Path | None, typer.Option("--out", help="weights file (.pt; its card goes beside it)")] = None,
    seed: Annotated[int, typer.Option("--seed", help="seed of the weights, the split and the batch order")] = 0,
    learning_rate: Annotated[float, typer.Option("--learning-rate", help="Adam step size")] = 1e-4,
    batch_size: Annotated[int, typer.Option("--batch-size")] = 35,
    max_epochs: Annotated[int, typer.Option("--max-epochs")] = 200,
    patience: Annotated[
        int, typer.Option("--patience", help="epochs without improvement before stopping (not with --cosine)")
    ] = 10,
    threads: Annotated[int, typer.Option("--threads", help="torch CPU threads")] = 1,
    plateau_patience: Annotated[
        int, typer.Option("--plateau-patience", help="epochs without improvement before the step shrinks (0: never)")
    ] = 0,
    cosine: Annotated[
        bool, typer.Option("--cosine", help="the step falls along a half cosine to zero over --max-epochs")
    ] = False,
    keypoint_loss: Annotated[
        float, typer.Option("--keypoint-loss", help="weight of the keypoint CNN's object-keypoint loss")
    ] = 10.0,
    architecture: Annotated[
        str, typer.Option("--architecture", help="cnn-xy's model: paper (the paper's CNN) or keypoints")
    ] = "paper",
) -> None:
    """Train one pipeline's model (90 / 10 early-stopping split, 10 % held out for the test figures)."""
    from nicol.lab.vision.dataset import load_dataset
    from nicol.lab.vision.training import ARCHITECTURES, PIPELINES, train_and_save
    from nicol.skills.vision.locate import CNN_WEIGHTS, MLP_WEIGHTS, WEIGHTS_DIR
    from nicol.skills.vision.models import TrainConfig

    if pipeline not in PIPELINES:
        raise ConfigError(f"unknown pipeline {pipeline!r}; choose {', '.join(PIPELINES)}", field="--pipeline")
    if architecture not in ARCHITECTURES:
        raise ConfigError(
            f"unknown architecture {architecture!r}; choose {' or '.join(ARCHITECTURES)}", field="--architecture"
        )
    defaults = {"cnn-xy": WEIGHTS_DIR / CNN_WEIGHTS, "mlp-xy": WEIGHTS_DIR / MLP_WEIGHTS}
    target = out or defaults.get(pipeline) or Path("cnn_joints.pt")
    if target.suffix != ".pt":
        raise ConfigError(f"weights are written as .pt, got {target.name!r}", field="--out")
    data = load_dataset(dataset)
    config = TrainConfig(
        learning_rate,
        batch_size,
        max_epochs,
        patience,
        seed,
        threads,
        plateau_patience=plateau_patience,
        cosine=cosine,
        keypoint_loss=keypoint_loss,
        architecture=architecture,
    )

    def report(epoch: int, train_loss: float, validation_loss: float) -> None:
        _stderr.print(f"epoch {epoch}: train loss {train_loss:.5f}, validation loss {validation_loss:.5f}")

    fitted, validation = train_and_save(data, dataset, pipeline, config, target, _command_line(ctx), on_epoch=report)
    unit, scale = ("mm", 1000.0) if validation["unit"] == 1.0 else ("rad", 1.0)
    _console.print(
        f"wrote {target} ({len(data)} samples, {fitted.result.epochs} epochs, best {fitted.result.best_epoch}, "
        f"{fitted.result.seconds:.1f} s); held-out error mean {validation['mean_error'] * scale:.2f} {unit}, "
        f"median {validation['median_error'] * scale:.2f} {unit}"
    )


_PAPER_TRANSFORMATION_MEDIAN = {"mlp-xy": "3.43 mm (98.47 %)", "cnn-xy": "1.58 mm (99.98 %)"}
_PAPER_ACCURACY = {
    "mlp-xy": {"kdl": "90.52 %", "trac-ik": "90.29 %", "bio-ik": "89.60 %", "gaikpy": "92.85 %"},
    "cnn-xy": {"kdl": "96.51 %", "trac-ik": "96.20 %", "bio-ik": "95.71 %", "gaikpy": "99.17 %"},
}
_PIPELINE_TITLES = {
    "cnn-joints": "end-to-end CNN image -> joints",
    "mlp-xy": "colour detector -> MLP -> x, y -> IK",
    "cnn-xy": "CNN image -> x, y -> IK",
}
_XY_CNN_NAMES = {"paper": "CNN", "keypoints": "keypoint CNN"}
_TARGET_MEDIAN_MM = {"mlp-xy": 3.0, "cnn-xy": 1.5}


def bench_vision(
    ctx: typer.Context,
    samples: Annotated[int, typer.Option("--samples", help="dataset size (the paper: 10,000)")] = 1000,
    folds: Annotated[int, typer.Option("--folds", help="cross-validation folds (the paper: 10)")] = 10,
    dataset: Annotated[Path | None, typer.Option("--dataset", help="use this dataset instead of making one")] = None,
    out: Annotated[Path, typer.Option("--out", help="where a made dataset goes (continued when there)")] = Path(
        "out/vision/bench-dataset"
    ),
    seed: Annotated[int, typer.Option("--seed", help="seed of the dataset, the folds and the weights")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="dataset worker processes (default: all cores)")] = 0,
    max_epochs: Annotated[int, typer.Option("--max-epochs", help="per fold end-to-end CNN")] = 200,
    patience: Annotated[int, typer.Option("--patience", help="end-to-end CNN")] = 10,
    xy_max_epochs: Annotated[
        int, typer.Option("--xy-max-epochs", help="per fold keypoint CNN (its cosine step spans them)")
    ] = 60,
    xy_patience: Annotated[
        int, typer.Option("--xy-patience", help="paper CNN (the keypoint CNN's cosine step runs all its epochs)")
    ] = 15,
    xy_architecture: Annotated[
        str,
        typer.Option(
            "--xy-architecture", help="picture -> x, y model: keypoints (default) or paper (hours per fold on a CPU)"
        ),
    ] = "keypoints",
    xy_learning_rate: Annotated[
        float | None,
        typer.Option("--xy-learning-rate", help="Adam step of the picture -> x, y CNN (default 3e-3; paper: 1e-4)"),
    ] = None,
    mlp_learning_rate: Annotated[float, typer.Option("--mlp-learning-rate", help="Adam step of the MLP")] = 1e-3,
    mlp_max_epochs: Annotated[int, typer.Option("--mlp-max-epochs", help="per fold MLP (its epochs are cheap)")] = 1000,
    mlp_patience: Annotated[int, typer.Option("--mlp-patience")] = 50,
    ik_samples: Annotated[int, typer.Option("--ik-samples", help="grasps per pipeline and solver")] = 200,
    ik_budget_s: Annotated[float, typer.Option("--ik-budget-s", help="IK time per grasp target [s]")] = 1.0,
    frames: Annotated[int, typer.Option("--frames", help="frames timed for the inference figures")] = 100,
    threads: Annotated[int, typer.Option("--threads", help="torch CPU threads for training")] = 1,
    jobs: Annotated[int, typer.Option("--jobs", help="folds trained at once, each in its own process")] = 1,
    markdown: Annotated[Path | None, typer.Option("--markdown", help="also write the tables as Markdown")] = None,
    pipelines: Annotated[
        str,
        typer.Option(
            "--pipelines",
            help="comma-separated subset of cnn-joints, mlp-xy, cnn-xy (the x, y ones need no joint labels)",
        ),
    ] = "cnn-joints,mlp-xy,cnn-xy",
) -> None:
    """The paper's three tables with ours beside them, plus dataset, training and inference times."""
    from nicol.lab.vision.dataset import DatasetSpec, load_dataset, make_dataset
    from nicol.lab.vision.evaluate import (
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
    from nicol.lab.vision.scene import Randomisation, VisionScene, draw_scene
    from nicol.lab.vision.training import ARCHITECTURES, PIPELINES
    from nicol.skills.ik.base import solver_names
    from nicol.skills.vision.locate import Locator
    from nicol.skills.vision.models import TrainConfig

    def say(text: str) -> None:
        _stderr.print(text)

    if xy_architecture not in ARCHITECTURES:
        raise ConfigError(
            f"unknown architecture {xy_architecture!r}; choose {' or '.join(ARCHITECTURES)}", field="--xy-architecture"
        )
    chosen = [name.strip() for name in pipelines.split(",") if name.strip()]
    unknown = [name for name in chosen if name not in PIPELINES]
    if unknown or not chosen:
        raise ConfigError(
            f"unknown pipeline {', '.join(unknown) or '(none given)'}; choose from {', '.join(PIPELINES)}",
            field="--pipelines",
        )
    xy_pipelines = [name for name in ("mlp-xy", "cnn-xy") if name in chosen]
    titles = {**_PIPELINE_TITLES, "cnn-xy": f"{_XY_CNN_NAMES[xy_architecture]} image -> x, y -> IK"}

    lines: list[str] = [f"Command: `{_command_line(ctx)}`", ""]
    if dataset is None:
        spec = DatasetSpec(samples, seed, 100, 8, "gaikpy", ik_budget_s)
        say(f"making {samples} samples in {out} ...")
        report = make_dataset(spec, out, workers=workers or os.cpu_count() or 1, command=_command_line(ctx))
        data = load_dataset(out, complete_only=True)
        rate = f"{report.samples_per_s:.2f} samples/s ({report.samples_made} made now, {report.wall_s:.0f} s)"
    else:
        data = load_dataset(dataset, complete_only=True)
        totals_s = data.spec.samples  # reported from the manifest below
        manifest = json.loads((dataset / "manifest.json").read_text())
        worker_s = float(manifest["totals"]["worker_seconds"])
        rate = f"{totals_s / worker_s:.2f} samples/s per worker (from its manifest)"
    rejected = len(data.rejected_reason)
    presets = {"deployment": Randomisation(), "fixed camera, the paper's": Randomisation.fixed_camera()}
    condition = next((name for name, preset in presets.items() if preset == data.spec.randomisation), "custom")
    lines += [
        f"Dataset: {len(data)} samples (8 active joints, labels: {data.spec.solver}, randomisation: {condition}), "
        f"{rejected} draws rejected "
        f"({int((data.rejected_reason == 0).sum())} without an IK solution, {int((data.rejected_reason == 1).sum())} "
        f"not seen); generation {rate}.",
        "",
    ]
    checker = GraspChecker()
    results = {}
    train_seconds = {}
    for pipeline in PIPELINES:
        if pipeline not in chosen:
            continue
        if pipeline == "mlp-xy":
            config = TrainConfig(mlp_learning_rate, 35, mlp_max_epochs, mlp_patience, seed, threads)
        elif pipeline == "cnn-xy":
            paper_cnn = xy_architecture == "paper"
            config = TrainConfig(
                xy_learning_rate or (1e-4 if paper_cnn else 3e-3),
                35,
                xy_max_epochs,
                xy_patience,
                seed,
                threads,
                cosine=not paper_cnn,
                architecture=xy_architecture,
            )
        else:  # the paper's CNN with the paper's step
            config = TrainConfig(1e-4, 35, max_epochs, patience, seed, threads)
        cv = cross_validate(data, pipeline, folds, config, progress=say, dataset_path=dataset or out, jobs=jobs)
        results[pipeline] = cv
        train_seconds[pipeline] = cv.train_seconds
    grasp_index = graspable_samples(data, min(ik_samples, len(data)), seed, say)
    true_xy = data.table_xy_m

    if xy_pipelines:  # the end-to-end CNN answers joints, not a position
        lines += ["Transformation error (object x, y on the table; out-of-fold predictions of all samples):", ""]
        lines += ["| pipeline | paper median | ours mean | ours median | ours within 10 mm | target (median) |"]
        lines += ["|---|---|---|---|---|---|"]
        for pipeline in xy_pipelines:
            error = transformation_error(results[pipeline].predictions, true_xy)
            target = _TARGET_MEDIAN_MM[pipeline]
            met = "met" if error.median_mm <= target else "not met"
            lines += [
                f"| {titles[pipeline]} | {_PAPER_TRANSFORMATION_MEDIAN[pipeline]} | {error.mean_mm:.2f} mm | "
                f"{error.median_mm:.2f} mm | {error.within_10mm_pct:.2f} % | <= {target} mm ({met}) |"
            ]
    lines += [
        "",
        f"Grasps through IK and forward kinematics ({len(grasp_index)} grasps per row, {ik_budget_s} s per "
        "target; success: position < 10 mm and orientation < 20 deg; solved: answers, in brackets those at the "
        "paper's 10 mm / 20 deg after 1 mm / 1 deg failed):",
        "",
    ]
    lines += [
        "| pipeline | solver | solved | position mean / median | orientation mean / median | grasp accuracy | paper |"
    ]
    lines += ["|---|---|---|---|---|---|---|"]
    for pipeline in xy_pipelines:
        predicted = results[pipeline].predictions[grasp_index]
        for name in solver_names():
            outcome = grasps_through_solver(checker, name, predicted, true_xy[grasp_index], ik_budget_s, seed, say)
            paper = _PAPER_ACCURACY[pipeline].get(name, "-")
            lines += [
                f"| {titles[pipeline]} | {name} | {outcome.solved}/{outcome.grasps} ({outcome.settled}) | "
                f"{outcome.stat(outcome.position_errors_mm, np.mean):.2f} / "
                f"{outcome.stat(outcome.position_errors_mm, np.median):.2f} mm | "
                f"{outcome.stat(outcome.orientation_errors_deg, np.mean):.2f} / "
                f"{outcome.stat(outcome.orientation_errors_deg, np.median):.2f} deg | {outcome.accuracy_pct:.2f} % | "
                f"{paper} |"
            ]
    if "cnn-joints" in results:
        e2e = grasps_from_joints(checker, results["cnn-joints"].predictions, true_xy)
        lines += [
            f"| {titles['cnn-joints']} | - (joints straight to FK, all {len(true_xy)} samples) | - | "
            f"{e2e.stat(e2e.position_errors_mm, np.mean):.1f} / {e2e.stat(e2e.position_errors_mm, np.median):.1f} mm"
            f" | {e2e.stat(e2e.orientation_errors_deg, np.mean):.1f} / "
            f"{e2e.stat(e2e.orientation_errors_deg, np.median):.1f} deg | {e2e.accuracy_pct:.2f} % | "
            "0.01 % (mean position error 0.42 m) |",
        ]
    # Inference on fresh frames, with the shipped models.
    locator = Locator()
    scene = VisionScene()
    try:
        frame_rng = np.random.default_rng(seed + 1)
        draws = [draw_scene(frame_rng, Randomisation(), scene.config) for _ in range(frames)]
        pictures = [scene.render(draw) for draw in draws]
        floor_mm = pose_noise_floor_mm(scene, data.spec.randomisation, 2000, seed)
    finally:
        scene.close()
    times = inference_times(locator.cnn, locator.mlp, pictures, wall_clock)
    shipped = shipped_accuracy(locator, pictures, [draw.table_xy_m for draw in draws])
    lines += [
        "",
        "| time | result | target |",
        "|---|---|---|",
        f"| inference, full frame -> 96 x 64 -> CNN (one thread, median of {frames} frames) | "
        f"{times.cnn_ms:.2f} ms | <= 5 ms |",
        f"| inference, full frame -> colour detector -> MLP (one thread) | {times.colour_ms:.2f} ms | <= 5 ms |",
    ]
    for name, (errors_mm, missed) in shipped.items():
        median = f"{np.median(errors_mm):.2f}" if len(errors_mm) else "-"
        mean = f"{np.mean(errors_mm):.2f}" if len(errors_mm) else "-"
        lines += [
            f"| shipped {name} model on {frames} fresh scenes: x, y error mean / median ({missed} not found) | "
            f"{mean} / {median} mm | - |"
        ]
    lines += [
        "| floor of the dataset's head and camera pose noise: a perfect object finder assuming the nominal camera, "
        f"x, y error mean / median (2000 draws) | {floor_mm.mean():.2f} / {np.median(floor_mm):.2f} mm | - |"
    ]
    for pipeline, seconds in train_seconds.items():
        epochs = results[pipeline].epochs
        lines += [
            f"| training {pipeline}, {folds} folds (epochs per fold {min(epochs)}-{max(epochs)}) | "
            f"{seconds:.0f} s | - |"
        ]
    text = "\n".join(lines) + "\n"
    _console.print(text, markup=False)
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(text)
