"""`nicol-app dataset make`, `nicol-app vision train` and `nicol-app bench vision`: the lab's vision commands."""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from nicol.config.errors import ConfigError

dataset_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False)

# Options more than one command takes, declared once.
Seed = Annotated[int, typer.Option("--seed", help="seed of every random draw: the same seed, the same result")]
Workers = Annotated[int, typer.Option("--workers", help="dataset worker processes (default: all cores)")]
IkBudget = Annotated[float, typer.Option("--ik-budget-s", help="IK time per target [s]")]
MaxEpochs = Annotated[int, typer.Option("--max-epochs", help="most epochs (per fold in a bench)")]
Patience = Annotated[int, typer.Option("--patience", help="epochs without improvement before stopping")]
Threads = Annotated[int, typer.Option("--threads", help="torch CPU threads for training")]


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
    seed: Seed = 0,
    workers: Workers = 0,
    active_joints: Annotated[int, typer.Option("--active-joints", help="6, 7 or 8 (as in the paper)")] = 8,
    solver: Annotated[str, typer.Option("--solver", help="IK solver of the joint labels, or 'none'")] = "gaikpy",
    ik_budget_s: IkBudget = 1.0,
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
    seed: Seed = 0,
    learning_rate: Annotated[float, typer.Option("--learning-rate", help="Adam step size")] = 1e-4,
    batch_size: Annotated[int, typer.Option("--batch-size")] = 35,
    max_epochs: MaxEpochs = 200,
    patience: Patience = 10,
    threads: Threads = 1,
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
    from nicol.lab.vision.learn import TrainConfig
    from nicol.lab.vision.training import ARCHITECTURES, PIPELINES, train_and_save
    from nicol.skills.vision.locate import CNN_WEIGHTS, MLP_WEIGHTS, WEIGHTS_DIR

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


def bench_vision(
    ctx: typer.Context,
    samples: Annotated[int, typer.Option("--samples", help="dataset size (the paper: 10,000)")] = 1000,
    folds: Annotated[int, typer.Option("--folds", help="cross-validation folds (the paper: 10)")] = 10,
    dataset: Annotated[Path | None, typer.Option("--dataset", help="use this dataset instead of making one")] = None,
    out: Annotated[Path, typer.Option("--out", help="where a made dataset goes (continued when there)")] = Path(
        "out/vision/bench-dataset"
    ),
    seed: Seed = 0,
    workers: Workers = 0,
    max_epochs: MaxEpochs = 200,
    patience: Patience = 10,
    xy_max_epochs: Annotated[int, typer.Option("--xy-max-epochs", help="per fold keypoint CNN (cosine step)")] = 60,
    xy_patience: Annotated[int, typer.Option("--xy-patience", help="paper CNN (the keypoint CNN runs all)")] = 15,
    xy_architecture: Annotated[
        str, typer.Option("--xy-architecture", help="picture -> x, y: keypoints (default) or paper (hours a fold)")
    ] = "keypoints",
    xy_learning_rate: Annotated[
        float | None, typer.Option("--xy-learning-rate", help="Adam step of the x, y CNN (3e-3; paper: 1e-4)")
    ] = None,
    mlp_learning_rate: Annotated[float, typer.Option("--mlp-learning-rate", help="Adam step of the MLP")] = 1e-3,
    mlp_max_epochs: Annotated[int, typer.Option("--mlp-max-epochs", help="per fold MLP (its epochs are cheap)")] = 1000,
    mlp_patience: Annotated[int, typer.Option("--mlp-patience")] = 50,
    ik_samples: Annotated[int, typer.Option("--ik-samples", help="grasps per pipeline and solver")] = 200,
    ik_budget_s: IkBudget = 1.0,
    frames: Annotated[int, typer.Option("--frames", help="frames timed for the inference figures")] = 100,
    threads: Threads = 1,
    jobs: Annotated[int, typer.Option("--jobs", help="folds trained at once, each in its own process")] = 1,
    markdown: Annotated[Path | None, typer.Option("--markdown", help="also write the tables as Markdown")] = None,
    pipelines: Annotated[
        str, typer.Option("--pipelines", help="comma-separated subset of cnn-joints, mlp-xy, cnn-xy")
    ] = "cnn-joints,mlp-xy,cnn-xy",
) -> None:
    """The paper's three tables with ours beside them, plus dataset, training and inference times."""
    from nicol.lab.vision.bench import VisionBenchPlan, run

    plan = VisionBenchPlan(
        samples,
        folds,
        dataset,
        out,
        seed,
        workers,
        max_epochs,
        patience,
        xy_max_epochs,
        xy_patience,
        xy_architecture,
        xy_learning_rate,
        mlp_learning_rate,
        mlp_max_epochs,
        mlp_patience,
        ik_samples,
        ik_budget_s,
        frames,
        threads,
        jobs,
        pipelines,
    )
    text = run(plan, _command_line(ctx), _stderr.print)
    _console.print(text, markup=False)
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(text)
