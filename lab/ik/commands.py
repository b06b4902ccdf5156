"""`nicol-app bench ik`: every solver on the same targets (the paper's grasp targets and random reachable poses),
scored again on an independent model, batch throughput, pick-up planning times and the reachability map."""

from __future__ import annotations

import contextlib
import functools
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from nicol.lab.ik import benchmark
from nicol.skills.ik.base import (
    IKError,
    IKTarget,
    IKTolerance,
    check_solver,
    parse_tolerance,
    solver_names,
    tolerance_text,
)
from nicol.skills.ik.batch import BatchJob, BatchSolver, timed_batch

_stdout = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False)

THROUGHPUT_ROUNDS = 3


def bench_ik(
    targets: Annotated[int, typer.Option("--targets", min=1, help="targets per set (grasp, random)")] = 200,
    solvers: Annotated[str, typer.Option("--solvers", help="comma-separated solver names; default all")] = "",
    budget_s: Annotated[float, typer.Option("--budget-s", min=0.001, help="time per solve [s]")] = 1.0,
    tolerance: Annotated[
        str, typer.Option("--tolerance", help="what every solve is asked: strict, paper or MM,DEG")
    ] = "strict",
    seed: Annotated[int, typer.Option("--seed", help="seed of the targets and the solvers")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="processes of the batch throughput run")] = 2,
    unreachable: Annotated[
        int, typer.Option("--unreachable", min=0, help="poses 1.2-1.6 m from the shoulder, timed (0: none)")
    ] = 200,
    pickups: Annotated[int, typer.Option("--pickups", min=0, help="pick-ups whose planning is timed (0: none)")] = 5,
    map_grid: Annotated[int, typer.Option("--map-grid", min=0, help="map: grid points per side (0: none)")] = 12,
    map_budget_s: Annotated[float, typer.Option("--map-budget-s", min=0.001, help="map: time per solve [s]")] = 0.3,
    map_out: Annotated[Path, typer.Option("--map-out", help="reachability map PNG")] = Path("out/ik_reachability.png"),
) -> None:
    """The paper's grasp targets and random reachable poses, every solver on the same targets; prints the tables.

    Each solver solves both sets in this process (one core), answers scored again on an independent model (placo);
    then the random set in batches on `--workers` processes (the median of three rounds, the solvers taking turns);
    ratios are against trac-ik in the same run.
    """
    names = [name.strip() for name in solvers.split(",") if name.strip()] or solver_names()
    for name in names:
        check_solver(name)
    wanted = parse_tolerance(tolerance)
    grasp = benchmark.grasp_targets(targets, np.random.default_rng([seed, 1]))
    random_poses = benchmark.random_reachable_targets(targets, np.random.default_rng([seed, 2]))
    asked = tolerance_text(wanted)
    grasp_runs, random_runs = _bench_sets(names, grasp, random_poses, wanted, budget_s, seed, asked)
    typer.echo(benchmark.markdown_table(benchmark.summarise([*grasp_runs.values(), *random_runs.values()])))
    throughput = _bench_throughput(names, random_poses, wanted, budget_s, seed, workers)
    rows, reachable = benchmark.speed_rows(grasp_runs, random_runs, throughput, benchmark.IndependentScorer())
    typer.echo(f"Scored on an independent model (placo); every solve asked {asked}, {budget_s:g} s budget:")
    typer.echo(benchmark.speed_table(rows, reachable, len(grasp), len(random_poses), workers))
    for line in benchmark.ratio_lines(rows):
        typer.echo(line)
    if unreachable > 0:
        far = benchmark.unreachable_targets(unreachable, np.random.default_rng([seed, 3]))
        for name in names:
            run = benchmark.run_unreachable(name, far, wanted, budget_s, seed)
            typer.echo(
                f"unreachable poses (1.2-1.6 m from the shoulder), {name}: {run.not_reached}/{run.targets} not "
                f"reached ({run.refused_at_once} by the reach bound, without a search) in {run.wall_s:.3f} s"
            )
    if pickups > 0:
        times_ms = pickup_planning_ms(pickups)
        typer.echo(
            f"pick-up planning (reach: pre-grasp IK, straight approach, path checks), {len(times_ms)} objects: "
            f"median {np.median(times_ms):.1f} ms, max {np.max(times_ms):.1f} ms"
        )
    if map_grid > 0:
        _bench_map(map_grid, map_budget_s, seed, map_out)


def progress_bar() -> Progress:
    """The bench's progress on stderr, gone when done, so stdout holds only the tables."""
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=_stderr,
        transient=True,
    )


def _bench_sets(
    names: list[str],
    grasp: list[IKTarget],
    random_poses: list[IKTarget],
    wanted: IKTolerance,
    budget_s: float,
    seed: int,
    asked: str,
) -> tuple[dict[str, benchmark.SolverRun], dict[str, benchmark.SolverRun]]:
    grasp_runs: dict[str, benchmark.SolverRun] = {}
    random_runs: dict[str, benchmark.SolverRun] = {}
    with progress_bar() as progress:
        for name in names:
            for runs, set_name, set_targets in ((grasp_runs, "grasp", grasp), (random_runs, "random", random_poses)):
                label = f"{set_name} ({asked})"
                task = progress.add_task(f"{name}: {label}", total=len(set_targets))
                advance = functools.partial(progress.advance, task)
                runs[name] = benchmark.run_solver(name, set_targets, wanted, budget_s, seed, label, advance)
    return grasp_runs, random_runs


def _bench_throughput(
    names: list[str], random_poses: list[IKTarget], wanted: IKTolerance, budget_s: float, seed: int, workers: int
) -> dict[str, float]:
    """Targets per second of each solver on the random set, `workers` processes, after they have started: the
    median of `THROUGHPUT_ROUNDS` rounds, the solvers taking turns, so a burst of load elsewhere hits all alike."""
    rates: dict[str, list[float]] = {name: [] for name in names}
    with contextlib.ExitStack() as stack:
        batches = {
            name: stack.enter_context(BatchSolver(BatchJob(name, wanted, budget_s, seed), workers)) for name in names
        }
        with progress_bar() as progress:
            for round_index in range(THROUGHPUT_ROUNDS):
                for name, batch in batches.items():
                    task = progress.add_task(
                        f"{name}: batch on {workers} workers, round {round_index + 1}", total=len(random_poses)
                    )
                    timing = timed_batch(batch, random_poses, progress=functools.partial(progress.advance, task))
                    rates[name].append(timing.targets_per_s)
    return {name: float(np.median(values)) for name, values in rates.items()}


PICKUP_OBJECTS_XY_M = ((0.45, -0.30), (0.55, -0.25), (0.50, -0.40), (0.60, -0.35), (0.40, -0.20), (0.50, -0.15))


def pickup_planning_ms(count: int) -> list[float]:
    """Wall time of planning one pick-up's reach on the simulator (nothing moves): objects on the right half."""
    from nicol.hardware.model.camera import EYE_HORIZONTAL_FOV_RAD
    from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
    from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
    from nicol.hardware.sim.robot import SimRobot
    from nicol.skills.action import SkillStatus
    from nicol.skills.motion import GraspObject, MotionSkills

    small = CameraConfig(width_px=32, height_px=24, horizontal_fov_rad=EYE_HORIZONTAL_FOV_RAD, near_m=0.03)
    times_ms = []
    # An empty table: the timed reach is to a stand-in object, which the declared grasp object would be in the way of.
    with SimRobot(SimConfig(objects=[], cameras=CamerasConfig(left_eye=small, right_eye=small))) as robot:
        motion = MotionSkills(robot, np.random.default_rng(0))
        for index in range(count):
            x, y = PICKUP_OBJECTS_XY_M[index % len(PICKUP_OBJECTS_XY_M)]
            started = time.perf_counter()
            check = motion.check_reach("right", GraspObject("object", (x, y, TABLE_TOP_Z_M), 0.14, 0.03))
            status = check.poll()
            times_ms.append((time.perf_counter() - started) * 1000.0)
            if status is not SkillStatus.SUCCEEDED:
                raise IKError(f"the pick-up at ({x}, {y}) could not be planned: {check.reason}")
    return times_ms


def _bench_map(map_grid: int, map_budget_s: float, seed: int, map_out: Path) -> None:
    with progress_bar() as progress:
        task = progress.add_task("reachability map", total=map_grid * map_grid * len(benchmark.ACTIVE_JOINT_COUNTS))
        reach = benchmark.reachability_map(map_grid, map_budget_s, seed, functools.partial(progress.advance, task))
    map_out.parent.mkdir(parents=True, exist_ok=True)
    benchmark.render_map(reach).save(map_out)
    coverage = ", ".join(f"{n} joints {reach.coverage_pct(n):.1f} %" for n in benchmark.ACTIVE_JOINT_COUNTS)
    _stdout.print(
        f"reachability ({map_grid} x {map_grid} grid, {map_budget_s} s per solve): {coverage}; wrote {map_out}"
    )
