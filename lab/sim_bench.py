"""`nicol-app bench sim`: how fast the simulator runs (physics real-time factor) and renders the eye cameras."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from nicol.config.errors import NicolError
from nicol.hardware.model.parts import HOME_ARM_RAD, SIDES, Side, mirrored_arm_rad
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot

_console = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False, soft_wrap=True)


# The two poses each arm swings between: home and a reach across the table; the left arm's mirror the right's, so
# both arms move the same way and the fence allows them both.
_RIGHT_SWING_RAD = ((1.0, 0.6, -0.5, 1.2, 0.8, 0.5, 0.3, 0.2), HOME_ARM_RAD["right"])
BENCH_SWING_RAD: dict[Side, tuple[tuple[float, ...], ...]] = {
    "right": _RIGHT_SWING_RAD,
    "left": tuple(mirrored_arm_rad(pose) for pose in _RIGHT_SWING_RAD),
}
CONTROL_PERIOD_S = 0.05  # how often the benchmark looks at the moves, as a tick loop would
# An arm counts as moving when its largest joint travelled at least this share of what its moves asked for (the
# joint-space distance of each goal, or what the move's speed allowed in the time the run gave it).
MIN_TRAVEL_SHARE = 0.8


class SimBenchError(NicolError):
    """The benchmark did not time what it says: a move was refused or failed, or an arm did not move."""


@dataclass(frozen=True)
class RealTimeRun:
    """Sim seconds per wall second, the wall and process CPU seconds, and each arm's joint travel [rad] (the
    largest-moving joint's path, summed over the run)."""

    factor: float
    wall_s: float
    cpu_s: float
    travel_rad: dict[Side, float]


def measure_real_time_factor(
    config: SimConfig, sim_seconds: float, swing_rad: Mapping[Side, Sequence[Sequence[float]]] | None = None
) -> RealTimeRun:
    """Both arms swinging between the poses of `swing_rad` (default `BENCH_SWING_RAD`), no rendering.

    The CPU time is this process's own, which other jobs on a shared machine do not inflate, so
    factor * wall / CPU is what one unshared core gives. A move refused or failed, or an arm that travelled less
    than `MIN_TRAVEL_SHARE` of what its moves asked for, raises `SimBenchError`: the figure would not be the one
    the table names.
    """
    swing = BENCH_SWING_RAD if swing_rad is None else swing_rad
    with SimRobot(config) as robot:
        travel = dict.fromkeys(SIDES, 0.0)
        asked = dict.fromkeys(SIDES, 0.0)
        started = time.perf_counter()
        started_cpu = time.process_time()
        index = 0
        while robot.clock.now_s() < sim_seconds:
            before = {side: robot.arms[side].read_positions() for side in SIDES}
            goals = {side: swing[side][index % len(swing[side])] for side in SIDES}
            moves = {side: robot.arms[side].move_to(goals[side]) for side in SIDES}
            swing_start = dict(before)
            swing_started_s = robot.clock.now_s()
            while not all(move.done for move in moves.values()) and robot.clock.now_s() < sim_seconds:
                robot.clock.advance(CONTROL_PERIOD_S)
                now = {side: robot.arms[side].read_positions() for side in SIDES}
                for side in SIDES:
                    travel[side] += float(np.max(np.abs(now[side] - before[side])))
                before = now
            for side, move in moves.items():
                if move.done and not move.succeeded:
                    goal = ", ".join(f"{value:.2f}" for value in goals[side])
                    raise SimBenchError(f"the {side} arm's move to ({goal}) rad did not run: {move.reason}")
                distance = float(np.max(np.abs(move.sent.targets.targets_rad - swing_start[side])))
                allowed = move.sent.speed_rad_s * (robot.clock.now_s() - swing_started_s)
                asked[side] += min(distance, allowed)
            index += 1
        wall_s = time.perf_counter() - started
        cpu_s = time.process_time() - started_cpu
        for side in SIDES:
            if travel[side] < MIN_TRAVEL_SHARE * asked[side] or asked[side] == 0.0:
                raise SimBenchError(
                    f"the {side} arm moved {travel[side]:.2f} rad of the {asked[side]:.2f} rad its moves asked for"
                )
        return RealTimeRun(robot.clock.now_s() / wall_s, wall_s, cpu_s, travel)


def measure_render_s(config: SimConfig, width_px: int, height_px: int, frames: int) -> float:
    """Median seconds to render one left-eye frame at the given resolution."""
    eye = config.cameras.left_eye.model_copy(update={"width_px": width_px, "height_px": height_px})
    sized = config.model_copy(update={"cameras": config.cameras.model_copy(update={"left_eye": eye})})
    with SimRobot(sized) as robot:
        robot.camera("left_eye").capture()  # the first frame loads textures
        times = []
        for _ in range(frames):
            started = time.perf_counter()
            robot.camera("left_eye").capture()
            times.append(time.perf_counter() - started)
    return float(np.median(times))


def bench_sim(
    sim_seconds: Annotated[float, typer.Option("--sim-seconds", help="simulated time per run [s]")] = 30.0,
    frames: Annotated[int, typer.Option("--frames", help="frames rendered per resolution")] = 20,
) -> None:
    """Physics real-time factor (both arms moving, no rendering) and eye-camera render times.

    Fails (exit 1, one line) when a move it times is refused or an arm does not move: the factor would not be
    the one with both arms moving."""
    table = Table(title="nicol-app bench sim")
    table.add_column("measure")
    table.add_column("result", justify="right")
    table.add_column("target", justify="right")
    for timestep_s in (1.0 / 120.0, 1.0 / 240.0):
        config = SimConfig(timestep_s=timestep_s)
        try:
            run = measure_real_time_factor(config, sim_seconds)
        except SimBenchError as failed:
            _stderr.print(f"bench sim failed: {failed}")
            raise typer.Exit(1) from None
        label = f"real-time factor, {1 / timestep_s:.0f} Hz physics, {sim_seconds:.0f} s sim"
        table.add_row(f"{label} (wall clock)", f"{run.factor:.1f}x", ">= 50x")
        table.add_row(f"{label} (process CPU time)", f"{run.factor * run.wall_s / run.cpu_s:.1f}x", ">= 50x")
        travel = ", ".join(f"{side} {run.travel_rad[side]:.2f} rad" for side in SIDES)
        table.add_row(f"joint travel, {1 / timestep_s:.0f} Hz physics (largest joint)", travel, "both arms")
    for width, height in ((96, 64), (640, 480)):
        seconds = measure_render_s(SimConfig(), width, height, frames)
        table.add_row(f"left-eye render {width}x{height}", f"{seconds * 1000:.1f} ms", "-")
    _console.print(table)
