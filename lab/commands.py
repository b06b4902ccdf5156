"""What the lab adds to `nicol-app`: the benchmarks, `dataset make` and `vision train`.

The CLI root loads this module by name (`nicol.app.commands.LAB_COMMANDS`), the one place a runtime room reaches
the lab, and mounts these commands where they always were. Heavy imports (torch, the simulator's scenes) stay
inside the commands, so `nicol-app --help` starts fast.
"""

from __future__ import annotations

from collections.abc import Callable

import typer

from nicol.lab.bus_bench import bench_bus
from nicol.lab.camera_bench import bench_camera
from nicol.lab.console_bench import bench_console
from nicol.lab.ik.commands import bench_ik
from nicol.lab.objects_bench import bench_objects, bench_pickup
from nicol.lab.scenario_bench import bench_scenario
from nicol.lab.sim_bench import bench_sim
from nicol.lab.vision.commands import bench_vision, dataset_app, vision_train

# `nicol-app bench NAME`, in the order `nicol-app bench --help` lists them.
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "sim": bench_sim,
    "scenario": bench_scenario,
    "objects": bench_objects,
    "pickup": bench_pickup,
    "ik": bench_ik,
    "vision": bench_vision,
    "console": bench_console,
    "bus": bench_bus,
    "camera": bench_camera,
}
# `nicol-app vision NAME`, beside the runtime's `vision locate`.
VISION_COMMANDS: dict[str, Callable[..., None]] = {"train": vision_train}
DATASET_APP: typer.Typer = dataset_app
DATASET_HELP = "Datasets of eye pictures for the vision models."
