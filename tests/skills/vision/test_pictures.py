"""Pictures a user gives are bounded by their header before decoding; broken ones are one error naming the file."""

from __future__ import annotations

import os
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.config.files import FileRefusedError
from nicol.skills.vision.pictures import MAX_PICTURE_PIXELS, MAX_PICTURE_SIDE_PX, PictureError, read_picture

from ...conftest import MemoryLimitedRun


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png_bomb(path: Path, width_px: int, height_px: int) -> Path:
    """A valid 1-bit black PNG: a few hundred KiB on disk, width x height pixels once decoded."""
    row = b"\x00" * (1 + (width_px + 7) // 8)  # filter byte + packed pixels
    packer = zlib.compressobj(9)
    rows_per_block = max(1, (1 << 20) // len(row))
    body = b"".join(
        packer.compress(row * min(rows_per_block, height_px - done)) for done in range(0, height_px, rows_per_block)
    )
    header = struct.pack(">IIBBBBB", width_px, height_px, 1, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", body + packer.flush()) + _chunk(b"IEND", b"")
    )
    return path


@pytest.fixture
def frame_png(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)).save(tmp_path / "frame.png")
    return tmp_path / "frame.png"


def test_a_picture_reads_as_an_rgb_frame(tmp_path: Path, frame_png: Path) -> None:
    frame = read_picture(frame_png)
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    Image.fromarray(frame).convert("L").save(tmp_path / "grey.png")
    assert read_picture(tmp_path / "grey.png").shape == (48, 64, 3)


@pytest.mark.parametrize(("width_px", "height_px"), [(12_000, 10_250), (20_000, 20_000)], ids=["123Mpx", "400Mpx"])
def test_a_decompression_bomb_is_refused_from_its_header(tmp_path: Path, width_px: int, height_px: int) -> None:
    bomb = png_bomb(tmp_path / "bomb.png", width_px, height_px)
    assert bomb.stat().st_size < 400 * 1024
    started = time.perf_counter()
    with pytest.raises(PictureError) as caught:
        read_picture(bomb)
    assert time.perf_counter() - started < 1.0
    assert str(caught.value).startswith(f"{bomb}: the picture claims ")
    assert "67.1 Mpx" in str(caught.value)
    assert len(str(caught.value).splitlines()) == 1


def test_one_side_over_the_limit_is_refused_even_when_the_pixel_count_is_small(tmp_path: Path) -> None:
    with pytest.raises(PictureError, match=f"up to {MAX_PICTURE_SIDE_PX} x {MAX_PICTURE_SIDE_PX} px"):
        read_picture(png_bomb(tmp_path / "strip.png", MAX_PICTURE_SIDE_PX + 1, 2))
    assert MAX_PICTURE_PIXELS == MAX_PICTURE_SIDE_PX**2


def test_a_bomb_is_refused_within_a_small_memory_limit(tmp_path: Path, run_within_memory: MemoryLimitedRun) -> None:
    bomb = png_bomb(tmp_path / "bomb.png", 20_000, 20_000)
    program = (
        "import sys\nfrom pathlib import Path\nfrom nicol.skills.vision.pictures import PictureError, read_picture\n"
        "try:\n    read_picture(Path(sys.argv[1]))\nexcept PictureError as error:\n    print(error)\n    sys.exit(2)\n"
    )
    done = run_within_memory(program, bomb, 3 << 30)  # 3 GiB of address space (OpenCV maps ~1 GiB)
    assert done.returncode == 2, done.stderr
    assert "the picture claims" in done.stdout


def test_a_truncated_picture_is_one_error(tmp_path: Path, frame_png: Path) -> None:
    cut = tmp_path / "cut.png"
    cut.write_bytes(frame_png.read_bytes()[: frame_png.stat().st_size // 2])
    with pytest.raises(PictureError, match=r"truncated or damaged") as caught:
        read_picture(cut)
    assert str(caught.value).startswith(f"{cut}: ") and len(str(caught.value).splitlines()) == 1


@pytest.mark.parametrize("content", [b"", b"not a picture at all", b"%PDF-1.4\n", b"GIF89a" + b"\0" * 20])
def test_what_is_not_a_picture_is_one_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "picture.png"
    path.write_bytes(content)
    with pytest.raises(PictureError, match=r"not a picture \(read: PNG, JPEG"):
        read_picture(path)


def test_devices_pipes_and_folders_are_refused_before_reading(tmp_path: Path) -> None:
    fifo = tmp_path / "frame.png"
    os.mkfifo(fifo)
    started = time.perf_counter()
    for path, kind in ((Path("/dev/zero"), "character device"), (fifo, "named pipe"), (tmp_path, "folder")):
        with pytest.raises(FileRefusedError, match=kind):
            read_picture(path)
    assert time.perf_counter() - started < 1.0
