"""`nicol-app config check robot.yaml`: validate a robot configuration before anything is plugged in."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from nicol.hardware.real.config import example_config_text, load_robot_config, missing_ports

config_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)


@config_app.command("check")
def check(
    path: Annotated[Path, typer.Argument(help="robot configuration YAML")],
    strict: Annotated[bool, typer.Option("--strict", help="a port that is not present is an error (exit 2)")] = False,
) -> None:
    """Load and check a robot file; every problem is printed as file:line:col: field: message (exit 2). A serial
    port that is not present now is a warning line naming it and its bus (an error with --strict)."""
    config = load_robot_config(path)
    joints = config.all_joints()
    buses = ", ".join(f"{name} ({bus.port})" for name, bus in config.buses.items())
    _console.print(f"{path}: OK, {len(joints)} servos on {len(config.buses)} buses: {buses}", soft_wrap=True)
    absent = missing_ports(config)
    for user, port in absent:
        _console.print(f"{path}: warning: port {port} of {user} is not present", soft_wrap=True)
    if absent and strict:
        raise typer.Exit(2)


@config_app.command("example")
def example() -> None:
    """Print the example robot file (NICOL's defaults) to start a configuration from."""
    typer.echo(example_config_text(), nl=False)
