"""`nicol-app vision locate` through the real entry point."""

from __future__ import annotations

import json
import os
import shutil
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.app.cli import main
from nicol.lab.vision.scene import Randomisation, SceneDraw, VisionScene, draw_scene


@pytest.fixture(scope="module")
def pictures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("eye-pictures")
    scene = VisionScene()
    try:
        drawn = draw_scene(np.random.default_rng(0), Randomisation.none(), scene.config)
        standard = SceneDraw((0.5, -0.3), *[getattr(drawn, name) for name in list(SceneDraw.__dataclass_fields__)[1:]])
        Image.fromarray(scene.render(standard)).save(folder / "object.png")
        Image.fromarray(scene.render(standard, with_object=False)).save(folder / "empty.png")
    finally:
        scene.close()
    (folder / "broken.png").write_bytes(b"not a picture")
    return {path.stem: path for path in folder.iterdir()}


@pytest.mark.parametrize("pipeline", ["cnn", "colour"])
def test_locate_prints_the_table_position(
    pictures: dict[str, Path], pipeline: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["vision", "locate", "--image", str(pictures["object"]), "--pipeline", pipeline]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["found"] and answer["pipeline"] == pipeline
    assert np.hypot(answer["x_m"] - 0.5, answer["y_m"] + 0.3) < 0.01


def test_locate_on_an_empty_table_says_not_found(pictures: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["vision", "locate", "--image", str(pictures["empty"])]) == 1
    answer = json.loads(capsys.readouterr().out)
    assert answer["found"] is False and "not found" in answer["reason"]


def test_locate_refuses_bad_input(pictures: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["vision", "locate", "--image", str(pictures["broken"])]) == 2
    assert "broken.png" in capsys.readouterr().err
    assert main(["vision", "locate", "--image", str(pictures["object"]), "--pipeline", "sonar"]) == 2
    assert "--pipeline" in capsys.readouterr().err


# --- hostile and broken inputs: one line naming the file, exit 2, bounded in time ---------------------------------


def _png_bomb(path: Path, width_px: int, height_px: int) -> Path:
    """A valid 1-bit black PNG of a few hundred KiB that decodes to width x height pixels."""
    row = b"\x00" * (1 + (width_px + 7) // 8)
    packer = zlib.compressobj(9)
    body = b"".join(packer.compress(row * min(1000, height_px - done)) for done in range(0, height_px, 1000))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width_px, height_px, 1, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", body + packer.flush()) + chunk(b"IEND", b"")
    )
    return path


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    started = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - started < 10.0  # with the locator's imports and models (the decode is bounded)
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(("width_px", "height_px"), [(12_000, 10_250), (16_000, 12_000), (20_000, 20_000)])
def test_locate_refuses_a_decompression_bomb_from_its_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], width_px: int, height_px: int
) -> None:
    bomb = _png_bomb(tmp_path / "bomb.png", width_px, height_px)
    assert bomb.stat().st_size < 400 * 1024
    err = _refused(["vision", "locate", "--image", str(bomb)], capsys)
    assert f"{bomb}: the picture claims" in err


def test_locate_refuses_a_truncated_picture(
    pictures: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.png"
    cut.write_bytes(pictures["object"].read_bytes()[:2000])
    assert f"{cut}: the picture is truncated or damaged" in _refused(["vision", "locate", "--image", str(cut)], capsys)


def test_locate_refuses_devices_pipes_and_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "frame.png"
    os.mkfifo(fifo)
    for path, kind in ((Path("/dev/zero"), "character device"), (fifo, "named pipe"), (tmp_path, "folder")):
        err = _refused(["vision", "locate", "--image", str(path)], capsys)
        assert f"{path}" in err and kind in err


@pytest.mark.parametrize(
    ("file_name", "content", "words"),
    [
        ("cnn_xy.pt", b"not weights", "not a weights file"),
        ("cnn_xy.pt", b"", "not a weights file"),
        ("cnn_xy.json", b'{"kind": "cnn", "outputs": 2, caf\xe9', "not UTF-8 text"),
        ("cnn_xy.json", b"[" * 100_000 + b"]" * 100_000, "not a model card"),
        ("cnn_xy.json", b'{"kind": "cnn"}', "not a model card"),
        ("cnn_xy.json", b"[1, 2]", "not a model card (expected a JSON object"),
    ],
    ids=["garbage-weights", "empty-weights", "latin1-card", "deep-card", "short-card", "list-card"],
)
def test_locate_refuses_broken_weights_or_cards(
    pictures: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    file_name: str,
    content: bytes,
    words: str,
) -> None:
    from nicol.skills.vision.locate import WEIGHTS_DIR

    folder = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, folder)
    (folder / file_name).write_bytes(content)
    err = _refused(["vision", "locate", "--image", str(pictures["object"]), "--weights", str(folder)], capsys)
    assert f"{folder / file_name}" in err and words in err


def test_locate_refuses_a_weights_file_that_is_a_pipe(
    pictures: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.skills.vision.locate import WEIGHTS_DIR

    folder = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, folder)
    (folder / "mlp_xy.pt").unlink()
    os.mkfifo(folder / "mlp_xy.pt")
    err = _refused(["vision", "locate", "--image", str(pictures["object"]), "--weights", str(folder)], capsys)
    assert "mlp_xy.pt: is a named pipe" in err
