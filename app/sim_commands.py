"""`nicol-app sim snapshot` and `nicol-app bench sim`: what a camera sees, and how fast the simulator runs."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from PIL import Image
from pydantic import ValidationError
from rich.console import Console
from rich.table import Table

from nicol.face import PRESET_NAMES, preset
from nicol.hardware.config_loader import load_yaml_model
from nicol.hardware.errors import ConfigError
from nicol.hardware.sim.config import SimConfig, grasp_object
from nicol.hardware.sim.robot import CAMERA_NAMES, SimRobot

sim_app = typer.Typer(no_args_is_help=True)
bench_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)

SETTLE_S = 0.5  # let objects come to rest on the table before a picture


def _parse_xy(text: str) -> tuple[float, float]:
    try:
        x_text, y_text = text.split(",")
        return float(x_text), float(y_text)
    except ValueError as error:
        raise ConfigError(f"expected X,Y in metres (e.g. 0.55,-0.3), got {text!r}", field="--object-at") from error


def load_sim_config(path: Path | None) -> SimConfig:
    """The sim configuration from a YAML file, or the defaults."""
    return SimConfig() if path is None else load_yaml_model(path, SimConfig)


def _with_object_at(config: SimConfig, object_at: str | None) -> SimConfig:
    if object_at is None:
        return config
    xy = _parse_xy(object_at)
    try:
        placed = grasp_object(xy)
    except ValidationError as error:
        raise ConfigError(error.errors()[0]["msg"].removeprefix("Value error, "), field="--object-at") from None
    others = [item for item in config.objects if item.name != placed.name]
    return config.model_copy(update={"objects": [placed, *others]})


@sim_app.command("snapshot")
def snapshot(
    out: Annotated[Path, typer.Option("--out", help="PNG file to write")],
    camera: Annotated[
        str, typer.Option("--camera", help="left_eye, right_eye, table, overview, or face (a portrait of the head)")
    ] = "overview",
    object_at: Annotated[str | None, typer.Option("--object-at", help="put the grasp object at table X,Y [m]")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="sim configuration YAML")] = None,
    width: Annotated[int | None, typer.Option("--width", help="override the camera's width [px]")] = None,
    height: Annotated[int | None, typer.Option("--height", help="override the camera's height [px]")] = None,
    face: Annotated[
        str | None, typer.Option("--face", help=f"show a face preset on the head first ({', '.join(PRESET_NAMES)})")
    ] = None,
) -> None:
    """Render what a camera sees in the standard look-at-table pose and write it as a PNG."""
    if camera not in CAMERA_NAMES:
        raise ConfigError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERA_NAMES)}", field="--camera")
    if face is not None and face not in PRESET_NAMES:
        raise ConfigError(f"unknown face preset {face!r}; choose one of {', '.join(PRESET_NAMES)}", field="--face")
    sim_config = _with_object_at(load_sim_config(config), object_at)
    if width is not None or height is not None:
        cameras = sim_config.cameras
        chosen = getattr(cameras, camera)
        resized = chosen.model_copy(
            update={"width_px": width or chosen.width_px, "height_px": height or chosen.height_px}
        )
        sim_config = sim_config.model_copy(update={"cameras": cameras.model_copy(update={camera: resized})})
    with SimRobot(sim_config) as robot:
        if face is not None:
            robot.face.show(preset(face))
        robot.clock.advance(SETTLE_S)
        image = robot.camera(camera).capture()
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(out)
    _console.print(f"wrote {out} ({image.shape[1]}x{image.shape[0]}, {camera} camera)")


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


@bench_app.command("sim")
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
