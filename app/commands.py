"""Where each room's sub-commands are mounted on the `nicol-app` command."""

from __future__ import annotations

import importlib

import typer

# The runtime's one door into the lab (datasets, training, evaluation, benchmarks): loaded by name when the CLI
# is built, so no runtime module imports the lab (tests/test_architecture.py holds every room to its imports).
LAB_COMMANDS = "nicol.lab.commands"


def register_commands(app: typer.Typer) -> None:
    """Mount every sub-command group; imports stay inside so `nicol-app --help` starts fast."""
    from nicol.app import scenario_commands
    from nicol.app.camera_commands import camera_app
    from nicol.app.config_commands import config_app
    from nicol.app.demo_commands import demo_app
    from nicol.app.face_commands import face_app
    from nicol.app.hw_commands import hw_app
    from nicol.app.ik_commands import ik_app
    from nicol.app.model_commands import model_app
    from nicol.app.sim_commands import sim_app
    from nicol.app.vision_commands import vision_locate

    lab = importlib.import_module(LAB_COMMANDS)
    bench_app = typer.Typer(no_args_is_help=True)
    vision_app = typer.Typer(no_args_is_help=True)
    scenario_commands.register(app)
    for name, bench in lab.BENCH_COMMANDS.items():
        bench_app.command(name)(bench)
    for name, command in lab.VISION_COMMANDS.items():
        vision_app.command(name)(command)
    vision_app.command("locate")(vision_locate)
    app.add_typer(model_app, name="model", help="The robot model: write NICOL's URDF.")
    app.add_typer(sim_app, name="sim", help="The pybullet simulator: render what a camera sees.")
    app.add_typer(bench_app, name="bench", help="Benchmarks; figures go to docs/benchmarks.md.")
    app.add_typer(ik_app, name="ik", help="Inverse kinematics: solve batches of tool poses for NICOL's arms.")
    app.add_typer(face_app, name="face", help="NICOL's LED face: show and morph expressions.")
    app.add_typer(lab.DATASET_APP, name="dataset", help=lab.DATASET_HELP)
    app.add_typer(vision_app, name="vision", help="Vision: locate the grasp object, train the models.")
    app.add_typer(hw_app, name="hw", help="The real robot's DYNAMIXEL buses: find the servos on a port.")
    app.add_typer(
        camera_app, name="camera", help="Calibrating an eye: capture pictures, fit its lens, find its pose on the head."
    )
    app.add_typer(config_app, name="config", help="Robot configuration files: check one, print the example.")
    app.add_typer(demo_app, name="demo", help="Demos in the simulator: the social cues.")
    from nicol.app.study.commands import register as register_study

    register_study(app)
