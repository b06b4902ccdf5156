"""`nicol-app bench objects`: `locate` by description over random sim scenes of several declared objects.

Each scene stands 2 to 5 objects (cylinders of two colours, boxes of one) of random sizes and colours from a palette
of clearly distinct hues anywhere either arm reaches, all described differently (so every `locate` has one right
answer). The head takes the whole-table scan's looks; every object is searched for in every look's frame, and the
answer is decided as the skill decides it. Figures: position error per object found (median, 99th percentile),
wrong answers (a position that is not the named object's), the found rate, and the time the search takes per
`locate` on one core (frames, head motion and the one-time compilation excluded; the render time is given apart).

`--eyes fisheye` renders the eye through its fisheye lens (at `--fisheye-width`) and rectifies each frame to the
pinhole view `locate` works on, as the real eyes' driver does; the table then gives the time one rectification
takes with the real eye's maps (a 4096 x 2160 fisheye frame to 640 x 480, on one core).

One table per measure group (`TABLES`), so pick-up success can be added beside it as a second table.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Literal

import cv2
import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from nicol.config.errors import ConfigError
from nicol.hardware.model.camera import EYE_SENSOR_RESOLUTION_PX, FisheyeLens, RectifiedView, Rectifier
from nicol.hardware.model.parts import HEAD_JOINTS
from nicol.hardware.sim.config import CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig
from nicol.lab.palette import PALETTE_RGB
from nicol.skills.vision.describe import Candidate, DescribedLocator, merge_candidates
from nicol.skills.vision.looks import ObjectLooks

_console = Console(highlight=False, soft_wrap=True, emoji=False)

REACH_X_M = (0.30, 0.75)  # where either arm reaches on the table (right: y < 0, left: y > 0)
REACH_Y_M = (-0.70, 0.70)
MIN_SEPARATION_M = 0.15  # objects stand at least this far apart (centre to centre)
WRONG_ANSWER_M = 0.02  # an answer farther than this from the named object is another object's or none's
OBJECTS_PER_SCENE = (2, 5)
Eyes = Literal["pinhole", "fisheye"]
RECTIFY_REPEATS = 50


@dataclass
class Trial:
    """One `locate`: its answer's error [m] (None: no answer), whether it was another object, the time [s]."""

    error_m: float | None
    wrong: bool
    search_s: float
    reason: str = ""
    confidence: float = 0.0
    scene: int = 0


@dataclass
class ObjectsFigures:
    trials: list[Trial] = field(default_factory=list)
    render_s: list[float] = field(default_factory=list)
    scenes: int = 0
    eyes: Eyes = "pinhole"
    fisheye_resolution_px: tuple[int, int] | None = None
    rectify_s: list[float] = field(default_factory=list)  # the real eye's rectification, one frame each

    @property
    def errors_m(self) -> list[float]:
        return [t.error_m for t in self.trials if t.error_m is not None and not t.wrong]


def draw_scene(rng: np.random.Generator) -> list[ObjectConfig]:
    """2-5 objects, each described differently, at least `MIN_SEPARATION_M` apart, where an arm reaches."""
    count = int(rng.integers(OBJECTS_PER_SCENE[0], OBJECTS_PER_SCENE[1] + 1))
    names = list(PALETTE_RGB)
    placed: list[ObjectConfig] = []
    seen: set[tuple[str, ...]] = set()
    while len(placed) < count:
        xy = (float(rng.uniform(*REACH_X_M)), float(rng.uniform(*REACH_Y_M)))
        if any(math.dist(xy, other.position_xy_m) < MIN_SEPARATION_M for other in placed):
            continue
        shape = "cylinder" if rng.random() < 0.6 else "box"
        top, bottom = (str(c) for c in rng.choice(names, size=2, replace=False))
        key = (shape, top, bottom) if shape == "cylinder" else (shape, bottom)
        if key in seen:
            continue
        seen.add(key)
        name = f"object_{len(placed)}"
        if shape == "cylinder":
            radius_m, height_m = float(rng.uniform(0.025, 0.045)), float(rng.uniform(0.08, 0.18))
            item = ObjectConfig(
                name=name,
                shape="cylinder",
                position_xy_m=xy,
                radius_m=radius_m,
                height_m=height_m,
                top_colour_rgb=PALETTE_RGB[top],
                bottom_colour_rgb=PALETTE_RGB[bottom],
            )
        else:
            size = (float(rng.uniform(0.04, 0.08)), float(rng.uniform(0.04, 0.08)), float(rng.uniform(0.05, 0.15)))
            item = ObjectConfig(
                name=name,
                shape="box",
                position_xy_m=xy,
                size_m=size,
                yaw_rad=float(rng.uniform(-math.pi, math.pi)),
                top_colour_rgb=PALETTE_RGB[bottom],
                bottom_colour_rgb=PALETTE_RGB[bottom],
            )
        placed.append(item)
    return placed


def measure_scene(
    robot: SimRobot, objects: list[ObjectConfig], locator: DescribedLocator, into: ObjectsFigures
) -> None:
    """Put the scene on the table, take the scan's looks, locate every object from them."""
    # locate's module brings torch (the learned pipelines): imported when the bench runs, not when the CLI starts
    from nicol.skills.vision.locate import SCAN_HEAD_POSES_RAD, DescribeRequest, ObjectNotFoundError, decide

    world = robot.world
    for name in list(world.objects):
        world.remove_object(name)
    for item in objects:
        world.add_object(item)
    camera = robot.cameras["left_eye"]
    frames = []
    for yaw, pitch in SCAN_HEAD_POSES_RAD["table"]:
        world.reset_joints(dict(zip(HEAD_JOINTS, (yaw, pitch), strict=True)))
        start = time.perf_counter()
        frame = camera.capture()
        into.render_s.append(time.perf_counter() - start)
        height, width = frame.shape[:2]
        frames.append((frame, locator.eye_model.camera_view("left_eye", camera, (yaw, pitch), width, height)))
    declared = [ObjectLooks.from_declaration(item) for item in objects]
    for item, looks in zip(objects, declared, strict=True):
        others = tuple(other for other in declared if other is not looks)
        start = time.process_time()
        found: list[Candidate] = []
        for frame, view in frames:
            seen = locator.search(frame, view, looks, others).candidates
            found = merge_candidates([*found, *seen], looks.footprint_radius_m)
        try:
            answer = decide(DescribeRequest(looks, others), found)
        except ObjectNotFoundError as error:
            into.trials.append(Trial(None, False, time.process_time() - start, str(error)))
            continue
        elapsed = time.process_time() - start
        error_m = math.dist((answer.x_m, answer.y_m), item.position_xy_m)
        into.trials.append(Trial(error_m, error_m > WRONG_ANSWER_M, elapsed, "", answer.confidence, into.scenes))
    into.scenes += 1


def rectification_times_s(rng: np.random.Generator, repeats: int = RECTIFY_REPEATS) -> list[float]:
    """One core's time to rectify a frame of the real eye (4096 x 2160 fisheye, the ideal lens) to 640 x 480, and
    the rectified picture's conversion to RGB: what the real driver does per frame (maps made once, not timed)."""
    lens = FisheyeLens.ideal(*EYE_SENSOR_RESOLUTION_PX)
    rectifier = Rectifier(RectifiedView.looking_ahead(lens, EYE_SENSOR_RESOLUTION_PX))
    width, height = EYE_SENSOR_RESOLUTION_PX
    frame = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    rectifier.rectify(frame)  # the first remap pays for touching the maps' pages
    times = []
    for _ in range(repeats):
        start = time.process_time()  # the core's time, not the wall's: other processes do not count
        cv2.cvtColor(rectifier.rectify(frame), cv2.COLOR_BGR2RGB)
        times.append(time.process_time() - start)
    return times


def run_bench(
    scenes: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
    eyes: Eyes = "pinhole",
    fisheye_resolution_px: tuple[int, int] = (1024, 540),
) -> ObjectsFigures:
    rng = np.random.default_rng(seed)
    figures = ObjectsFigures(eyes=eyes, fisheye_resolution_px=fisheye_resolution_px if eyes == "fisheye" else None)
    locator = DescribedLocator()
    locator.warm_up()  # the ray casting's compilation (or its load from the cache) is not a search's time
    cv2.setNumThreads(1)  # one core, as the targets are stated
    if eyes == "fisheye":
        figures.rectify_s = rectification_times_s(np.random.default_rng(seed))
    cameras = CamerasConfig(eyes=eyes, fisheye_resolution_px=fisheye_resolution_px)
    with SimRobot(SimConfig(objects=[], cameras=cameras)) as robot:
        for index in range(scenes):
            measure_scene(robot, draw_scene(rng), locator, figures)
            if progress is not None:
                progress(index + 1)
    return figures


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def vision_table(figures: ObjectsFigures, scenes: int, seed: int) -> Table:
    """Position error, wrong answers, found rate and time, each beside its target."""
    trials = figures.trials
    errors_mm = [e * 1000 for e in figures.errors_m]
    found = sum(1 for t in trials if t.error_m is not None and not t.wrong)
    wrong = sum(1 for t in trials if t.wrong)
    times_ms = [t.search_s * 1000 for t in trials]
    eyes = ""
    if figures.fisheye_resolution_px is not None:
        width, height = figures.fisheye_resolution_px
        eyes = f" --eyes fisheye --fisheye-width {width}"
        seen = f"rectified {width} x {height} fisheye frames"
    else:
        seen = "pinhole frames"
    table = Table(
        title=f"nicol-app bench objects --scenes {scenes} --seed {seed}{eyes}: locate by description on {seen} "
        f"({len(trials)} locates in {figures.scenes} scenes)"
    )
    table.add_column("measure")
    table.add_column("result", justify="right")
    table.add_column("target", justify="right")
    table.add_row(
        "position error per object found, median",
        f"{statistics.median(errors_mm):.2f} mm" if errors_mm else "-",
        "<= 3 mm",
    )
    table.add_row("position error, 99th percentile", f"{_percentile(errors_mm, 99):.2f} mm", "<= 10 mm")
    table.add_row("position error, largest", f"{max(errors_mm, default=math.nan):.2f} mm", "")
    table.add_row("wrong answers (another object's position)", f"{wrong}", "0")
    table.add_row("found (every scene unambiguous)", f"{100.0 * found / max(1, len(trials)):.1f} %", ">= 99 %")
    table.add_row("search time per locate (3 looks), median", f"{statistics.median(times_ms):.1f} ms", "<= 20 ms")
    table.add_row("search time per locate, 95th percentile", f"{_percentile(times_ms, 95):.1f} ms", "")
    renders_ms = [r * 1000 for r in figures.render_s]
    table.add_row("render of one eye frame (excluded above), median", f"{statistics.median(renders_ms):.1f} ms", "")
    if figures.rectify_s:
        rectify_ms = [r * 1000 for r in figures.rectify_s]
        table.add_row(
            "rectification of one real eye frame (4096 x 2160 to 640 x 480), median",
            f"{statistics.median(rectify_ms):.2f} ms",
            "<= 10 ms",
        )
    return table


# Each table of locating: a function of the figures. Pick-up success is a bench of its own (lab/pickup_bench.py).
TABLES: list[Callable[[ObjectsFigures, int, int], Table]] = [vision_table]


def bench_objects(
    scenes: Annotated[int, typer.Option("--scenes", help="random scenes of 2-5 objects")] = 100,
    seed: Annotated[int, typer.Option("--seed", help="seed of the scenes (the tuning used seeds below 100)")] = 2026,
    pickup_scenes: Annotated[
        int, typer.Option("--pickup-scenes", help="random scenes for the pick-up table (0: locate only)")
    ] = 50,
    eyes: Annotated[
        str, typer.Option("--eyes", help="pinhole: the eyes rendered as pinholes; fisheye: rendered through the lens")
    ] = "pinhole",
    fisheye_width: Annotated[
        int,
        typer.Option(
            "--fisheye-width",
            help="with --eyes fisheye: the fisheye frame's width [px], its height as the sensor's shape",
        ),
    ] = 1024,
) -> None:
    """Locate by description over random scenes (position error, wrong answers, found rate, time per locate), then
    pick every object of other random scenes up with the arm that reaches it (success, refusals, others disturbed)."""
    if scenes < 1:
        raise ConfigError(f"must be at least 1, got {scenes}", field="--scenes")
    if pickup_scenes < 0:
        raise ConfigError(f"must be 0 or more, got {pickup_scenes}", field="--pickup-scenes")
    if eyes not in ("pinhole", "fisheye"):
        raise ConfigError(f"must be pinhole or fisheye, got {eyes!r}", field="--eyes")
    if not 64 <= fisheye_width <= EYE_SENSOR_RESOLUTION_PX[0]:
        raise ConfigError(
            f"must lie within 64..{EYE_SENSOR_RESOLUTION_PX[0]}, got {fisheye_width}", field="--fisheye-width"
        )
    sensor_width, sensor_height = EYE_SENSOR_RESOLUTION_PX
    fisheye_px = (fisheye_width, round(fisheye_width * sensor_height / sensor_width))
    figures = run_bench(
        scenes, seed, eyes="fisheye" if eyes == "fisheye" else "pinhole", fisheye_resolution_px=fisheye_px
    )
    for make in TABLES:
        _console.print(make(figures, scenes, seed))
    missed = [t.reason for t in figures.trials if t.error_m is None]
    for reason in missed[:10]:
        _console.print(f"not found: {reason}")
    if pickup_scenes:
        from nicol.lab.pickup_bench import pickup_bench, pickup_markdown

        pickups = pickup_bench(pickup_scenes, seed)
        _console.print(pickup_markdown(pickups), markup=False)  # its reasons are long: Markdown wraps, a grid cuts
        for disturbance in pickups.disturbances:
            _console.print(f"disturbed: {disturbance}")
