"""Where each room's sub-commands are mounted on the `nicol-app` command."""

from __future__ import annotations

import typer


def register_commands(app: typer.Typer) -> None:
    """Mount every sub-command group; imports stay inside so `nicol-app --help` starts fast."""
    from nicol.app import scenario_commands
    from nicol.app.demo_commands import demo_app
    from nicol.app.face_commands import face_app
    from nicol.app.model_commands import model_app
    from nicol.app.sim_commands import bench_app, sim_app

    scenario_commands.register(app)
    app.add_typer(model_app, name="model", help="The robot model: write NICOL's URDF.")
    app.add_typer(sim_app, name="sim", help="The pybullet simulator: render what a camera sees.")
    app.add_typer(bench_app, name="bench", help="Benchmarks; figures go to docs/benchmarks.md.")
    app.add_typer(face_app, name="face", help="NICOL's LED face: show and morph expressions.")
    app.add_typer(demo_app, name="demo", help="Demos in the simulator: the social cues.")
