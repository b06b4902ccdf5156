"""Where each room's sub-commands are mounted on the `nicol-app` command."""

from __future__ import annotations

import typer


def register_commands(app: typer.Typer) -> None:
    """Mount every sub-command group; imports stay inside so `nicol-app --help` starts fast."""
    from nicol.app import scenario_commands
    from nicol.app.config_commands import config_app
    from nicol.app.demo_commands import demo_app
    from nicol.app.face_commands import face_app
    from nicol.app.hw_commands import bench_bus, hw_app
    from nicol.app.ik_commands import bench_ik, ik_app
    from nicol.app.model_commands import model_app
    from nicol.app.sim_commands import bench_app, sim_app
    from nicol.app.vision_commands import bench_vision, dataset_app, vision_app

    scenario_commands.register(app)
    from nicol.app.scenario_bench import bench_scenario

    bench_app.command("scenario")(bench_scenario)
    from nicol.app.objects_bench import bench_objects

    bench_app.command("objects")(bench_objects)
    from nicol.app.console.bench import bench_console

    bench_app.command("console")(bench_console)
    app.add_typer(model_app, name="model", help="The robot model: write NICOL's URDF.")
    app.add_typer(sim_app, name="sim", help="The pybullet simulator: render what a camera sees.")
    bench_app.command("ik")(bench_ik)
    bench_app.command("vision")(bench_vision)
    bench_app.command("bus")(bench_bus)
    app.add_typer(bench_app, name="bench", help="Benchmarks; figures go to docs/benchmarks.md.")
    app.add_typer(ik_app, name="ik", help="Inverse kinematics: solve batches of tool poses for NICOL's arms.")
    app.add_typer(face_app, name="face", help="NICOL's LED face: show and morph expressions.")
    app.add_typer(dataset_app, name="dataset", help="Datasets of eye pictures for the vision models.")
    app.add_typer(vision_app, name="vision", help="Vision: locate the grasp object, train the models.")
    app.add_typer(hw_app, name="hw", help="The real robot's DYNAMIXEL buses: find the servos on a port.")
    app.add_typer(config_app, name="config", help="Robot configuration files: check one, print the example.")
    app.add_typer(demo_app, name="demo", help="Demos in the simulator: the social cues.")
