"""`nicol-app sim snapshot`: what a camera sees (the lab's `bench sim` times the simulator)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from PIL import Image
from pydantic import ValidationError
from rich.console import Console

from nicol.config.errors import ConfigError
from nicol.config.loader import load_yaml_model, validation_message
from nicol.face import PRESET_NAMES, preset
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import CAMERA_NAMES, SimRobot
from nicol.hardware.world import grasp_object

sim_app = typer.Typer(no_args_is_help=True)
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
        raise ConfigError(validation_message(error.errors()[0]), field="--object-at") from None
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
