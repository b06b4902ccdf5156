"""`nicol-app face ...` through typer's test runner (and through the real entry point once it imports)."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from nicol.app.face_commands import face_app
from nicol.face import FaceError
from nicol.face.ascii_art import frame_from_art, frame_to_art
from nicol.face.codec import encode_frame
from nicol.face.presets import preset
from nicol.face.render import STRIP_GAP_PX, face_layout
from nicol.hardware.emulated.face_board import FaceBoardEmulator

runner = CliRunner()

CUSTOM_ART = """\
#.......  .......#  ................
.#......  ......#.  ................
..#.....  .....#..  ................
...#####  #####...  ................
........  ........  ................
........  ........  ..############..
........  ........  ..#..........#..
........  ........  ...##########...
"""


def png_size(path: Path) -> tuple[int, int]:
    with Image.open(io.BytesIO(path.read_bytes())) as image:
        return image.size


@pytest.fixture
def art_file(tmp_path: Path) -> Path:
    path = tmp_path / "art.txt"
    path.write_text(CUSTOM_ART, encoding="utf-8")
    return path


def test_show_writes_a_png_and_says_where(tmp_path: Path) -> None:
    out = tmp_path / "faces" / "face.png"
    result = runner.invoke(face_app, ["show", "happiness", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    layout = face_layout()
    assert png_size(out) == (layout.width_px, layout.height_px)


def test_show_in_the_terminal() -> None:
    result = runner.invoke(face_app, ["show", "neutral", "--terminal", "--no-colour"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert len(lines) == 9
    assert lines[2] == "▀" * 8 + " " * 4 + "▀" * 8


def test_show_in_colour() -> None:
    result = runner.invoke(face_app, ["show", "anger", "--terminal", "--colour"])
    assert result.exit_code == 0
    assert "\x1b[38;2;" in result.output


def test_show_a_custom_file(art_file: Path, tmp_path: Path) -> None:
    result = runner.invoke(face_app, ["show", "--file", str(art_file), "--terminal", "--no-colour"])
    assert result.exit_code == 0, result.output
    assert result.output.splitlines()[0] == "▀▄" + " " * 16 + "▄▀"
    out = tmp_path / "custom.png"
    result = runner.invoke(face_app, ["show", "--file", str(art_file), "--out", str(out)])
    assert result.exit_code == 0 and out.is_file()


def test_morph_writes_a_strip(tmp_path: Path) -> None:
    out = tmp_path / "strip.png"
    result = runner.invoke(face_app, ["morph", "neutral", "happiness", "--steps", "5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out} (neutral -> happiness, 5 frames)" in result.output
    single = face_layout(6)
    assert png_size(out) == (5 * single.width_px + 4 * STRIP_GAP_PX, single.height_px)


def test_morph_in_the_terminal_from_a_file(art_file: Path) -> None:
    result = runner.invoke(face_app, ["morph", str(art_file), "sadness", "--steps", "3", "--no-colour"])
    assert result.exit_code == 0, result.output
    assert [line for line in result.output.splitlines() if line.startswith("step ")] == [
        "step 1/3",
        "step 2/3",
        "step 3/3",
    ]


def test_encode_prints_the_three_serial_strings() -> None:
    result = runner.invoke(face_app, ["encode", "happiness"])
    assert result.exit_code == 0
    assert result.output.splitlines() == [
        "rawm00000810204040404040402010080000",
        "rawl1010101008080808",
        "rawr0808080810101010",
    ]


def test_encode_a_file(art_file: Path) -> None:
    result = runner.invoke(face_app, ["encode", "--file", str(art_file)])
    assert result.output.splitlines() == list(encode_frame(frame_from_art(CUSTOM_ART)))


def test_decode_draws_the_art() -> None:
    commands = list(encode_frame(preset("surprise")))
    result = runner.invoke(face_app, ["decode", commands[2], commands[0], commands[1]])
    assert result.exit_code == 0, result.output
    assert result.output == frame_to_art(preset("surprise"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["show", "joy"], "unknown face preset 'joy'; valid names: neutral"),
        (["show"], "name a preset"),
        (["encode", "happiness", "--file", "art.txt"], "not both"),
        (["morph", "neutral", "nothing-here.txt"], "unknown face 'nothing-here.txt'"),
        (["show", "--file", "nothing-here.txt"], "nothing-here.txt: no such face file"),
        (["decode", "rawm" + "00" * 16, "rawl" + "00" * 8], "missing the command for: brow_right"),
        (["decode", "rawq00"], "bad prefix 'rawq'"),
    ],
)
def test_mistakes_raise_face_error(args: list[str], message: str) -> None:
    result = runner.invoke(face_app, args)
    assert isinstance(result.exception, FaceError)
    assert message in str(result.exception)


def test_bad_steps_is_a_usage_error() -> None:
    result = runner.invoke(face_app, ["morph", "neutral", "happiness", "--steps", "1"])
    assert result.exit_code == 2


@pytest.fixture
def emulator() -> Iterator[FaceBoardEmulator]:
    with FaceBoardEmulator() as running:
        yield running


def test_send_shows_the_face_on_the_board(emulator: FaceBoardEmulator, art_file: Path) -> None:
    base = ["--port", emulator.port, "--reset-wait-s", "0", "--reply-timeout-s", "0.25"]
    result = runner.invoke(face_app, ["send", "fear", *base])
    assert result.exit_code == 0, result.output
    assert f"face board on {emulator.port}: showing fear" in result.output
    assert emulator.frame == preset("fear")
    result = runner.invoke(face_app, ["send", "--file", str(art_file), *base])
    assert result.exit_code == 0, result.output
    assert emulator.frame == frame_from_art(CUSTOM_ART)
    assert np.array_equal(emulator.frame.mouth, frame_from_art(CUSTOM_ART).mouth)


def test_entry_point_shows_a_face(tmp_path: Path) -> None:
    from nicol.app.cli import main

    out = tmp_path / "face.png"
    assert main(["face", "show", "sadness", "--out", str(out)]) == 0
    assert out.is_file()


def test_entry_point_turns_an_unknown_name_into_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    from nicol.app.cli import main

    assert main(["face", "show", "joy"]) == 2
    captured = capsys.readouterr()
    assert "unknown face preset 'joy'" in captured.err
    assert "Traceback" not in captured.err


def test_entry_point_board_missing_is_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    from nicol.app.cli import main

    assert main(["face", "send", "fear", "--port", "/dev/nicol-face-missing", "--reset-wait-s", "0"]) == 2
    assert "cannot open face board port /dev/nicol-face-missing" in capsys.readouterr().err
