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
from nicol.skills.vision.pictures import (
    MAX_PICTURE_DECODED_BYTES,
    MAX_PICTURE_PIXELS,
    MAX_PICTURE_SIDE_PX,
    PictureError,
    read_picture,
)

from ...conftest import MemoryLimitedRun


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


PNG_CHANNELS = {0: 1, 2: 3, 6: 4}  # by colour type: grey, RGB, RGBA


def png_bomb(path: Path, width_px: int, height_px: int, *, bit_depth: int = 1, colour_type: int = 0) -> Path:
    """A valid black PNG (1-bit grey unless asked): a few hundred KiB on disk, width x height pixels once decoded."""
    row = b"\x00" * (1 + (width_px * PNG_CHANNELS[colour_type] * bit_depth + 7) // 8)  # filter byte + packed pixels
    packer = zlib.compressobj(9)
    rows_per_block = max(1, (1 << 20) // len(row))
    body = b"".join(
        packer.compress(row * min(rows_per_block, height_px - done)) for done in range(0, height_px, rows_per_block)
    )
    header = struct.pack(">IIBBBBB", width_px, height_px, bit_depth, colour_type, 0, 0, 0)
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


# Prints how much the process's peak resident memory grew (KiB) while the picture was read or refused.
_PEAK_GROWTH = """\
import resource, sys
from pathlib import Path
from nicol.skills.vision.pictures import PictureError, read_picture
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    read_picture(Path(sys.argv[1]))
    print("read")
except PictureError as error:
    print(error)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
"""


@pytest.mark.parametrize(
    ("width_px", "height_px", "bit_depth", "colour_type", "words"),
    [
        (8000, 8000, 1, 0, "183.1 MiB (8000 x 8000 px x 3 channels x 1 byte, "),
        (8192, 8192, 16, 6, "512.0 MiB (8192 x 8192 px x 4 channels x 2 bytes, "),
    ],
    ids=["8000px-under-the-pixel-limit", "8192px-16-bit-rgba"],
)
def test_a_picture_decoding_past_the_limit_is_refused_from_its_header_naming_the_file_in_little_memory(
    tmp_path: Path,
    run_within_memory: MemoryLimitedRun,
    width_px: int,
    height_px: int,
    bit_depth: int,
    colour_type: int,
    words: str,
) -> None:
    path = png_bomb(tmp_path / "large.png", width_px, height_px, bit_depth=bit_depth, colour_type=colour_type)
    assert width_px * height_px <= MAX_PICTURE_PIXELS  # under the pixel limit: the decoded bytes refuse it
    done = run_within_memory(_PEAK_GROWTH, path, 3 << 30)
    message, peak_growth_kib = done.stdout.splitlines()
    assert message == (
        f"{path}: the picture decodes to {words}at least the RGB frame it becomes); pictures are read up to 64 MiB "
        "decoded (a 4096 x 2160 camera frame in 8-bit RGB is 25.3 MiB)"
    ), done.stderr
    assert int(peak_growth_kib) < 16 * 1024  # before the bound: 674 MiB and 899 MiB decoded, then refused


@pytest.mark.parametrize("bit_depth", [8, 16])
def test_a_4k_camera_frame_still_reads(tmp_path: Path, bit_depth: int) -> None:
    assert 4096 * 2160 * 3 * bit_depth // 8 <= MAX_PICTURE_DECODED_BYTES  # 25.3 MiB, 50.6 MiB
    frame = read_picture(png_bomb(tmp_path / "4k.png", 4096, 2160, bit_depth=bit_depth, colour_type=2))
    assert frame.shape == (2160, 4096, 3) and frame.dtype == np.uint8


@pytest.mark.parametrize("short_by", range(1, 21))
def test_a_png_cut_off_anywhere_before_its_end_is_refused(tmp_path: Path, frame_png: Path, short_by: int) -> None:
    cut = tmp_path / "cut.png"
    cut.write_bytes(frame_png.read_bytes()[:-short_by])  # PIL alone took all these for whole pictures
    with pytest.raises(PictureError, match=r"truncated or damaged \(the PNG ends ") as caught:
        read_picture(cut)
    assert str(caught.value).startswith(f"{cut}: ") and len(str(caught.value).splitlines()) == 1


def test_a_png_chunk_failing_its_crc_is_refused(tmp_path: Path, frame_png: Path) -> None:
    data = bytearray(frame_png.read_bytes())
    data[-1] ^= 0x01  # the IEND chunk's CRC, a byte no decoder reads
    damaged = tmp_path / "damaged.png"
    damaged.write_bytes(bytes(data))
    with pytest.raises(
        PictureError, match=r"damaged.png: the picture is truncated or damaged \(the PNG's 'IEND' chunk"
    ):
        read_picture(damaged)


def test_a_jpeg_without_its_end_of_image_marker_is_refused(tmp_path: Path) -> None:
    gradient = np.tile(np.arange(256, dtype=np.uint8), (200, 1))[:, :, None].repeat(3, axis=2)
    whole = tmp_path / "whole.jpg"
    Image.fromarray(gradient).save(whole)
    assert read_picture(whole).shape == (200, 256, 3)
    trailing = tmp_path / "trailing.jpg"
    trailing.write_bytes(whole.read_bytes() + b"\0" * 16)  # bytes after the end marker: still a whole picture
    assert read_picture(trailing).shape == (200, 256, 3)
    for short_by in (1, 2):  # PIL alone took both for whole pictures
        cut = tmp_path / f"cut-{short_by}.jpg"
        cut.write_bytes(whole.read_bytes()[:-short_by])
        with pytest.raises(PictureError, match=r"truncated or damaged \(the JPEG ends at byte \d+ without its end"):
            read_picture(cut)
