"""`nicol-app ik solve` (a batch of targets from JSON lines) and `nicol-app bench ik` (every solver, same targets).

Input lines: {"id": ..., "arm": "right"|"left", "position": [x, y, z], "orientation": [qx, qy, qz, qw]}, the world
pose of r_tool0 / l_tool0 ("orientation" may be left out for a position-only goal). Output lines: {"id": ...,
"joints": [8 values] or null, "time_s": ..., "position_error_m": ..., "orientation_error_deg": ...}. A bad line (bad
JSON, a missing or wrong field, a target under the table) is reported with its line number and skipped; the rest
run, and the exit code is then 1.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from nicol.hardware.errors import ConfigError
from nicol.hardware.model.parts import SIDES, Side
from nicol.skills.ik import benchmark
from nicol.skills.ik.base import IKError, IKResult, IKSolver, IKTarget, make_solver, solver_names
from nicol.skills.ik.chain import ArmChain, check_target
from nicol.skills.ik.gaikpy import NAME as GAIKPY
from nicol.skills.ik.gaikpy import GAIKPyConfig, GAIKPySolver

ik_app = typer.Typer(no_args_is_help=True, add_completion=False, help="Inverse kinematics for NICOL's arms.")
_stdout = Console(highlight=False)
_stderr = Console(stderr=True, highlight=False)

EXIT_SKIPPED_LINES = 1


@dataclass(frozen=True)
class TargetLine:
    line: int
    id: Any
    target: IKTarget


def _numbers(value: object, count: int, field: str, where: str, line: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise ConfigError(f"must be a list of {count} numbers", source=where, line=line, field=field)
    numbers = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ConfigError(f"must be a list of {count} finite numbers", source=where, line=line, field=field)
        numbers.append(float(item))
    return tuple(numbers)


def parse_target_line(text: str, where: str, line: int, chains: dict[Side, ArmChain]) -> TargetLine:
    """One input line as a checked target; raises ConfigError naming the file, line and field."""
    try:
        record = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"not JSON ({error.msg}, column {error.colno})", source=where, line=line) from None
    if not isinstance(record, dict):
        raise ConfigError("must be a JSON object", source=where, line=line)
    unknown = sorted(set(record) - {"id", "arm", "position", "orientation"})
    if unknown:
        raise ConfigError(f"unknown field(s) {', '.join(unknown)}", source=where, line=line)
    if "id" not in record:
        raise ConfigError("missing", source=where, line=line, field="id")
    arm = record.get("arm")
    if arm not in SIDES:
        raise ConfigError(f"must be 'right' or 'left', got {arm!r}", source=where, line=line, field="arm")
    side: Side = "right" if arm == "right" else "left"
    if "position" not in record:
        raise ConfigError("missing", source=where, line=line, field="position")
    position = _numbers(record["position"], 3, "position", where, line)
    orientation = None
    if record.get("orientation") is not None:
        orientation = _numbers(record["orientation"], 4, "orientation", where, line)
    quaternion = None if orientation is None else (orientation[0], orientation[1], orientation[2], orientation[3])
    target = IKTarget(side, (position[0], position[1], position[2]), quaternion)
    try:
        check_target(chains[side], target)
    except IKError as error:
        raise ConfigError(str(error), source=where, line=line) from None
    return TargetLine(line, record["id"], target)


def read_targets(path: Path) -> tuple[list[TargetLine], list[ConfigError]]:
    """Every good line of a targets file, and the errors of the bad ones (blank lines are skipped silently)."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as error:
        raise ConfigError(f"cannot read targets: {error.strerror}", source=str(path)) from None
    chains: dict[Side, ArmChain] = {side: ArmChain(side) for side in SIDES}
    targets, errors = [], []
    for number, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            targets.append(parse_target_line(text, str(path), number, chains))
        except ConfigError as error:
            errors.append(error)
    return targets, errors


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def answer_record(target_id: Any, result: IKResult) -> dict[str, Any]:
    return {
        "id": target_id,
        "joints": None if result.joints_rad is None else [float(value) for value in result.joints_rad],
        "time_s": result.time_s,
        "position_error_m": _finite_or_none(result.position_error_m),
        "orientation_error_deg": _finite_or_none(result.orientation_error_deg),
    }


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=_stderr, transient=True,
    )  # fmt: skip


def _check_solver(name: str) -> None:
    if name not in solver_names():
        raise ConfigError(f"unknown solver {name!r}; known: {', '.join(solver_names())}", field="--solver")


@ik_app.command("solve")
def solve(
    targets: Annotated[Path, typer.Option("--targets", help="JSON lines of targets")],
    out: Annotated[Path, typer.Option("--out", help="JSON lines of answers to write")],
    solver: Annotated[str, typer.Option("--solver", help="IK solver name")] = GAIKPY,
    budget_s: Annotated[float, typer.Option("--budget-s", min=0.001, help="time per target [s]")] = 1.0,
    seed: Annotated[int, typer.Option("--seed", help="random seed: same seed, same answers")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="gaikpy: parallel niches (processes)")] = 1,
    closest: Annotated[bool, typer.Option("--closest", help="gaikpy: answer the closest pose if unreachable")] = False,
) -> None:
    """Solve every target of a file; answers keep the input order."""
    _check_solver(solver)
    if solver != GAIKPY and (workers != 1 or closest):
        raise ConfigError("only the gaikpy solver has --workers and --closest", field="--solver")
    good, bad = read_targets(targets)
    for error in bad:
        _stderr.print(f"[yellow]skipped[/] {escape(str(error))}", soft_wrap=True)
    solvers: dict[Side, IKSolver] = {}
    for side in SIDES:
        rng = np.random.default_rng([seed, SIDES.index(side)])
        if solver == GAIKPY:
            solvers[side] = GAIKPySolver(side, rng, GAIKPyConfig(workers=workers, not_reachable_mode=closest))
        else:
            solvers[side] = make_solver(solver, side, rng)
    out.parent.mkdir(parents=True, exist_ok=True)
    reached = solved = 0
    started = time.perf_counter()
    try:
        with out.open("w", encoding="utf-8") as sink, _progress() as progress:
            task = progress.add_task(f"{solver}", total=len(good))
            for item in good:
                try:
                    result = solvers[item.target.side].solve(item.target, budget_s=budget_s)
                except IKError as error:  # a target this solver cannot take (trac-ik: no orientation)
                    bad.append(ConfigError(str(error), source=str(targets), line=item.line))
                    _stderr.print(f"[yellow]skipped[/] {escape(str(bad[-1]))}", soft_wrap=True)
                    progress.advance(task)
                    continue
                solved += 1
                reached += result.reached
                sink.write(json.dumps(answer_record(item.id, result)) + "\n")
                progress.advance(task)
    finally:
        for instance in solvers.values():
            instance.close()
    elapsed = time.perf_counter() - started
    _stdout.print(f"{solver}: {reached}/{solved} reached in {elapsed:.2f} s; wrote {out}")
    if bad:
        _stdout.print(f"{len(bad)} bad line(s) skipped")
        raise typer.Exit(EXIT_SKIPPED_LINES)


def bench_ik(
    targets: Annotated[int, typer.Option("--targets", min=1, help="targets per set (grasp, random)")] = 200,
    solvers: Annotated[str, typer.Option("--solvers", help="comma-separated solver names; default all")] = "",
    budget_s: Annotated[float, typer.Option("--budget-s", min=0.001, help="time per solve [s]")] = 1.0,
    seed: Annotated[int, typer.Option("--seed", help="seed of the targets and the solvers")] = 0,
    map_grid: Annotated[int, typer.Option("--map-grid", min=0, help="map: grid points per side (0: none)")] = 12,
    map_budget_s: Annotated[float, typer.Option("--map-budget-s", min=0.001, help="map: time per solve [s]")] = 0.3,
    map_out: Annotated[Path, typer.Option("--map-out", help="reachability map PNG")] = Path("out/ik_reachability.png"),
) -> None:
    """The paper's grasp targets and random reachable poses, every solver on the same targets; prints a table."""
    names = [name.strip() for name in solvers.split(",") if name.strip()] or solver_names()
    for name in names:
        _check_solver(name)
    grasp = benchmark.grasp_targets(targets, np.random.default_rng([seed, 1]))
    random_poses = benchmark.random_reachable_targets(targets, np.random.default_rng([seed, 2]))
    runs = []
    with _progress() as progress:
        for name in names:
            for set_name, set_targets, tolerance in (
                ("grasp (paper criterion)", grasp, benchmark.PAPER),
                ("random reachable (1e-5)", random_poses, benchmark.STRICT),
            ):
                task = progress.add_task(f"{name}: {set_name}", total=len(set_targets))
                advance = functools.partial(progress.advance, task)
                runs.append(benchmark.run_solver(name, set_targets, tolerance, budget_s, seed, set_name, advance))
    ordered = sorted(runs, key=lambda run: run.target_set)
    typer.echo(benchmark.markdown_table(benchmark.summarise(ordered)))
    if map_grid > 0:
        with _progress() as progress:
            task = progress.add_task("reachability map", total=map_grid * map_grid * len(benchmark.ACTIVE_JOINT_COUNTS))
            reach = benchmark.reachability_map(map_grid, map_budget_s, seed, functools.partial(progress.advance, task))
        map_out.parent.mkdir(parents=True, exist_ok=True)
        benchmark.render_map(reach).save(map_out)
        coverage = ", ".join(f"{n} joints {reach.coverage_pct(n):.1f} %" for n in benchmark.ACTIVE_JOINT_COUNTS)
        _stdout.print(
            f"reachability ({map_grid} x {map_grid} grid, {map_budget_s} s per solve): {coverage}; wrote {map_out}"
        )
