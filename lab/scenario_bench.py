"""`nicol-app bench scenario`: the runner's own cost per tick, and the handover's speed and success over seeds.

Tick overhead is measured on a generated 50-node tree of timing and blackboard nodes, timing only the tree's
tick (not the physics step), so it is the price of the behaviour-tree layer itself.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from nicol.app.run_status import RunStatus
from nicol.app.runner import ScenarioRun
from nicol.behaviors.scenario import WorldConfig, load_scenario
from nicol.hardware.world import PersonConfig, grasp_object

_console = Console(highlight=False, soft_wrap=True, emoji=False)
HANDOVER = Path("scenarios/handover.yaml")
# The paper's object area on the right half of the table, kept where the right arm grasps reliably.
RANDOM_OBJECT_X_M = (0.40, 0.70)
RANDOM_OBJECT_Y_M = (-0.55, -0.20)
PERSON_PAUSE_S = 1.5  # the person waits up to this long before each step of their script


def fifty_node_tree(branches: int = 10) -> str:
    """A parallel of `branches` sequences of four nodes each, plus one note: 1 + 10 * 5 = 51 nodes."""
    lines = [
        "scenario: fifty nodes",
        "blackboard: {count: 0}",
        "tree:",
        "  parallel:",
        "    policy: all",
        "    children:",
    ]
    for index in range(branches):
        lines += [
            "      - sequence:",
            f"          - wait: {0.5 + index * 0.01:.2f}",
            "          - add: {key: count}",
            "          - check: {value: $count, op: '>', against: 0}",
            f"          - note: branch {index} done",
        ]
    return "\n".join(lines) + "\n"


def tick_overhead_ms(ticks: int = 400) -> tuple[float, float, int]:
    """Mean and p95 time of one tree tick [ms] on the 50-node tree, and its node count."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fifty.yaml"
        path.write_text(fifty_node_tree(), encoding="utf-8")
        with ScenarioRun(path) as run:
            count = sum(1 for _ in run.root.iterate())
            times = []
            for _ in range(ticks):
                start = time.perf_counter()
                run.tree.tick()
                times.append(time.perf_counter() - start)
                run.robot.clock.advance(run.period_s)
    times_ms = np.array(times) * 1000.0
    return float(times_ms.mean()), float(np.percentile(times_ms, 95)), count


def handover_runs(seeds: int, scenario: Path) -> list[tuple[int, RunStatus, float, float, str]]:
    """Run the handover over seeds, each with a random object position and random pauses of the person."""
    results = []
    base = load_scenario(scenario).header.world  # read once; each run varies it
    with Progress(console=_console, transient=True) as progress:
        task = progress.add_task("handover", total=seeds)
        for seed in range(seeds):
            rng = np.random.default_rng(10_000 + seed)
            x = float(rng.uniform(*RANDOM_OBJECT_X_M))
            y = float(rng.uniform(*RANDOM_OBJECT_Y_M))
            world = _randomised_world(base, (x, y), rng)
            with ScenarioRun(scenario, seed=seed, world=world) as run:
                summary = run.run()
            ticking_s = summary.wall_time_s - summary.setup_wall_time_s  # the set-up (models, world) left out
            results.append((seed, summary.status, summary.sim_time_s, ticking_s, summary.reason))
            progress.advance(task)
    return results


def _randomised_world(world: WorldConfig, object_xy_m: tuple[float, float], rng: np.random.Generator) -> WorldConfig:
    """The world with the object moved and a pause of 0..PERSON_PAUSE_S before each of the person's steps."""
    person = world.person or PersonConfig()
    script = [
        step.model_copy(update={"after_s": (step.after_s or 0.0) + float(rng.uniform(0.0, PERSON_PAUSE_S))})
        for step in person.script
    ]
    return WorldConfig(objects=[grasp_object(object_xy_m)], person=person.model_copy(update={"script": script}))


def bench_scenario(
    seeds: Annotated[int, typer.Option("--seeds", help="handover runs with random object and timing")] = 100,
    scenario: Annotated[Path, typer.Option("--scenario", help="the handover scenario")] = HANDOVER,
    ticks: Annotated[int, typer.Option("--ticks", help="ticks for the tick-overhead figure")] = 400,
) -> None:
    """Runner tick overhead (50-node tree), handover sim vs wall time, and handover success over seeds."""
    mean_ms, p95_ms, nodes = tick_overhead_ms(ticks)
    table = Table(title="scenario runner")
    table.add_column("measure")
    table.add_column("result", justify="right")
    table.add_column("target", justify="right")
    table.add_row(f"tick overhead, {nodes}-node tree (mean / p95)", f"{mean_ms:.3f} / {p95_ms:.3f} ms", "<= 0.5 ms")
    if seeds > 0:
        results = handover_runs(seeds, scenario)
        successes = [result for result in results if result[1] == RunStatus.SUCCESS]
        factors = [sim / wall for _, _, sim, wall, _ in results if wall > 0]
        table.add_row(f"handover success, {seeds} seeds", f"{100.0 * len(successes) / len(results):.1f} %", ">= 99 %")
        table.add_row("handover sim time / wall time (median)", f"{statistics.median(factors):.1f}x", ">= 10x")
        table.add_row("handover sim time (median)", f"{statistics.median(r[2] for r in results):.1f} s", "-")
        for seed, status, _, _, reason in results:
            if status != RunStatus.SUCCESS:
                _console.print(f"seed {seed}: {status}: {reason}")
    _console.print(table)
