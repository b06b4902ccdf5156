"""`nicol-app vision locate`: where the grasp object stands, from one eye picture (the runtime's locator)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from nicol.config.errors import ConfigError


def vision_locate(
    image: Annotated[Path, typer.Option("--image", help="a left-eye picture in the look-at-table pose (PNG)")],
    pipeline: Annotated[str, typer.Option("--pipeline", help="cnn (default) or colour")] = "cnn",
    weights: Annotated[Path | None, typer.Option("--weights", help="folder with cnn_xy.pt and mlp_xy.pt")] = None,
) -> None:
    """Where the grasp object stands on the table, as JSON (exit 1 with found false when it is not seen)."""
    from nicol.skills.vision.locate import Locator, ObjectNotFoundError
    from nicol.skills.vision.pictures import read_picture
    from nicol.skills.vision.pipelines import LEARNED_PIPELINES

    if pipeline not in LEARNED_PIPELINES:
        raise ConfigError(f"unknown pipeline {pipeline!r}; choose cnn or colour", field="--pipeline")
    frame = read_picture(image)  # bounded: a regular file whose header claims at most the largest camera frame
    locator = Locator(weights)
    try:
        location = locator.locate_frame(frame, pipeline)
    except ObjectNotFoundError as missing:
        typer.echo(json.dumps({"found": False, "reason": str(missing)}))
        raise typer.Exit(1) from None
    typer.echo(json.dumps(location.as_json()))
