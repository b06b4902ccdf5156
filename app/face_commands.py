"""`nicol-app face ...`: look at NICOL's LED face without the robot, and put it on the face board.

A FACE argument is a preset name (neutral, happiness, sadness, surprise, anger, fear, disgust, clear) or the path of
an ASCII-art file (see `nicol.face.ascii_art`). Mistakes raise FaceError / NicolError, which the CLI turns into one
line and exit code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from nicol.face import FaceError, FaceFrame
from nicol.face.ascii_art import frame_to_art, read_frame_file
from nicol.face.codec import decode_part, encode_frame
from nicol.face.frame import BoolArray
from nicol.face.morph import morph
from nicol.face.presets import PRESET_NAMES, PRESETS, preset
from nicol.face.render import DEFAULT_LED_PITCH_PX, render_terminal, save_face_png, save_strip_png

DEFAULT_MORPH_STEPS = 5
DEFAULT_STRIP_LED_PITCH_PX = 6

face_app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    help=f"NICOL's LED face: show, morph and encode expressions ({', '.join(PRESET_NAMES)}).",
)

_NAME_HELP = f"A preset: {', '.join(PRESET_NAMES)}."
_FILE_HELP = "An ASCII-art file: 8 lines of left brow (8), right brow (8) and mouth (16), '#' on, '.' off."
_COLOUR_HELP = "Colour the LEDs orange with ANSI codes (default: when printing to a terminal)."

NameArgument = Annotated[str | None, typer.Argument(help=_NAME_HELP, metavar="NAME", show_default=False)]
FileOption = Annotated[Path | None, typer.Option("--file", "-f", help=_FILE_HELP, show_default=False)]
ColourOption = Annotated[bool | None, typer.Option("--colour/--no-colour", help=_COLOUR_HELP, show_default=False)]


@face_app.command("show")
def show_face(
    name: NameArgument = None,
    file: FileOption = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write a PNG of the head here.")] = None,
    terminal: Annotated[bool, typer.Option("--terminal", "-t", help="Draw the face in the terminal.")] = False,
    colour: ColourOption = None,
    led_pitch_px: Annotated[
        int, typer.Option(min=2, help="Pixels between two LEDs in the PNG.")
    ] = DEFAULT_LED_PITCH_PX,
) -> None:
    """Show a preset or an ASCII-art face as a PNG (--out) or in the terminal (the default)."""
    label, frame = _name_or_file(name, file)
    if out is not None:
        written = save_face_png(frame, out, led_pitch_px=led_pitch_px)
        typer.echo(f"wrote {written} ({label})")
    if terminal or out is None:
        _echo_face(frame, colour)


@face_app.command("morph")
def morph_faces(
    start: Annotated[str, typer.Argument(help="The face to start from: a preset name or an ASCII-art file.")],
    end: Annotated[str, typer.Argument(help="The face to end on: a preset name or an ASCII-art file.")],
    steps: Annotated[int, typer.Option(min=2, help="Frames in the morph, both ends included.")] = DEFAULT_MORPH_STEPS,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write the frames side by side as a PNG.")] = None,
    terminal: Annotated[bool, typer.Option("--terminal", "-t", help="Draw every frame in the terminal.")] = False,
    colour: ColourOption = None,
    led_pitch_px: Annotated[
        int, typer.Option(min=2, help="Pixels between two LEDs in the PNG.")
    ] = DEFAULT_STRIP_LED_PITCH_PX,
) -> None:
    """Morph one face into another in STEPS frames: a strip PNG (--out) or frame by frame in the terminal."""
    start_label, start_frame = _face_spec(start)
    end_label, end_frame = _face_spec(end)
    frames = morph(start_frame, end_frame, steps)
    if out is not None:
        written = save_strip_png(frames, out, led_pitch_px=led_pitch_px)
        typer.echo(f"wrote {written} ({start_label} -> {end_label}, {steps} frames)")
    if terminal or out is None:
        for index, frame in enumerate(frames, start=1):
            typer.echo(f"step {index}/{steps}")
            _echo_face(frame, colour)


@face_app.command("encode")
def encode_face(name: NameArgument = None, file: FileOption = None) -> None:
    """Print the three serial commands (rawm, rawl, rawr) that make the face board show a face."""
    _, frame = _name_or_file(name, file)
    for command in encode_frame(frame):
        typer.echo(command)


@face_app.command("decode")
def decode_face(
    commands: Annotated[list[str], typer.Argument(help="The rawm, rawl and rawr commands, in any order.")],
) -> None:
    """Draw the face that three serial commands show, as ASCII art (the format --file reads)."""
    bitmaps: dict[str, BoolArray] = {}
    for command in commands:
        part, bitmap = decode_part(command)
        if part in bitmaps:
            raise FaceError(f"two commands for the {part}; give one each of rawm, rawl and rawr")
        bitmaps[part] = bitmap
    missing = [part for part in ("mouth", "brow_left", "brow_right") if part not in bitmaps]
    if missing:
        raise FaceError(f"missing the command for: {', '.join(missing)} (give rawm, rawl and rawr)")
    typer.echo(frame_to_art(FaceFrame(bitmaps["brow_left"], bitmaps["brow_right"], bitmaps["mouth"])), nl=False)


@face_app.command("send")
def send_face(
    name: NameArgument = None,
    file: FileOption = None,
    port: Annotated[
        str | None, typer.Option(help="Serial port of the face board (default: the USB device made by *duino).")
    ] = None,
    reset_wait_s: Annotated[float, typer.Option(min=0.0, help="Seconds to wait for the board's reset.")] = 2.0,
    reply_timeout_s: Annotated[float, typer.Option(min=0.01, help="Seconds to wait for each reply.")] = 1.0,
) -> None:
    """Show a face on the real face board (or on an emulator's port)."""
    from nicol.hardware.real.face_board import FaceBoard

    label, frame = _name_or_file(name, file)
    with FaceBoard(port, reset_wait_s=reset_wait_s, reply_timeout_s=reply_timeout_s) as board:
        if name is not None:
            board.show_preset(name)
        else:
            board.show(frame)
        typer.echo(f"face board on {board.port}: showing {label}")


def _name_or_file(name: str | None, file: Path | None) -> tuple[str, FaceFrame]:
    """The face named on the command line, and a label for messages."""
    if name is not None and file is not None:
        raise FaceError(f"give either a preset name or --file, not both (got {name!r} and {str(file)!r})")
    if file is not None:
        return str(file), read_frame_file(file)
    if name is None:
        raise FaceError(f"name a preset ({', '.join(PRESET_NAMES)}) or give --file ART.txt")
    return name.strip().lower(), preset(name)


def _face_spec(spec: str) -> tuple[str, FaceFrame]:
    """A preset name or, failing that, an existing ASCII-art file."""
    key = spec.strip().lower()
    if key in PRESETS:
        return key, PRESETS[key]
    path = Path(spec)
    if path.is_file():
        return str(path), read_frame_file(path)
    raise FaceError(f"unknown face {spec!r}: not a preset ({', '.join(PRESET_NAMES)}) nor an ASCII-art file")


def _echo_face(frame: FaceFrame, colour: bool | None) -> None:
    use_colour = sys.stdout.isatty() if colour is None else colour
    typer.echo(render_terminal(frame, colour=use_colour), nl=False, color=use_colour)
