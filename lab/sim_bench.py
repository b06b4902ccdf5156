"""`nicol-app bench sim`: how fast the simulator runs (physics real-time factor) and renders the eye cameras."""

from __future__ import annotations

import time
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot

_console = Console(highlight=False, emoji=False)


# Two poses each arm swings between in the benchmark: home and a reach across the table.
_BENCH_POSE_A = (1.0, 0.6, -0.5, 1.2, 0.8, 0.5, 0.3, 0.2)
_BENCH_POSE_B = (1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def measure_real_time_factor(config: SimConfig, sim_seconds: float) -> tuple[float, float, float]:
    """Sim seconds per wall second with both arms moving back and forth, no rendering.

    Returns (factor, wall s, CPU s): the CPU time is this process's own, which other jobs on a shared machine
    do not inflate, so factor * wall / CPU is what one unshared core gives.
    """
    with SimRobot(config) as robot:
        started = time.perf_counter()
        started_cpu = time.process_time()
        swing = 0
        while robot.clock.now_s() < sim_seconds:
            right = _BENCH_POSE_A if swing % 2 == 0 else _BENCH_POSE_B
            left = (-right[0], *right[1:])
            moves = [robot.arms["right"].move_to(right), robot.arms["left"].move_to(left)]
            while not all(move.done for move in moves) and robot.clock.now_s() < sim_seconds:
                robot.clock.advance(0.05)
            swing += 1
        wall_s = time.perf_counter() - started
        cpu_s = time.process_time() - started_cpu
        return robot.clock.now_s() / wall_s, wall_s, cpu_s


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
    """Physics real-time factor (both arms moving, no rendering) and eye-camera render times."""
    table = Table(title="nicol-app bench sim")
    table.add_column("measure")
    table.add_column("result", justify="right")
    table.add_column("target", justify="right")
    for timestep_s in (1.0 / 120.0, 1.0 / 240.0):
        config = SimConfig(timestep_s=timestep_s)
        factor, wall_s, cpu_s = measure_real_time_factor(config, sim_seconds)
        label = f"real-time factor, {1 / timestep_s:.0f} Hz physics, {sim_seconds:.0f} s sim"
        table.add_row(f"{label} (wall clock)", f"{factor:.1f}x", ">= 50x")
        table.add_row(f"{label} (process CPU time)", f"{factor * wall_s / cpu_s:.1f}x", ">= 50x")
    for width, height in ((96, 64), (640, 480)):
        seconds = measure_render_s(SimConfig(), width, height, frames)
        table.add_row(f"left-eye render {width}x{height}", f"{seconds * 1000:.1f} ms", "-")
    _console.print(table)
