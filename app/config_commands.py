"""`nicol-app config check robot.yaml`: validate a robot configuration before anything is plugged in."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from nicol.hardware.real.config import example_config_text, load_robot_config

config_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False)


@config_app.command("check")
def check(path: Annotated[Path, typer.Argument(help="robot configuration YAML")]) -> None:
    """Load and check a robot file; every problem is printed as file:line:col: field: message (exit 2)."""
    config = load_robot_config(path)
    joints = config.all_joints()
    buses = ", ".join(f"{name} ({bus.port})" for name, bus in config.buses.items())
    _console.print(f"{path}: OK, {len(joints)} servos on {len(config.buses)} buses: {buses}", soft_wrap=True)


@config_app.command("example")
def example() -> None:
    """Print the example robot file (NICOL's defaults) to start a configuration from."""
    typer.echo(example_config_text(), nl=False)
