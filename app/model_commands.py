"""`nicol-app model ...`: NICOL's generated robot model from the command line (URDF, joints and frames, collisions).

The URDF is derived from the kinematics table on demand, so there is no file in the repository that could go stale;
`model urdf` writes it for tools outside the project (RViz, a URDF viewer). Mistakes raise ConfigError / ModelError,
which the CLI turns into one line and exit code 2.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from nicol.config.errors import ConfigError
from nicol.hardware.errors import ModelError
from nicol.hardware.model.kinematics import Kinematics, all_movable_joint_names
from nicol.hardware.model.parts import (
    EYE_CAMERA_FRAMES,
    FACE_DISPLAY_LINK,
    GAZE_FRAMES,
    HOME_ARM_RAD,  # the other arm stays at home while one arm is checked
    SIDES,
    TABLE_CAMERA_FRAME,
    Side,
    arm_base_frame,
    arm_joint_names,
    arm_tool_frame,
)
from nicol.hardware.model.table import load_table
from nicol.hardware.model.urdf import build_urdf, write_urdf

EXIT_COLLIDES = 1  # `check-collisions` found contact: scripts can test the exit code

model_app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    help="NICOL's robot model, generated from its kinematics table: URDF, joints, frames, self-collisions.",
)


class Arm(StrEnum):
    right = "right"
    left = "left"


def _frames_of_interest() -> list[tuple[str, str]]:
    """(frame, what it is) for the frames skills and cameras use, from parts.py."""
    frames: list[tuple[str, str]] = []
    for side in SIDES:
        frames.append((arm_base_frame(side), f"{side} arm base"))
        frames.append((arm_tool_frame(side), f"{side} arm tool"))
    frames.append((GAZE_FRAMES[0], "gaze ray start"))
    frames.append((GAZE_FRAMES[1], "gaze ray end"))
    for eye, frame in EYE_CAMERA_FRAMES.items():
        frames.append((frame, f"{eye.replace('_', ' ')} camera"))
    frames.append((TABLE_CAMERA_FRAME, "table camera"))
    frames.append((FACE_DISPLAY_LINK, "LED face panel"))
    return frames


def _home_kinematics() -> Kinematics:
    kinematics = Kinematics()
    for side in SIDES:
        kinematics.set_arm(side, HOME_ARM_RAD[side])
    return kinematics


@model_app.command("urdf")
def urdf(
    out: Annotated[str, typer.Option("--out", "-o", help="Where to write the URDF; '-' prints it.")] = "nicol.urdf",
    for_physics: Annotated[
        bool, typer.Option("--for-physics", help="give massless frame links a tiny inertia (pybullet, Gazebo)")
    ] = False,
) -> None:
    """Write NICOL's URDF (primitive shapes, no meshes) generated from the kinematics table."""
    if out == "-":
        typer.echo(build_urdf(for_physics=for_physics), nl=False)
        return
    try:
        written = write_urdf(Path(out), for_physics=for_physics)
    except OSError as error:
        raise ConfigError(f"cannot write the URDF: {error.strerror or error}", source=out) from None
    robot = ET.fromstring(written.read_text(encoding="utf-8"))
    typer.echo(f"wrote {written.resolve()} ({len(robot.findall('joint'))} joints, {len(robot.findall('link'))} links)")


@model_app.command("info")
def info() -> None:
    """List every movable joint with its limits, and where the frames of interest are in the home pose."""
    table = load_table()
    console = Console(highlight=False, emoji=False)
    joints = Table(title="Movable joints", title_justify="left")
    joints.add_column("part")
    joints.add_column("joint", no_wrap=True)
    for column in ("lower [rad]", "upper [rad]", "max speed [rad/s]"):
        joints.add_column(escape(column), justify="right")
    for part, names in all_movable_joint_names().items():
        for name in names:
            spec = table.joint_by_name[name]
            joints.add_row(
                part.replace("_", " "),
                name,
                f"{spec.lower_rad:.4f}",
                f"{spec.upper_rad:.4f}",
                f"{spec.velocity_rad_s:g}",
            )
    console.print(joints)

    kinematics = _home_kinematics()
    frames = Table(title="Frames in the home pose (world coordinates)", title_justify="left")
    frames_of_interest = _frames_of_interest()
    frames.add_column("frame", no_wrap=True, min_width=max(len(frame) for frame, _ in frames_of_interest))
    frames.add_column("what")
    for column in ("x [m]", "y [m]", "z [m]"):
        frames.add_column(escape(column), justify="right", no_wrap=True)
    for frame, what in frames_of_interest:
        x_m, y_m, z_m = kinematics.frame_pose(frame)[:3, 3]
        frames.add_row(frame, what, f"{x_m:.3f}", f"{y_m:.3f}", f"{z_m:.3f}")
    console.print(frames)


def parse_arm_joints(side: Side, text: str) -> list[float]:
    """'a,b,c,...' (brackets allowed) -> the arm's joint values [rad], checked against count and limits."""
    names = arm_joint_names(side)
    parts = [part.strip() for part in text.strip().strip("[]").split(",")]
    if len(parts) != len(names):
        raise ConfigError(
            f"the {side} arm needs {len(names)} comma-separated values in rad ({', '.join(names)}), got {len(parts)}",
            field="--joints",
        )
    lower, upper = load_table().limits(names)
    values: list[float] = []
    for index, (name, part) in enumerate(zip(names, parts, strict=True)):
        try:
            value = float(part)
        except ValueError:
            raise ConfigError(f"{name}: {part!r} is not a number", field="--joints") from None
        if not math.isfinite(value):
            raise ConfigError(f"{name}: {part!r} is not a finite number", field="--joints")
        if not lower[index] <= value <= upper[index]:
            raise ModelError(f"{name} = {value:g} rad is outside its limits [{lower[index]:g}, {upper[index]:g}] rad")
        values.append(value)
    return values


@model_app.command("check-collisions")
def check_collisions(
    joints: Annotated[str, typer.Option("--joints", "-j", help="The arm's 8 joint values in rad, comma-separated.")],
    arm: Annotated[
        Arm, typer.Option("--arm", "-a", help="Which arm; the other one stays in the home pose.")
    ] = Arm.right,
) -> None:
    """Check one arm's joint values for self-collision (other arm, torso, head, table); exit 1 on contact."""
    side: Side = "right" if arm is Arm.right else "left"
    values = parse_arm_joints(side, joints)
    kinematics = _home_kinematics()
    kinematics.set_arm(side, values)
    collisions = sorted({tuple(sorted((hit.link_a, hit.link_b))) for hit in kinematics.self_collisions()})
    distance_mm = kinematics.min_distance_m() * 1000.0
    if not collisions:
        typer.echo(f"no self-collision; the closest checked pair is {distance_mm:.1f} mm apart")
        return
    depth = f", deepest penetration {-distance_mm:.1f} mm" if distance_mm < 0.0 else ""
    typer.echo(f"{len(collisions)} colliding link pair(s){depth}:")
    for link_a, link_b in collisions:
        typer.echo(f"  {link_a} <-> {link_b}")
    raise typer.Exit(EXIT_COLLIDES)
